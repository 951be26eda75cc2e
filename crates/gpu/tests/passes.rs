//! GPU against CPU for the passes around the log sum: sphere posing (`pose` pass against
//! `glam::Affine3A`), distance culling (`cull` pass against
//! `prt_shexp::cull::block_spheres`, the CPU frame's pre-pass), the per-blocker SH
//! product baseline (against `prt_shexp::receiver::product_visibility` and
//! `prt_shexp::shade` with `VisibilityMethod::Products`) and glossy lookups (against
//! `prt_shexp::glossy::shade_glossy`). Skips visibly without an adapter (fails with
//! `PRT_REQUIRE_GPU=1`).

use glam::{Affine3A, Quat, Vec3};
use prt_geom::{Rng, Sphere};
use prt_gpu::{FrameOptions, GpuShexp, SphereTransform, context_or_skip};
use prt_sh::{ExpMethod, Window, n_coeffs};
use prt_shexp::cull::{DistanceCull, block_spheres, cap_weight};
use prt_shexp::{FrameContext, ShLight, ShadeMethod, VisibilityMethod};

/// Posed centres: `transform_point3` in f32 on both sides, the GPU possibly fusing a
/// multiply-add (half an ulp per operation, four operations on coordinates of size ≤ 3).
const TOL_POSE: f32 = 1e-5;
/// Radiance relative to the frame's mean, as in `parity.rs`: f32 rounding of the log sums
/// and of the squarings, and HYB's squaring count flipping where `log2(‖f̂‖/T)` sits on an
/// integer (≤ 1e-3).
const TOL_RADIANCE: f64 = 1e-3;
/// Culling decisions may differ only where some receiver's `cap_weight` lies within this
/// relative distance of the threshold (sqrt and division rounding on either side).
const TOL_BORDERLINE: f32 = 1e-4;
/// Product visibility: each product rounds both sides the same way up to the order of the
/// additions (1e-7 relative per product); tens of products per receiver, with
/// cancellation, stay well under 1e-4 of ‖g‖ (measured 2e-6 on lavapipe); the floor keeps
/// fully occluded receivers (‖g‖ → 0) from dividing by nothing.
const TOL_PRODUCTS: f64 = 1e-4;

fn lighting(n_bands: usize) -> ShLight {
    let mut rgb = vec![[0.0f32; 3]; n_coeffs(n_bands)];
    let c0 = prt_sh::SQRT_4PI as f32;
    rgb[0] = [1.0 * c0, 0.9 * c0, 0.8 * c0];
    rgb[1] = [1.2, 1.0, 0.9];
    rgb[3] = [0.3, 0.2, 0.1];
    ShLight::from_rgb(&rgb).windowed(Window::shexp_default(n_bands))
}

/// A ground of receivers with a few bumps, and blockers of all sizes and heights (many
/// small and far away, so that distance culling drops some).
fn scene(seed: u64, n: usize, n_spheres: usize) -> (Vec<Vec3>, Vec<Vec3>, Vec<Sphere>) {
    let mut rng = Rng::new(seed);
    let mut p = Vec::new();
    let mut nr = Vec::new();
    for _ in 0..n {
        p.push(Vec3::new(
            rng.uniform_f32() * 8.0 - 4.0,
            rng.uniform_f32() * 0.2,
            rng.uniform_f32() * 8.0 - 4.0,
        ));
        nr.push(Vec3::new(rng.uniform_f32() - 0.5, 2.0, rng.uniform_f32() - 0.5).normalize());
    }
    let s = (0..n_spheres)
        .map(|_| Sphere {
            center: Vec3::new(
                rng.uniform_f32() * 8.0 - 4.0,
                rng.uniform_f32() * 1.5,
                rng.uniform_f32() * 8.0 - 4.0,
            ),
            radius: 0.02 + 0.3 * rng.uniform_f32().powi(2),
        })
        .collect();
    (p, nr, s)
}

