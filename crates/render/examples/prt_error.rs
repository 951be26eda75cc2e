//! How far classic shadowed PRT is from Monte Carlo ground truth, and how much of that is SH
//! truncation of the lighting.
//!
//! `cargo run --release -p prt-render --example prt_error -- MESH ENV [REF_SAMPLES] [BAKE_SAMPLES]`
//!
//! For each band count it compares, per vertex (luminance of irradiance / π):
//! - `E_ref`: reference shadowed irradiance under the full map (`REF_SAMPLES` MIS samples);
//! - `E_trunc`: the same estimator under the band-limited map `Σ L_i y_i` (what PRT can at
//!   best reproduce): `E_trunc − E_ref` is the truncation error;
//! - `E_prt`: shadowed PRT (`BAKE_SAMPLES` rays per vertex) relit with the map's SH:
//!   `E_prt − E_trunc` is the transfer's Monte Carlo error.
//!
//! Errors are reported as the mean of per-vertex relative errors `|a − b| / b` over vertices
//! with `b > 1 %` of the mean, and as RMS normalised by the mean.

use prt_accel::{Backend, Bvh, Geometry};
use prt_render::{
    EnvLight, PathTracerInputs, VertexConfig, VertexLighting, luminance, vertex_radiance,
};
use prt_scene::Material;
use prt_transfer::{TransferConfig, TransferKind, bake_transfer, relight};

fn lum(v: &[[f32; 3]]) -> Vec<f64> {
    v.iter().map(|&c| f64::from(luminance(c))).collect()
}

fn errors(a: &[f64], b: &[f64]) -> (f64, f64) {
    let mean = b.iter().sum::<f64>() / b.len() as f64;
    let (mut rel, mut n, mut sq) = (0.0, 0usize, 0.0);
    for (x, y) in a.iter().zip(b) {
        sq += (x - y).powi(2);
        if *y > 0.01 * mean {
            rel += (x - y).abs() / y;
            n += 1;
        }
    }
    (rel / n.max(1) as f64, (sq / b.len() as f64).sqrt() / mean)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        return Err("usage: prt_error MESH ENV [REF_SAMPLES] [BAKE_SAMPLES]".into());
    }
    let ref_samples: u32 = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(4096);
    let bake_samples: u32 = args.get(4).map(|s| s.parse()).transpose()?.unwrap_or(256);
    let mesh = prt_io::load_mesh(&args[1])?;
    let env = prt_io::load_environment(&args[2], prt_io::Layout::Auto)?;
    let accel = Bvh::build(
        &Geometry {
            positions: &mesh.positions,
            triangles: &mesh.triangles,
            spheres: &[],
        },
        Backend::Obvhs,
    )?;
    let materials = [Material::default()];
    let nv = mesh.n_vertices();
    let quiet = |_: usize, _: usize| {};
    let run_ref = |light: &EnvLight, seed: u64| {
        let scene = PathTracerInputs {
            mesh: &mesh,
            accel: &accel,
            materials: &materials,
            triangle_materials: &[],
            env: light,
        };
        let cfg = VertexConfig {
            lighting: VertexLighting::Shadowed,
            n_samples: ref_samples,
            seed,
            ray_offset: None,
        };
        lum(&vertex_radiance(&scene, nv, &cfg, &quiet))
    };
    let t0 = std::time::Instant::now();
    let full = EnvLight::new(&env);
    let e_ref = run_ref(&full, 1);
    let e_ref2 = run_ref(&full, 2);
    let (noise_rel, noise_rms) = errors(&e_ref2, &e_ref);
    println!(
        "{}: {nv} vertices; {}: {}x{}; reference {ref_samples} samples ({:.1} s), its own noise (seed 1 vs 2): mean rel {:.3} %, rms/mean {:.3} %",
        args[1],
        args[2],
        env.width,
        env.height,
        t0.elapsed().as_secs_f64(),
        100.0 * noise_rel,
        100.0 * noise_rms
    );
    println!(
        "bands | PRT vs ref: mean rel, rms/mean | truncation (band-limited ref vs ref) | PRT MC (PRT vs band-limited ref) | mean ratio PRT/ref"
    );
    for n_bands in [2usize, 3, 4, 6, 8] {
        let sh = prt_envmap::project_sh(&env, n_bands);
        let limited = prt_envmap::eval_sh_map(&sh, env.width, env.height);
        let e_trunc = run_ref(&EnvLight::new(&limited), 1);
        let cfg = TransferConfig {
            n_bands,
            kind: TransferKind::Shadowed,
            n_samples: bake_samples,
            ..TransferConfig::default()
        };
        let e_prt = lum(&relight(
            &bake_transfer(&mesh, &accel, &cfg, &|_, _| {}),
            &sh,
        ));
        let (a, b) = errors(&e_prt, &e_ref);
        let (c, d) = errors(&e_trunc, &e_ref);
        let (e, f) = errors(&e_prt, &e_trunc);
        let ratio = e_prt.iter().sum::<f64>() / e_ref.iter().sum::<f64>();
        println!(
            "{n_bands:5} | {:6.2} %, {:6.2} % | {:6.2} %, {:6.2} % | {:6.2} %, {:6.2} % | {ratio:.4}",
            100.0 * a,
            100.0 * b,
            100.0 * c,
            100.0 * d,
            100.0 * e,
            100.0 * f
        );
    }
    Ok(())
}
