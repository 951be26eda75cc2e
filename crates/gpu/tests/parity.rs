//! GPU against CPU (`prt_shexp`, the oracle): per-receiver summed logs, visibility
//! vectors and shaded radiance, on a random dynamic scene with straddling and inside-sphere
//! receivers, for 3 to 8 bands and OL, HYB, PS*-2 and adaptive PS*. Runs on any adapter
//! (lavapipe in CI); prints `skipped: no GPU adapter` without one (fails instead when
//! `PRT_REQUIRE_GPU=1`).

use glam::Vec3;
use prt_geom::{Rng, Sphere};
use prt_gpu::{FrameOptions, GpuShexp, Timing, context_or_skip};
use prt_sh::{ExpMethod, Window, n_coeffs};
use prt_shexp::{FrameContext, ShLight, ShadeMethod, VisibilityMethod};

/// Logs: each sphere's term differs by f32 rounding of `asin`, `sqrt`, the basis and fused
/// multiply-adds (a few ulps, ~1e-6 relative); 100 terms of mixed sign and cancellation
/// leave well under 1e-4 of the vector's norm.
const TOL_LOGS: f64 = 1e-4;
/// Visibility from identical logs: OL is a table lookup and `n²` multiplies (1e-6); each
/// squaring roughly doubles the relative rounding error (k ≤ 8 here: ≤ 3e-5); a receiver
/// whose `log2(‖f̂‖/T)` sits within an ulp of an integer may take one squaring more or less
/// on one side, which changes its result by the method's own truncation error (≤ 1e-3 of
/// ‖g‖ for HYB/PS*-2 at these thresholds). 1e-3 of the vector's norm bounds both.
const TOL_VISIBILITY: f64 = 1e-3;
/// Shaded radiance end to end (logs, exponentiation, LH lookup): as for visibility, relative
/// to the frame's mean radiance (dark, fully occluded receivers have tiny values).
const TOL_RADIANCE: f64 = 1e-3;

fn test_lighting(n_bands: usize) -> ShLight {
    let mut rgb = vec![[0.0f32; 3]; n_coeffs(n_bands)];
    let c0 = prt_sh::SQRT_4PI as f32;
    rgb[0] = [1.0 * c0, 0.9 * c0, 0.8 * c0];
    rgb[1] = [1.2, 1.0, 0.9];
    rgb[3] = [0.3, 0.2, 0.1];
    rgb[6] = [0.2, 0.2, 0.25];
    ShLight::from_rgb(&rgb).windowed(Window::shexp_default(n_bands))
}

/// Receivers on a bumpy ground and spheres above it, with edge cases: a receiver inside a
/// sphere, spheres straddling the tangent plane, a zero-radius and a NaN sphere.
fn scene(seed: u64, n_receivers: usize, n_spheres: usize) -> (Vec<Vec3>, Vec<Vec3>, Vec<Sphere>) {
    let mut rng = Rng::new(seed);
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    for _ in 0..n_receivers {
        positions.push(Vec3::new(
            rng.uniform_f32() * 4.0 - 2.0,
            rng.uniform_f32() * 0.5,
            rng.uniform_f32() * 4.0 - 2.0,
        ));
        normals.push(Vec3::new(rng.uniform_f32() - 0.5, 1.0, rng.uniform_f32() - 0.5).normalize());
    }
    let mut spheres: Vec<Sphere> = (0..n_spheres)
        .map(|_| Sphere {
            center: Vec3::new(
                rng.uniform_f32() * 4.0 - 2.0,
                rng.uniform_f32() * 1.5,
                rng.uniform_f32() * 4.0 - 2.0,
            ),
            radius: 0.05 + 0.4 * rng.uniform_f32(),
        })
        .collect();
    spheres.push(Sphere {
        center: positions[1] + normals[1] * 0.1,
        radius: 0.3,
    });
    spheres.push(Sphere {
        center: positions[2] - normals[2] * 0.05,
        radius: 0.2,
    });
    spheres.push(Sphere {
        center: positions[0],
        radius: 0.0,
    });
    spheres.push(Sphere {
        center: Vec3::NAN,
        radius: 0.3,
    });
    (positions, normals, spheres)
}

fn norm(v: &[f32]) -> f64 {
    v.iter().map(|x| (*x as f64).powi(2)).sum::<f64>().sqrt()
}