fn mean(rad: &[[f32; 3]]) -> f64 {
    rad.iter().flatten().map(|&x| x as f64).sum::<f64>() / (3 * rad.len().max(1)) as f64
}

fn worst_radiance(gpu: &[[f32; 3]], cpu: &[[f32; 3]]) -> f64 {
    let m = mean(cpu);
    gpu.iter()
        .flatten()
        .zip(cpu.iter().flatten())
        .map(|(g, c)| (*g as f64 - *c as f64).abs() / m)
        .fold(0.0, f64::max)
}

fn cpu_shade(
    ctx: &FrameContext,
    method: VisibilityMethod,
    p: &[Vec3],
    n: &[Vec3],
    s: &[Sphere],
) -> Vec<[f32; 3]> {
    let mut out = vec![[0.0f32; 3]; p.len()];
    prt_shexp::shade(
        ctx,
        &ShadeMethod::Visibility(method).into(),
        p,
        n,
        s,
        None,
        &mut out,
    );
    out
}

#[test]
fn posing_on_the_gpu_matches_glam_and_the_host_posed_frame() {
    let Some(gpu) = context_or_skip("posing_on_the_gpu_matches_glam_and_the_host_posed_frame")
    else {
        return;
    };
    let ctx = FrameContext::new(lighting(4));
    let (p, n, rest) = scene(3, 400, 40);
    let mut rng = Rng::new(9);
    let transform_of: Vec<u32> = (0..rest.len())
        .map(|_| (rng.uniform_f32() * 3.0) as u32 % 3)
        .collect();
    let affines = [
        Affine3A::from_translation(Vec3::new(0.3, 0.1, -0.2)),
        Affine3A::from_scale_rotation_translation(
            Vec3::splat(1.25),
            Quat::from_rotation_y(0.7),
            Vec3::new(-0.5, 0.0, 0.4),
        ),
        Affine3A::from_rotation_translation(Quat::from_rotation_x(0.2), Vec3::Y * 0.1),
    ];
    let scales = [1.0, 1.25, 1.0];
    let transforms: Vec<SphereTransform> = affines
        .iter()
        .zip(scales)
        .map(|(a, s)| SphereTransform::new(*a, s))
        .collect();
    let posed_cpu: Vec<Sphere> = rest
        .iter()
        .zip(&transform_of)
        .map(|(s, &t)| Sphere {
            center: affines[t as usize].transform_point3(s.center),
            radius: s.radius * scales[t as usize],
        })
        .collect();
    let mut pipe = GpuShexp::new(&gpu, &ctx).expect("pipeline");
    pipe.bind_rest_spheres(&gpu, &rest, &transform_of)
        .expect("rest spheres");
    let method = ExpMethod::Hyb { threshold: 0.25 };
    let options = FrameOptions {
        read_logs: true,
        ..FrameOptions::new(method)
    };
    let frame = pipe
        .shade_posed(&gpu, &options, &p, &n, &transforms)
        .expect("posed frame");
    assert_eq!(frame.posed.len(), rest.len());
    let worst = frame
        .posed
        .iter()
        .zip(&posed_cpu)
        .map(|(g, c)| {
            ((g.center - c.center).length() + (g.radius - c.radius).abs())
                / (1.0 + c.center.length())
        })
        .fold(0.0f32, f32::max);
    eprintln!("pose: worst |gpu - cpu| {worst:.2e}");
    assert!(worst < TOL_POSE, "posed spheres differ by {worst}");
    let cpu = cpu_shade(&ctx, VisibilityMethod::Shexp(method), &p, &n, &posed_cpu);
    let e = worst_radiance(&frame.radiance, &cpu);
    eprintln!("pose: radiance {e:.2e} of the mean");
    assert!(e < TOL_RADIANCE, "radiance {e}");
    // Too few transforms for the indices, and no rest spheres: errors, not panics.
    let err = pipe
        .shade_posed(&gpu, &options, &p, &n, &transforms[..1])
        .unwrap_err();
    assert!(err.to_string().contains("transforms"), "{err}");
    let mut fresh = GpuShexp::new(&gpu, &ctx).expect("pipeline");
    let err = fresh
        .shade_posed(&gpu, &options, &p, &n, &transforms)
        .unwrap_err();
    assert!(err.to_string().contains("bind_rest_spheres"), "{err}");
}

