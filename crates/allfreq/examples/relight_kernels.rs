//! Times the relighting kernels alone (no shading) on one mesh, side by side in one
//! process, for iterating on them: `cargo run --release -p prt-allfreq --example
//! relight_kernels -- MESH ENV [CACHE]`. The decomposition is cached in `CACHE` (a raw
//! dump, default none), so a second run skips the bake and Algorithm 3.
//! `prt bench allfreq` is the command for reported figures.

use std::io::{Read, Write};
use std::time::Instant;

use glam::{Mat3, Vec4};
use prt_accel::{Backend, Bvh, Geometry};
use prt_allfreq::*;

fn put<T: Copy>(w: &mut impl Write, v: &[T], bytes: impl Fn(T) -> Vec<u8>) {
    w.write_all(&(v.len() as u64).to_le_bytes()).expect("write");
    let mut buf = Vec::with_capacity(std::mem::size_of_val(v));
    for &x in v {
        buf.extend(bytes(x));
    }
    w.write_all(&buf).expect("write");
}

fn get<T>(r: &mut impl Read, size: usize, from: impl Fn(&[u8]) -> T) -> Vec<T> {
    let mut n = [0u8; 8];
    r.read_exact(&mut n).expect("read");
    let n = u64::from_le_bytes(n) as usize;
    let mut buf = vec![0u8; n * size];
    r.read_exact(&mut buf).expect("read");
    buf.chunks_exact(size).map(from).collect()
}

fn save(path: &str, b: &BiclusteredTransfer) {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path).expect("cache"));
    put(
        &mut w,
        &[b.n_vertices as u64, u64::from(b.face_size)],
        |x| x.to_le_bytes().to_vec(),
    );
    for v in [&b.cluster_ptr, &b.row_ptr, &b.residual_ptr] {
        put(&mut w, v, |x| x.to_le_bytes().to_vec());
    }
    for v in [&b.cluster_cols, &b.residual_cols] {
        put(&mut w, v, |x| x.to_le_bytes().to_vec());
    }
    for v in [&b.cluster_levels, &b.residual_levels] {
        put(&mut w, v, |x| vec![x]);
    }
    put(&mut w, &b.row_clusters, |x| x.to_le_bytes().to_vec());
}

fn load(path: &str) -> Option<BiclusteredTransfer> {
    let mut r = std::io::BufReader::new(std::fs::File::open(path).ok()?);
    let u64s = |r: &mut std::io::BufReader<std::fs::File>| {
        get(r, 8, |c| u64::from_le_bytes(c.try_into().expect("8")))
    };
    let u16s = |r: &mut std::io::BufReader<std::fs::File>| {
        get(r, 2, |c| u16::from_le_bytes(c.try_into().expect("2")))
    };
    let head = u64s(&mut r);
    let (cluster_ptr, row_ptr, residual_ptr) = (u64s(&mut r), u64s(&mut r), u64s(&mut r));
    let (cluster_cols, residual_cols) = (u16s(&mut r), u16s(&mut r));
    let cluster_levels = get(&mut r, 1, |c| c[0]);
    let residual_levels = get(&mut r, 1, |c| c[0]);
    let row_clusters = get(&mut r, 4, |c| u32::from_le_bytes(c.try_into().expect("4")));
    let b = BiclusteredTransfer {
        n_vertices: head[0] as usize,
        face_size: head[1] as u32,
        cluster_ptr,
        cluster_cols,
        cluster_levels,
        row_ptr,
        row_clusters,
        residual_ptr,
        residual_cols,
        residual_levels,
    };
    b.validate().ok()?;
    Some(b)
}

