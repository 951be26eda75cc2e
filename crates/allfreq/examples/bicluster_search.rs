//! Compares searches of Algorithm 3 on one bake (a whole `prt allfreq bake` archive): W, the
//! storage model, the time, and the lossless check, for iterating on [`TILE_LEVELS`].
//! `cargo run --release -p prt-allfreq --example bicluster_search -- BAKE.tr [SEARCH]...`
//! with SEARCH `rows`, `tiles` (the default: all rows, the default levels), `bin-tiles`
//! (within each bin) or levels like `4x4:8:2,2x2:6,1x1:2` (`w x h : fewest rows [: fewest
//! columns]`, coarse to fine; prefixed `bin:` to search within each bin).

use std::path::Path;
use std::time::Instant;

use prt_allfreq::*;
use prt_io::{ArchiveExpect, ArchiveKind, TensorData};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = Path::new(&args[1]);
    let a = prt_io::read_archive(
        path,
        &ArchiveExpect {
            kind: Some(ArchiveKind::AllFreqTransfer),
            mesh_hash: None,
        },
    )
    .expect("archive");
    let frames = a.f32_rows(path, "frames", 9).expect("frames");
    let Some(TensorData::U32(vis)) = a
        .tensors
        .iter()
        .find(|t| t.name == "visibility")
        .map(|t| &t.data)
    else {
        panic!("no visibility");
    };
    let face_size: u32 = a.header.param("face_size").unwrap().parse().unwrap();
    let bake = AllFreqBake {
        face_size,
        first_vertex: 0,
        frames: frames
            .chunks_exact(9)
            .map(|c| c.try_into().unwrap())
            .collect(),
        visibility: vis.clone(),
    };
    let m = transfer_matrix(&bake);
    println!("vertices {}, nnz {}", m.n_vertices, m.nnz());
    for spec in &args[2..] {
        let config = if spec == "rows" {
            BiclusterConfig {
                search: BiclusterSearch::Rows,
                ..BiclusterConfig::default()
            }
        } else if spec == "tiles" {
            BiclusterConfig::default()
        } else if spec == "bin-tiles" {
            BiclusterConfig {
                search: BiclusterSearch::BinTiles,
                ..BiclusterConfig::default()
            }
        } else {
            let (search, levels) = match spec.strip_prefix("bin:") {
                Some(rest) => (BiclusterSearch::BinTiles, rest),
                None => (BiclusterSearch::Tiles, spec.as_str()),
            };
            let levels: Vec<TileLevel> = levels
                .split(',')
                .map(|e| {
                    let mut fields = e.split(':');
                    let sz = fields.next().unwrap();
                    let t = fields.next().unwrap();
                    let min_cols = fields.next().map_or(1, |x| x.parse().unwrap());
                    let (w, h) = sz.split_once('x').expect("w x h");
                    TileLevel::new(
                        w.parse().expect("w"),
                        h.parse().expect("h"),
                        t.parse().expect("fewest rows"),
                        min_cols,
                    )
                })
                .collect();
            BiclusterConfig {
                search,
                tile_levels: Box::leak(levels.into_boxed_slice()),
                ..BiclusterConfig::default()
            }
        };
        let t = Instant::now();
        let b = bicluster(&m, &config);
        let secs = t.elapsed().as_secs_f64();
        let st = b.stats();
        assert_eq!(reconstruct(&b), m, "not lossless");
        println!(
            "{spec}: W {:.1} %  storage {:.1} %  biclusters {} (mean r {:.1}, l {:.1})  nnz(D) {:.2} %  {secs:.1} s",
            100.0 * st.flops_ratio(),
            100.0 * st.bytes(b.n_rows(), 6 * (face_size * face_size) as usize) as f64
                / st.bytes_csr(b.n_rows()) as f64,
            st.n_clusters,
            st.sum_rows as f64 / st.n_clusters.max(1) as f64,
            st.sum_cols as f64 / st.n_clusters.max(1) as f64,
            100.0 * st.nnz_residual as f64 / st.nnz_matrix as f64,
        );
    }
}