#[test]
fn distance_culling_keeps_the_cpu_spheres() {
    let Some(gpu) = context_or_skip("distance_culling_keeps_the_cpu_spheres") else {
        return;
    };
    let cull = DistanceCull::standard();
    let ctx = FrameContext {
        cull: Some(cull),
        ..FrameContext::new(lighting(4))
    };
    // 1000 receivers: not a multiple of the block, so the last block is partial; 70
    // spheres: three bit words, the last one partial.
    let (p, n, spheres) = scene(5, 1000, 70);
    let mut pipe = GpuShexp::new(&gpu, &ctx).expect("pipeline");
    let block = pipe.cull_block() as usize;
    assert_eq!(
        block,
        ctx.isa.or_fallback().lanes(),
        "the CPU context's SIMD width"
    );
    let method = ExpMethod::Hyb { threshold: 0.25 };
    let options = FrameOptions {
        cull: Some(cull),
        read_logs: true,
        ..FrameOptions::new(method)
    };
    let frame = pipe.shade(&gpu, &options, &p, &n, &spheres).expect("frame");
    let words = spheres.len().div_ceil(32);
    assert_eq!(frame.cull_bits.len(), p.len().div_ceil(block) * words);
    let (mut kept_total, mut mismatches) = (0usize, 0usize);
    let mut kept = Vec::new();
    for (b, bits) in frame.cull_bits.chunks(words).enumerate() {
        let r = b * block..((b + 1) * block).min(p.len());
        let cpu: Vec<Sphere> = block_spheres(
            Some(&cull),
            &p[r.clone()],
            &n[r.clone()],
            &spheres,
            &mut kept,
        )
        .to_vec();
        for (si, s) in spheres.iter().enumerate() {
            let on_gpu = (bits[si / 32] >> (si % 32)) & 1 == 1;
            let on_cpu = cpu.contains(s);
            kept_total += usize::from(on_cpu);
            if on_gpu != on_cpu {
                mismatches += 1;
                let w = r
                    .clone()
                    .map(|i| cap_weight(p[i], n[i], s.center, s.radius))
                    .fold(0.0f32, f32::max);
                assert!(
                    (w - cull.min_weight).abs() <= TOL_BORDERLINE * cull.min_weight,
                    "block {b} sphere {si}: gpu {on_gpu} cpu {on_cpu}, max weight {w} vs {}",
                    cull.min_weight
                );
            }
        }
    }
    let blocks = p.len().div_ceil(block);
    eprintln!(
        "cull: {:.1} of {} spheres kept per block (CPU), {mismatches} borderline differences",
        kept_total as f64 / blocks as f64,
        spheres.len()
    );
    assert!(
        kept_total < blocks * spheres.len(),
        "the scene must cull something"
    );
    let cpu = cpu_shade(&ctx, VisibilityMethod::Shexp(method), &p, &n, &spheres);
    let e = worst_radiance(&frame.radiance, &cpu);
    eprintln!("cull: radiance {e:.2e} of the mean");
    assert!(e < TOL_RADIANCE, "radiance {e}");
    // Chunks of 128 receivers start on block boundaries: the same bits and radiance.
    pipe.set_max_chunk(128);
    let chunked = pipe.shade(&gpu, &options, &p, &n, &spheres).expect("frame");
    assert_eq!(chunked.cull_bits, frame.cull_bits);
    assert_eq!(chunked.radiance, frame.radiance);
}