fn dist(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x as f64 - *y as f64).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Worst `‖gpu − cpu‖ / max(‖cpu‖, floor)` over receivers.
fn worst_vector_error(gpu: &[f32], cpu: &[f32], nc: usize, floor: f64) -> f64 {
    gpu.chunks(nc)
        .zip(cpu.chunks(nc))
        .map(|(g, c)| dist(g, c) / norm(c).max(floor))
        .fold(0.0, f64::max)
}

fn methods() -> [ExpMethod; 4] {
    [
        ExpMethod::Ol,
        ExpMethod::Hyb { threshold: 0.25 },
        ExpMethod::Ps2 {
            threshold: prt_sh::PS2_THRESHOLD,
        },
        ExpMethod::PsAdaptive {
            terms: 4,
            threshold: 1.0,
        },
    ]
}

#[test]
fn logs_visibility_and_radiance_match_the_cpu() {
    let Some(gpu) = context_or_skip("logs_visibility_and_radiance_match_the_cpu") else {
        return;
    };
    eprintln!("adapter: {}", gpu.describe());
    let n_receivers = 300;
    // 8 bands compiles ~1 MB of generated kernels on lavapipe (about a minute): slow tests.
    let mut bands = vec![3, 4, 6];
    if std::env::var("PRT_SLOW_TESTS").is_ok_and(|v| v == "1") {
        bands.push(8);
    } else {
        eprintln!("8 bands: set PRT_SLOW_TESTS=1 to run it");
    }
    for n_bands in bands {
        let nc = n_coeffs(n_bands);
        let ctx = FrameContext::new(test_lighting(n_bands));
        let (positions, normals, spheres) = scene(11 + n_bands as u64, n_receivers, 60);
        let t = std::time::Instant::now();
        let mut pipe = GpuShexp::new(&gpu, &ctx).expect("pipeline");
        eprintln!(
            "{n_bands} bands: pipelines in {:.2} s",
            t.elapsed().as_secs_f64()
        );
        // CPU logs, 8 receivers per block.
        let mut cpu_logs = vec![0.0f32; n_receivers * nc];
        for (b, out) in cpu_logs.chunks_mut(8 * nc).enumerate() {
            let r = b * 8..(b * 8 + 8).min(n_receivers);
            prt_shexp::frame::accumulate_log_block(
                &ctx.shexp,
                &positions[r.clone()],
                &normals[r],
                &spheres,
                out,
            );
        }
        for method in methods() {
            let options = FrameOptions {
                read_logs: true,
                read_visibility: true,
                timing: Timing::PerStage,
                ..FrameOptions::new(method)
            };
            let frame = pipe
                .shade(&gpu, &options, &positions, &normals, &spheres)
                .expect("gpu frame");
            let e_logs = worst_vector_error(&frame.logs, &cpu_logs, nc, 1e-2);
            if std::env::var("PRT_GPU_DEBUG").is_ok() {
                for (i, (g, c)) in frame.logs.chunks(nc).zip(cpu_logs.chunks(nc)).enumerate() {
                    let e = dist(g, c) / norm(c).max(1e-2);
                    if e > TOL_LOGS {
                        eprintln!("receiver {i}: err {e:.2e}\n gpu {g:?}\n cpu {c:?}");
                    }
                }
            }
            // Exponentiation alone, from the CPU logs on both sides.
            let gpu_vis = pipe
                .exponentiate_logs(&gpu, method, &cpu_logs)
                .expect("gpu exp");
            let mut cpu_vis = vec![0.0f32; n_receivers * nc];
            for (f, g) in cpu_logs.chunks(nc).zip(cpu_vis.chunks_mut(nc)) {
                ctx.shexp.exp(method, f, g);
            }
            let e_vis = worst_vector_error(&gpu_vis, &cpu_vis, nc, 1e-2);
            if std::env::var("PRT_GPU_DEBUG").is_ok() {
                for (i, ((g, c), f)) in gpu_vis
                    .chunks(nc)
                    .zip(cpu_vis.chunks(nc))
                    .zip(cpu_logs.chunks(nc))
                    .enumerate()
                {
                    let e = dist(g, c) / norm(c).max(1e-2);
                    if e > TOL_VISIBILITY {
                        let exact = prt_sh::exp_exact(&ctx.shexp.tensor, f);
                        eprintln!(
                            "receiver {i}: vis err {e:.2e} k {} |f| {:.3} |g| cpu {:.3e} gpu {:.3e} exact {:.3e}; cpu-exact {:.2e} gpu-exact {:.2e}",
                            method.squarings(f),
                            norm(&f[1..]),
                            norm(c),
                            norm(g),
                            norm(&exact),
                            dist(c, &exact),
                            dist(g, &exact)
                        );
                    }
                }
            }
            let mut cpu_rad = vec![[0.0f32; 3]; n_receivers];
            prt_shexp::shade(
                &ctx,
                &ShadeMethod::Visibility(VisibilityMethod::Shexp(method)).into(),
                &positions,
                &normals,
                &spheres,
                None,
                &mut cpu_rad,
            );
            let mean: f64 =
                cpu_rad.iter().flatten().map(|&x| x as f64).sum::<f64>() / (3 * n_receivers) as f64;
            let e_rad = frame
                .radiance
                .iter()
                .flatten()
                .zip(cpu_rad.iter().flatten())
                .map(|(g, c)| (*g as f64 - *c as f64).abs() / mean)
                .fold(0.0, f64::max);
            eprintln!(
                "{n_bands} bands {}: logs {e_logs:.2e}, visibility {e_vis:.2e}, radiance {e_rad:.2e} (clock {:?})",
                method.label(),
                frame.timings.clock
            );
            assert!(
                e_logs < TOL_LOGS,
                "{n_bands} bands {method:?}: logs {e_logs}"
            );
            assert!(
                e_vis < TOL_VISIBILITY,
                "{n_bands} bands {method:?}: visibility {e_vis}"
            );
            assert!(
                e_rad < TOL_RADIANCE,
                "{n_bands} bands {method:?}: radiance {e_rad}"
            );
        }
    }
}

