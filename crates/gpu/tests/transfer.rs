//! Classic PRT relighting on the GPU against `prt_transfer` (the CPU oracle): the same
//! transfer vectors, the same light, with and without a rotation of the environment.
//! Skips visibly without an adapter (fails with `PRT_REQUIRE_GPU=1`).

use glam::{Mat3, Vec3};
use prt_geom::Rng;
use prt_gpu::{GpuTransfer, context_or_skip};
use prt_sh::{ShLight, n_coeffs};
use prt_transfer::{TransferBake, TransferKind};

/// Relative to the mean radiance: both sides sum `n²` products of f32 in the same order;
/// the GPU may fuse a multiply-add (half an ulp each), so ≲ n² · 6e-8 of the largest
/// term (measured ~1e-7 on lavapipe).
const TOL_RADIANCE: f64 = 1e-5;

/// Shadowed-like transfer: each vertex's exact unshadowed vector scaled per band by a
/// random visibility-like factor in [0.3, 1] (positive irradiance, band structure kept).
fn bake(n_bands: usize, n_vertices: usize) -> TransferBake {
    let nc = n_coeffs(n_bands);
    let mut rng = Rng::new(4);
    let mut vectors = vec![0.0f32; n_vertices * nc];
    for v in vectors.chunks_mut(nc) {
        let n = Vec3::new(
            rng.uniform_f32() - 0.5,
            rng.uniform_f32(),
            rng.uniform_f32() - 0.5,
        )
        .normalize_or(Vec3::Y);
        prt_transfer::unshadowed_transfer(n_bands, n, v);
        for x in v.iter_mut() {
            *x *= 0.3 + 0.7 * rng.uniform_f32();
        }
    }
    TransferBake {
        n_bands,
        kind: TransferKind::Shadowed,
        albedo: 0.7,
        vectors,
        first_vertex: 0,
    }
}

fn light(n_bands: usize) -> ShLight {
    let mut rng = Rng::new(8);
    let mut rgb: Vec<[f32; 3]> = (0..n_coeffs(n_bands))
        .map(|_| std::array::from_fn(|_| rng.uniform_f32() - 0.5))
        .collect();
    rgb[0] = [3.0, 2.8, 2.5];
    ShLight::from_rgb(&rgb)
}

fn worst(gpu: &[[f32; 3]], cpu: &[[f32; 3]]) -> f64 {
    let mean = cpu.iter().flatten().map(|&x| x as f64).sum::<f64>() / (3 * cpu.len()) as f64;
    gpu.iter()
        .flatten()
        .zip(cpu.iter().flatten())
        .map(|(a, b)| (*a as f64 - *b as f64).abs() / mean.abs())
        .fold(0.0, f64::max)
}

#[test]
fn relighting_matches_prt_transfer() {
    let Some(gpu) = context_or_skip("relighting_matches_prt_transfer") else {
        return;
    };
    for n_bands in [3, 6] {
        let bake = bake(n_bands, 1000);
        let light = light(8);
        let mut pipe = GpuTransfer::new(&gpu, &bake).expect("pipeline");
        assert_eq!(pipe.n_vertices(), 1000);
        let g = pipe.relight(&gpu, &light, 1.0).expect("relight");
        let c = prt_transfer::relight(&bake, &light);
        let e = worst(&g, &c);
        let r = Mat3::from_rotation_y(1.1) * Mat3::from_rotation_x(0.3);
        let g_rot = pipe
            .relight_rotated(&gpu, &light, r, bake.albedo)
            .expect("rotated");
        let c_rot = prt_transfer::shade_vertices_rotated(&bake, &light, r);
        let e_rot = worst(&g_rot, &c_rot);
        eprintln!("{n_bands} bands: relight {e:.2e}, rotated {e_rot:.2e} of the mean");
        assert!(e < TOL_RADIANCE, "{n_bands} bands: {e}");
        assert!(e_rot < TOL_RADIANCE, "{n_bands} bands rotated: {e_rot}");
        // The rotation must matter, or the second check shows nothing.
        assert!(worst(&c_rot, &prt_transfer::shade_vertices(&bake, &light)) > 1e-3);
    }
    let short = light(2);
    let mut pipe = GpuTransfer::new(&gpu, &bake(3, 10)).expect("pipeline");
    let e = pipe.relight(&gpu, &short, 1.0).unwrap_err();
    assert!(e.to_string().contains("bands"), "{e}");
}