#[test]
fn products_match_the_cpu_baseline() {
    let Some(gpu) = context_or_skip("products_match_the_cpu_baseline") else {
        return;
    };
    let ctx = FrameContext::new(lighting(4));
    let nc = n_coeffs(4);
    let (p, n, spheres) = scene(7, 300, 30);
    let mut pipe = GpuShexp::new(&gpu, &ctx).expect("pipeline");
    let options = FrameOptions {
        products: true,
        read_visibility: true,
        ..FrameOptions::new(ExpMethod::Ol)
    };
    let frame = pipe.shade(&gpu, &options, &p, &n, &spheres).expect("frame");
    let mut g = vec![0.0f32; nc];
    let mut worst = 0.0f64;
    for (i, gv) in frame.visibility.chunks(nc).enumerate() {
        prt_shexp::receiver::product_visibility(&ctx.shexp, p[i], n[i], &spheres, &mut g);
        let norm = g
            .iter()
            .map(|x| (*x as f64).powi(2))
            .sum::<f64>()
            .sqrt()
            .max(1e-2);
        let d = gv
            .iter()
            .zip(&g)
            .map(|(a, b)| (*a as f64 - *b as f64).powi(2))
            .sum::<f64>()
            .sqrt();
        worst = worst.max(d / norm);
    }
    eprintln!("products: visibility {worst:.2e} of the norm");
    assert!(worst < TOL_PRODUCTS, "visibility {worst}");
    let cpu = cpu_shade(&ctx, VisibilityMethod::Products, &p, &n, &spheres);
    let e = worst_radiance(&frame.radiance, &cpu);
    eprintln!("products: radiance {e:.2e} of the mean");
    assert!(e < TOL_RADIANCE, "radiance {e}");
}

/// Glossy radiance relative to its mean: the same map texels (read through the CPU's
/// lookup at their centres), the same bilinear weights and reflection up to an ulp, and
/// the visibility of the SHEXP pass (TOL_RADIANCE's HYB caveat).
const TOL_GLOSSY: f64 = 1e-3;

#[test]
fn glossy_lookups_match_the_cpu() {
    let Some(gpu) = context_or_skip("glossy_lookups_match_the_cpu") else {
        return;
    };
    let ctx = FrameContext::new(lighting(4));
    let (p, n, spheres) = scene(13, 300, 30);
    let eye = Vec3::new(0.5, 3.0, 4.0);
    let method = ExpMethod::Hyb { threshold: 0.25 };
    let mut pipe = GpuShexp::new(&gpu, &ctx).expect("pipeline");
    let options = FrameOptions {
        glossy_eye: Some(eye),
        ..FrameOptions::new(method)
    };
    let e = pipe.shade(&gpu, &options, &p, &n, &spheres).unwrap_err();
    assert!(e.to_string().contains("set_glossy"), "{e}");
    for exponent in [4.0f32, 16.0] {
        let map = prt_shexp::GlossyCubeMap::for_frame(&ctx, exponent);
        pipe.set_glossy(&gpu, &map, prt_shexp::frame::LH_FACE_SIZE)
            .expect("glossy map");
        let frame = pipe.shade(&gpu, &options, &p, &n, &spheres).expect("frame");
        let mut diffuse = vec![[0.0f32; 3]; p.len()];
        let mut glossy = vec![[0.0f32; 3]; p.len()];
        prt_shexp::glossy::shade_glossy(
            &ctx,
            VisibilityMethod::Shexp(method),
            &map,
            eye,
            &p,
            &n,
            &spheres,
            None,
            &mut diffuse,
            &mut glossy,
        );
        let e_d = worst_radiance(&frame.radiance, &diffuse);
        let e_g = worst_radiance(&frame.glossy, &glossy);
        eprintln!("glossy s = {exponent}: diffuse {e_d:.2e}, glossy {e_g:.2e} of the mean");
        assert!(e_d < TOL_RADIANCE, "diffuse {e_d}");
        assert!(e_g < TOL_GLOSSY, "glossy {e_g}");
    }
}