#[test]
fn chunked_frames_equal_one_chunk() {
    let Some(gpu) = context_or_skip("chunked_frames_equal_one_chunk") else {
        return;
    };
    let ctx = FrameContext::new(test_lighting(4));
    // 150 spheres: three tiles of the accumulation, the last one partial.
    let (positions, normals, spheres) = scene(5, 1000, 150);
    let options = FrameOptions::new(ExpMethod::Hyb { threshold: 0.25 });
    let mut whole = GpuShexp::new(&gpu, &ctx).expect("pipeline");
    let a = whole
        .shade(&gpu, &options, &positions, &normals, &spheres)
        .expect("frame");
    let mut chunked = GpuShexp::new(&gpu, &ctx).expect("pipeline");
    chunked.set_max_chunk(128);
    assert_eq!(chunked.max_chunk(), 128);
    let b = chunked
        .shade(&gpu, &options, &positions, &normals, &spheres)
        .expect("frame");
    assert_eq!(a.radiance, b.radiance, "chunking must not change any value");
    // The flat accumulation adds the same terms in the same order as the tiled one.
    whole.set_tiled(&gpu, false).expect("flat pipeline");
    assert!(!whole.tiled());
    let c = whole
        .shade(&gpu, &options, &positions, &normals, &spheres)
        .expect("frame");
    assert_eq!(a.radiance, c.radiance, "tiling must not change any value");
}

#[test]
fn bad_requests_are_errors() {
    let Some(gpu) = context_or_skip("bad_requests_are_errors") else {
        return;
    };
    let ctx = FrameContext::new(test_lighting(3));
    let mut pipe = GpuShexp::new(&gpu, &ctx).expect("pipeline");
    let p = [Vec3::ZERO; 2];
    let n = [Vec3::Y; 1];
    let e = pipe
        .shade(&gpu, &FrameOptions::new(ExpMethod::Ol), &p, &n, &[])
        .unwrap_err();
    assert!(e.to_string().contains("2 positions but 1 normals"), "{e}");
    let e = pipe
        .shade(
            &gpu,
            &FrameOptions::new(ExpMethod::Exact),
            &p,
            &[Vec3::Y; 2],
            &[],
        )
        .unwrap_err();
    assert!(e.to_string().contains("unsupported"), "{e}");
    // No blockers: the unit visibility, unshadowed shading.
    let frame = pipe
        .shade(
            &gpu,
            &FrameOptions::new(ExpMethod::Ol),
            &p,
            &[Vec3::Y; 2],
            &[],
        )
        .expect("frame");
    let mut g = vec![0.0f32; 9];
    g[0] = prt_sh::SQRT_4PI as f32;
    let want = ctx.lh.shade(Vec3::Y, &g);
    for c in 0..3 {
        assert!((frame.radiance[0][c] - want[c]).abs() < 1e-4 * want[c].abs().max(1.0));
    }
}