/// CPU seconds of all of this process's threads so far (`/proc/self/task/*/schedstat`, ns):
/// on a shared, loaded machine a kernel's CPU time moves less than its wall time.
fn cpu_seconds() -> f64 {
    let mut ns = 0u64;
    if let Ok(tasks) = std::fs::read_dir("/proc/self/task") {
        for t in tasks.flatten() {
            if let Ok(s) = std::fs::read_to_string(t.path().join("schedstat")) {
                ns += s
                    .split_whitespace()
                    .next()
                    .and_then(|x| x.parse().ok())
                    .unwrap_or(0);
            }
        }
    }
    ns as f64 * 1e-9
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time(repeats: usize, mut f: impl FnMut(usize)) -> f64 {
    f(0);
    median(
        (0..repeats)
            .map(|i| {
                let t = Instant::now();
                f(i + 1);
                t.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (mesh_path, env_path) = (&args[1], &args[2]);
    let cache = args.get(3);
    let b = match cache.and_then(|c| load(c)) {
        Some(b) => b,
        None => {
            let mesh = prt_io::load_mesh(std::path::Path::new(mesh_path)).expect("mesh");
            let accel = Bvh::build(
                &Geometry {
                    positions: &mesh.positions,
                    triangles: &mesh.triangles,
                    spheres: &[],
                },
                Backend::Obvhs,
            )
            .expect("bvh");
            let t = Instant::now();
            let bake = bake_transfer(
                &prt_bake::Receivers::from_mesh(&mesh),
                &accel,
                &AllFreqConfig {
                    face_size: 32,
                    ray_offset: mesh.ray_offset(),
                    shard: prt_bake::Shard::WHOLE,
                },
                &|_, _| {},
            );
            eprintln!("bake {:.1} s", t.elapsed().as_secs_f64());
            let m = transfer_matrix(&bake);
            let t = Instant::now();
            let search = match std::env::var("SEARCH").as_deref() {
                Ok("bin-tiles") => BiclusterSearch::BinTiles,
                Ok("rows") => BiclusterSearch::Rows,
                _ => BiclusterSearch::Tiles,
            };
            let b = bicluster(
                &m,
                &BiclusterConfig {
                    search,
                    ..BiclusterConfig::default()
                },
            );
            eprintln!("biclustering {:.1} s", t.elapsed().as_secs_f64());
            if let Some(c) = cache {
                save(c, &b);
            }
            b
        }
    };
    let m = reconstruct(&b);
    let env = prt_io::load_environment(std::path::Path::new(env_path), prt_io::Layout::Auto)
        .expect("env");
    let scales = CubeBasis::new(m.face_size).column_scales();
    let lights: Vec<Vec<Vec4>> = (0..4)
        .map(|i| {
            CubeLighting::from_latlong(&env, m.face_size, Mat3::from_rotation_y(0.7 * i as f32), 2)
                .scaled(&scales)
        })
        .collect();
    let exact = relight_reference(&m, &lights[0]);
    let err = |rows: &[Vec4]| {
        let mut worst = 0.0f64;
        let scale = exact.iter().flatten().fold(0.0f64, |a, &b| a.max(b));
        for (x, r) in rows.iter().zip(&exact) {
            for c in 0..3 {
                worst = worst.max((f64::from(x[c]) - r[c]).abs() / r[c].abs().max(1e-3 * scale));
            }
        }
        (bench::rows_error(rows, &exact), worst)
    };
    let nv = m.n_vertices;
    let reps: usize = std::env::var("REPS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(9);
    println!(
        "{} vertices, nnz {:.2}M, threads {}, avx2 {}",
        nv,
        m.nnz() as f64 / 1e6,
        rayon::current_num_threads(),
        RunKernel::avx2_available()
    );
    let mut rows = Vec::new();
    let report = |name: &str, s: f64, rows: &[Vec4], bytes: usize| {
        let (rms, worst) = err(rows);
        println!(
            "{name:44} {:8.2} ms {:7.1}/s {:7.1} MB  rel rms {rms:.2e} max rel {worst:.2e}",
            s * 1e3,
            1.0 / s,
            bytes as f64 / 1e6
        );
    };
    let plan = RelightPlan::new(&b);
    let spatial = SpatialPlan::new(&b).expect("spatial plan");
    println!(
        "spatial plan: {} groups, {} multi-column biclusters of {}, {} copies per relight",
        spatial.n_groups(),
        spatial.n_partials(),
        b.n_clusters(),
        spatial.n_copies()
    );
    let csr = CsrBaseline::new(&m, &scales);
    let unscaled: Vec<Vec<Rgb>> = lights
        .iter()
        .map(|l| l.iter().zip(&scales).map(|(v, &c)| Rgb(*v / c)).collect())
        .collect();
    let t = Instant::now();
    let run_csr = RunCsr::new(&m).expect("runs");
    let run_plan = RunPlan::new(&b);
    eprintln!("run layouts built in {:.2} s", t.elapsed().as_secs_f64());
    if let Some(run_plan) = &run_plan {
        let (cr, rr) = run_plan.n_runs();
        println!(
            "runs: CSR {:.2}M (nnz {:.2}M); plan {:.2}M cluster + {:.2}M residual (entries {:.2}M + {:.2}M)",
            run_csr.n_runs() as f64 / 1e6,
            m.nnz() as f64 / 1e6,
            cr as f64 / 1e6,
            rr as f64 / 1e6,
            b.cluster_cols.len() as f64 / 1e6,
            b.residual_cols.len() as f64 / 1e6
        );
    }
    let mut spatial_scratch = SpatialScratch::default();
    let mut scratch = RelightScratch::default();
    let mut prefix = PrefixTable::default();
    let rs = RunScratch::default();
    let mut sp = Vec::new();
    // Every kernel: (name, bytes, whether its rows are bin-major, run it on lighting i).
    type Kernel<'a> = (
        &'static str,
        usize,
        bool,
        Box<dyn FnMut(usize, &mut Vec<Vec4>) + 'a>,
    );
    let mut kernels: Vec<Kernel> = vec![
        (
            "spatial plan",
            spatial.bytes(),
            false,
            Box::new(|i, rows| spatial.relight(&lights[i % 4], &mut spatial_scratch, rows)),
        ),
        (
            "sprs CSR",
            8 * m.nnz(),
            false,
            Box::new(|i, rows| {
                csr.relight(&unscaled[i % 4], &mut sp);
                if i == 0 {
                    // Converted for the error check only, outside the timed calls.
                    rows.clear();
                    rows.extend(sp.iter().map(|r| r.0));
                }
            }),
        ),
        (
            "our u16 CSR",
            3 * m.nnz(),
            false,
            Box::new(|i, rows| relight_matrix(&m, &lights[i % 4], rows)),
        ),
    ];
    if let Some(plan) = &plan {
        kernels.push((
            "bin-major plan (u16 keys)",
            plan.bytes(),
            true,
            Box::new(|i, rows| plan.relight(&lights[i % 4], &mut scratch, rows)),
        ));
    }
    for kernel in [RunKernel::Auto, RunKernel::Scalar] {
        let Some(run_plan) = &run_plan else {
            break;
        };
        let (run_csr, lights) = (&run_csr, &lights);
        let mut prefix = prefix.clone();
        let mut rs = rs.clone();
        kernels.push((
            if kernel == RunKernel::Auto {
                "run-length CSR Auto"
            } else {
                "run-length CSR Scalar"
            },
            run_csr.bytes(),
            false,
            Box::new(move |i, rows| {
                prefix.build(&lights[i % 4]);
                run_csr.relight_with(&prefix, kernel, rows)
            }),
        ));
        let mut prefix = PrefixTable::default();
        kernels.push((
            if kernel == RunKernel::Auto {
                "run-length plan Auto"
            } else {
                "run-length plan Scalar"
            },
            run_plan.bytes(),
            true,
            Box::new(move |i, rows| {
                prefix.build(&lights[i % 4]);
                run_plan.relight_with(&prefix, kernel, &mut rs, rows)
            }),
        ));
    }
    // `ONLY=name` keeps the kernels whose name starts with it (for profiling), and sprs.
    if let Ok(only) = std::env::var("ONLY") {
        let mut i = 0;
        kernels.retain(|k| {
            i += 1;
            i == 2 || k.0.starts_with(only.as_str())
        });
    }
    // Interleaved rounds (each kernel once per round, the order rotating), so that a
    // change of load on this shared machine hits every kernel alike.
    let mut times = vec![Vec::new(); kernels.len()];
    let mut cpu_times = vec![Vec::new(); kernels.len()];
    for k in &mut kernels {
        (k.3)(0, &mut rows);
    }
    for round in 0..reps {
        for o in 0..kernels.len() {
            let k = (o + round) % kernels.len();
            let (t, c) = (Instant::now(), cpu_seconds());
            (kernels[k].3)(round + 1, &mut rows);
            times[k].push(t.elapsed().as_secs_f64());
            cpu_times[k].push(cpu_seconds() - c);
        }
    }
    let sprs_s = median(times[1].clone());
    let sprs_cpu = median(cpu_times[1].clone());
    for ((k, ts), cs) in kernels.iter_mut().zip(times).zip(cpu_times) {
        (k.3)(0, &mut rows);
        let (s, c) = (median(ts), median(cs));
        let rows = if k.2 {
            bench::to_row_major(&rows, nv)
        } else {
            rows.clone()
        };
        report(k.0, s, &rows, k.1);
        println!(
            "{:44} {:.2}x sprs (wall); CPU {:.1} ms, {:.2}x sprs (CPU time)",
            "",
            sprs_s / s,
            c * 1e3,
            sprs_cpu / c
        );
    }
    let s = time(reps, |i| prefix.build(&lights[i % 4]));
    println!("prefix table alone {:.3} ms", s * 1e3);
}
