//! `prt bench allfreq --mesh M --env E [--transfer T]`: the dissertation's Table 4.1 row
//! (vertices, nnz(M), flops and storage before/after biclustering, bake and biclustering
//! times) and Table 4.2 row (relights per second for a lighting change and a view change),
//! with Algorithm 4 beside our CSR kernel and `sprs`'s CSR SpMV in one process.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, bail};
use glam::{Mat3, Vec3, Vec4};
use prt_allfreq::{BiclusterConfig, CubeBasis, CubeLighting, RelightScratch, Rgb};
use prt_bake::Shard;
use prt_scene::{Material, MaterialKind};

use super::allfreq::{LoadedTransfer, MaterialSpec, parse_material_spec};
use super::common::in_range;

/// Arguments of `prt bench allfreq`.
#[derive(clap::Args)]
pub struct Args {
    /// Triangle mesh.
    #[arg(long)]
    mesh: PathBuf,
    /// Environment map (lat-long EXR/HDR); rotated about +Y for each lighting change.
    #[arg(long)]
    env: PathBuf,
    /// A whole transfer archive of the mesh (`prt allfreq bake`); baked here when absent.
    #[arg(long)]
    transfer: Option<PathBuf>,
    /// Material for the view-change measurement when baking here: `lambert` or `phong:N`.
    #[arg(long, default_value = "phong:15", value_parser = parse_material_spec)]
    material: MaterialSpec,
    /// Distinct lightings (rotations) cycled through (1 to 64).
    #[arg(long, default_value_t = 8, value_parser = in_range(1usize, 64))]
    lightings: usize,
    /// Timed repeats per method; the median is reported (1 to 1000).
    #[arg(long, default_value_t = 9, value_parser = in_range(1usize, 1000))]
    repeats: usize,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time_it(repeats: usize, mut f: impl FnMut(usize)) -> f64 {
    f(0); // warm-up
    median(
        (0..repeats)
            .map(|i| {
                let t = Instant::now();
                f(i);
                t.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

/// Runs `prt bench allfreq`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let (mesh, accel) = super::allfreq::load_mesh_bvh(&args.mesh)?;
    let env = super::common::load_environment(&args.env, prt_io::Layout::Auto)
        .context("loading the environment map")?;
    let mut material = Material::default();
    let (bake, bake_s) = match &args.transfer {
        Some(p) => {
            let t = super::allfreq::read_transfer(p, &mesh)?;
            material = t.material;
            match t.data {
                LoadedTransfer::Matrix(b) => (b, f64::NAN),
                LoadedTransfer::Biclustered(..) => {
                    bail!("{}: give the uncompressed bake (T, not T.bic)", p.display())
                }
            }
        }
        None => {
            if let MaterialSpec::Phong(n) = args.material {
                material.kind = MaterialKind::Phong {
                    exponent: n,
                    ks: 0.3,
                };
            }
            let t0 = Instant::now();
            let b = super::allfreq::bake_with_progress(
                &mesh,
                &accel,
                prt_allfreq::DEFAULT_FACE_SIZE,
                mesh.ray_offset(),
                Shard::WHOLE,
            );
            (b, t0.elapsed().as_secs_f64())
        }
    };
    let threads = rayon::current_num_threads();
    let t0 = Instant::now();
    let (m, b, report) = super::allfreq::compress_bake(&bake, &BiclusterConfig::default())?;
    let compress_s = t0.elapsed().as_secs_f64();
    println!("{report}");
    let s = b.stats();
    let basis = CubeBasis::new(m.face_size);
    let scales = basis.column_scales();
    let t_rot = Instant::now();
    let lightings: Vec<CubeLighting> = (0..args.lightings)
        .map(|i| {
            let a = std::f32::consts::TAU * i as f32 / args.lightings as f32;
            CubeLighting::from_latlong(&env, m.face_size, Mat3::from_rotation_y(a), 4)
        })
        .collect();
    let rotate_ms = t_rot.elapsed().as_secs_f64() * 1e3 / args.lightings as f64;
    let scaled: Vec<Vec<Vec4>> = lightings.iter().map(|l| l.scaled(&scales)).collect();
    let rgb: Vec<Vec<Rgb>> = lightings
        .iter()
        .map(|l| {
            l.texels
                .iter()
                .map(|t| Rgb(Vec4::new(t[0], t[1], t[2], 0.0)))
                .collect()
        })
        .collect();
    let bounds = mesh.bounding_box().unwrap_or((Vec3::ZERO, Vec3::ONE));
    let eye = prt_render::frame_bounds(bounds, 40.0, 1.0).eye;
    let resp = prt_allfreq::responses(&material, &bake.frames, &mesh.positions, Some(eye), 2);
    let csr = prt_allfreq::CsrBaseline::new(&m, &scales);
    let n = args.lightings;
    let mut rows = Vec::new();
    let mut scratch = RelightScratch::default();
    let mut sink = 0.0f32;
    let t_bic = time_it(args.repeats, |i| {
        prt_allfreq::relight_biclustered(&b, &scaled[i % n], &mut scratch, &mut rows);
        sink += prt_allfreq::shade(&rows, &resp)[0][0];
    });
    let t_own = time_it(args.repeats, |i| {
        prt_allfreq::relight_matrix(&m, &scaled[i % n], &mut rows);
        sink += prt_allfreq::shade(&rows, &resp)[0][0];
    });
    let mut sp = Vec::new();
    let t_sprs = time_it(args.repeats, |i| {
        csr.relight(&rgb[i % n], &mut sp);
        let rows: Vec<Vec4> = sp.iter().map(|r| r.0).collect();
        sink += prt_allfreq::shade(&rows, &resp)[0][0];
    });
    // View change: new responses for a moved eye, then the 64-D dot products only.
    prt_allfreq::relight_biclustered(&b, &scaled[0], &mut scratch, &mut rows);
    let t_view = time_it(args.repeats, |i| {
        let a = 0.2 * i as f32;
        let e = Mat3::from_rotation_y(a) * eye;
        let r = prt_allfreq::responses(&material, &bake.frames, &mesh.positions, Some(e), 2);
        sink += prt_allfreq::shade(&rows, &r)[0][0];
    });
    let t_view_dot = time_it(args.repeats, |_| {
        sink += prt_allfreq::shade(&rows, &resp)[0][0];
    });
    std::hint::black_box(sink);
    let n_cols = 6 * (m.face_size as usize).pow(2);
    println!();
    println!(
        "Table 4.1 row ({} threads{}):",
        threads,
        if args.transfer.is_some() {
            ", bake from file"
        } else {
            ""
        }
    );
    println!(
        "| vertices | nnz(M) | flops before | flops after | ratio | storage before | storage after | ratio | bake | matrix + biclustering |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    println!(
        "| {} | {:.2}M | {:.2}M | {:.2}M | {:.1} % | {:.1} MB | {:.1} MB | {:.1} % | {:.1} s | {:.1} s |",
        m.n_vertices,
        m.nnz() as f64 / 1e6,
        s.flops_csr as f64 / 1e6,
        s.flops as f64 / 1e6,
        100.0 * s.flops_ratio(),
        s.bytes_csr(m.n_rows()) as f64 / 1e6,
        s.bytes(m.n_rows(), n_cols) as f64 / 1e6,
        100.0 * s.bytes(m.n_rows(), n_cols) as f64 / s.bytes_csr(m.n_rows()) as f64,
        bake_s,
        compress_s,
    );
    println!();
    println!(
        "Table 4.2 row (median of {}, relight + 64-D shading of every vertex; material {}):",
        args.repeats,
        if prt_allfreq::local::view_dependent(&material) {
            "phong"
        } else {
            "lambert"
        }
    );
    println!("| method | lighting change ms | per s | vs sprs CSR |");
    println!("|---|---|---|---|");
    for (name, t) in [
        ("biclustered (Algorithm 4)", t_bic),
        ("CSR, our kernel", t_own),
        ("CSR, sprs SpMV", t_sprs),
    ] {
        println!(
            "| {name} | {:.2} | {:.1} | {:.2}x |",
            t * 1e3,
            1.0 / t,
            t_sprs / t
        );
    }
    println!(
        "view change: {:.2} ms ({:.1}/s) with new Phong responses (2x2 per bin), {:.2} ms ({:.1}/s) for the 64-D dot products alone",
        t_view * 1e3,
        1.0 / t_view,
        t_view_dot * 1e3,
        1.0 / t_view_dot
    );
    println!(
        "lighting rotation (cube resampling, 4x4 per texel): {rotate_ms:.1} ms per lighting, not included above"
    );
    Ok(())
}
