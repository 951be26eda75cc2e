//! Per-pixel SHEXP: a G-buffer of a ground quad rendered on the GPU, its pixels gathered
//! into receivers on the GPU and shaded there, against `prt_shexp::shade` on the same
//! pixels read back (the CPU oracle). Skips visibly without an adapter (fails with
//! `PRT_REQUIRE_GPU=1`).

use glam::Vec3;
use prt_geom::{Rng, Sphere};
use prt_gpu::{FrameOptions, GBuffer, GBufferMesh, GpuShexp, context_or_skip};
use prt_sh::{ExpMethod, Window, n_coeffs};
use prt_shexp::{FrameContext, ShLight, ShadeMethod, VisibilityMethod};

/// As the vertex parity (`parity.rs`): 1e-3 of the mean radiance (HYB's squaring count
/// flipping on an integer boundary; f32 rounding otherwise).
const TOL_RADIANCE: f64 = 1e-3;
/// The worst pixel: where HYB's squaring count flips between GPU and CPU (a pixel whose
/// log norm sits on a power-of-two boundary), the two series truncations differ by a few
/// 1e-3 of the mean (measured 1.6e-3 on lavapipe at 96×64).
const TOL_WORST: f64 = 5e-3;

#[test]
fn per_pixel_frames_match_the_cpu_on_the_same_pixels() {
    let Some(gpu) = context_or_skip("per_pixel_frames_match_the_cpu_on_the_same_pixels") else {
        return;
    };
    let mut rgb = vec![[0.0f32; 3]; n_coeffs(4)];
    rgb[0] = [3.5, 3.3, 3.0];
    rgb[1] = [1.5, 1.4, 1.2];
    let ctx = FrameContext::new(ShLight::from_rgb(&rgb).windowed(Window::shexp_default(4)));
    // A ground quad of [-2, 2]² seen from above and in front, and 40 spheres over it.
    let quad = [
        Vec3::new(-2.0, 0.0, -2.0),
        Vec3::new(2.0, 0.0, -2.0),
        Vec3::new(2.0, 0.0, 2.0),
        Vec3::new(-2.0, 0.0, 2.0),
    ];
    let mesh = GBufferMesh::new(&gpu, &quad, &[Vec3::Y; 4], &[[0, 1, 2], [0, 2, 3]]).expect("mesh");
    let (w, h) = (96u32, 64u32);
    let vp = prt_gpu::gbuffer::look_at_perspective(
        Vec3::new(0.0, 3.0, 4.0),
        Vec3::ZERO,
        50.0,
        w as f32 / h as f32,
    );
    let mut gb = GBuffer::new(&gpu, w, h).expect("gbuffer");
    gb.render(&gpu, &mesh, vp);
    let (pos, nrm) = gb.read_pixels(&gpu).expect("pixels");
    let covered: Vec<usize> = (0..pos.len()).filter(|&i| pos[i][3] > 0.5).collect();
    eprintln!("{} of {} pixels covered", covered.len(), pos.len());
    assert!(
        covered.len() > pos.len() / 3,
        "the quad covers the frame's middle"
    );
    let mut rng = Rng::new(2);
    let spheres: Vec<Sphere> = (0..40)
        .map(|_| Sphere {
            center: Vec3::new(
                rng.uniform_f32() * 4.0 - 2.0,
                0.1 + rng.uniform_f32() * 0.8,
                rng.uniform_f32() * 4.0 - 2.0,
            ),
            radius: 0.05 + 0.15 * rng.uniform_f32(),
        })
        .collect();
    let method = ExpMethod::Hyb { threshold: 0.25 };
    let mut pipe = GpuShexp::new(&gpu, &ctx).expect("pipeline");
    // Chunks of 1024 pixels: the gather runs per chunk.
    pipe.set_max_chunk(1024);
    let frame = pipe
        .shade_gbuffer(&gpu, &FrameOptions::new(method), &gb, &spheres)
        .expect("per-pixel frame");
    assert_eq!(frame.radiance.len(), (w * h) as usize);
    let p: Vec<Vec3> = covered
        .iter()
        .map(|&i| Vec3::new(pos[i][0], pos[i][1], pos[i][2]))
        .collect();
    let n: Vec<Vec3> = covered
        .iter()
        .map(|&i| Vec3::new(nrm[i][0], nrm[i][1], nrm[i][2]))
        .collect();
    let mut cpu = vec![[0.0f32; 3]; p.len()];
    prt_shexp::shade(
        &ctx,
        &ShadeMethod::Visibility(VisibilityMethod::Shexp(method)).into(),
        &p,
        &n,
        &spheres,
        None,
        &mut cpu,
    );
    let mean = cpu.iter().flatten().map(|&x| x as f64).sum::<f64>() / (3 * cpu.len()) as f64;
    let rad = &frame.radiance;
    let mut errors: Vec<f64> = covered
        .iter()
        .zip(&cpu)
        .map(|(&i, c)| {
            (0..3)
                .map(|k| (rad[i][k] as f64 - c[k] as f64).abs() / mean)
                .fold(0.0, f64::max)
        })
        .collect();
    errors.sort_by(f64::total_cmp);
    let worst = errors[errors.len() - 1];
    let p99 = errors[errors.len() * 99 / 100];
    let over = errors.iter().filter(|&&e| e > TOL_RADIANCE).count();
    eprintln!(
        "per pixel: |gpu - cpu| of the mean: worst {worst:.2e}, p99 {p99:.2e}, {over} pixels over {TOL_RADIANCE:e}"
    );
    assert!(p99 < TOL_RADIANCE, "p99 {p99}");
    assert!(worst < TOL_WORST, "worst {worst}");
    // Shadows exist: some pixels are darker than the unshadowed ground.
    let min = cpu.iter().map(|c| c[0]).fold(f32::INFINITY, f32::min);
    let max = cpu.iter().map(|c| c[0]).fold(0.0f32, f32::max);
    assert!(min < 0.9 * max, "no shadow on the ground ({min} .. {max})");
    assert!(GBuffer::new(&gpu, 0, 10).is_err());
}
