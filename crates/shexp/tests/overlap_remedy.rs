//! The overlap remedy ([`prt_shexp::overlap`]) against the deterministic ray-cast sphere
//! truth, beside the SH truncation floor (the projection of the true union visibility:
//! no visibility method can beat it on average) and plain HYB and products, on the
//! elephant's own vertices and on the ground under it (the setup of `absolute.rs`);
//! and the SIMD frame kernel with the remedy against its scalar reference.

use prt_sh::{ExpMethod, MAX_COEFFS, n_coeffs};
use prt_shexp::{
    FrameContext, ShadeMethod, VisibilityMethod,
    overlap::{OverlapMerge, accumulate_log_merged},
    truth::{TruthConfig, projected_visibility, raytrace_spheres},
};

mod common;

use common::Receivers as Case;

fn rel_rms(a: &[[f32; 3]], truth: &[[f32; 3]]) -> f64 {
    let lum = |c: [f32; 3]| prt_scene::luminance(c) as f64;
    let mean = truth.iter().map(|c| lum(*c)).sum::<f64>() / truth.len() as f64;
    let se: f64 = a
        .iter()
        .zip(truth)
        .map(|(x, y)| (lum(*x) - lum(*y)).powi(2))
        .sum();
    (se / a.len() as f64).sqrt() / mean
}

/// The frame kernel (SIMD, threads) with or without the remedy.
fn frame(
    ctx: &FrameContext,
    case: &Case,
    spheres: &[prt_geom::Sphere],
    m: VisibilityMethod,
) -> Vec<[f32; 3]> {
    let mut out = vec![[0.0f32; 3]; case.positions.len()];
    prt_shexp::shade(
        ctx,
        &ShadeMethod::Visibility(m).into(),
        &case.positions,
        &case.normals,
        spheres,
        None,
        &mut out,
    );
    out
}

fn elephant_cases() -> (
    prt_sh::ShLight,
    FrameContext,
    Vec<prt_geom::Sphere>,
    [(&'static str, Case); 2],
) {
    let (lighting, ctx, spheres, object, ground) = common::elephant_cases();
    (
        lighting,
        ctx,
        spheres,
        [("object", object), ("ground", ground)],
    )
}

/// Slack on a figure measured here (toolchain rounding, not a change of method).
const TOL_MEASURED: f64 = 1.25;

#[test]
fn merging_overlapping_caps_against_the_sphere_truth() {
    let (lighting, ctx, spheres, cases) = elephant_cases();
    let merged_ctx = FrameContext {
        overlap: Some(OverlapMerge::default()),
        ..ctx.clone()
    };
    let hyb = VisibilityMethod::Shexp(ExpMethod::Hyb { threshold: 0.25 });
    // Measured (4 bands, sky_512x256, 40 octree spheres, 23 × 46 rule per cap), relative
    // RMS against the sphere truth: object vertices: truncation floor 0.1148, products
    // 0.1445, HYB 0.1357, HYB + merge (τ = 0.75) 0.1342; ground vertices: floor 0.0463,
    // products 0.1686, HYB 0.1352, HYB + merge 0.0733.
    let measured = [("object", 0.1342), ("ground", 0.0733)];
    for ((name, case), (_, want)) in cases.iter().zip(measured) {
        let config = TruthConfig::default();
        let truth = raytrace_spheres(&lighting, &case.positions, &case.normals, &spheres, &config);
        let floor: Vec<[f32; 3]> =
            projected_visibility(4, &case.positions, &case.normals, &spheres, &config)
                .iter()
                .zip(&case.normals)
                .map(|(g, &n)| ctx.lh.shade(n, g))
                .collect();
        let floor = rel_rms(&floor, &truth);
        let plain = rel_rms(&frame(&ctx, case, &spheres, hyb), &truth);
        let merged = rel_rms(&frame(&merged_ctx, case, &spheres, hyb), &truth);
        let products = rel_rms(
            &frame(&ctx, case, &spheres, VisibilityMethod::Products),
            &truth,
        );
        println!(
            "{name}: truncation floor {floor:.4}, products {products:.4}, HYB {plain:.4}, HYB + merge {merged:.4}"
        );
        assert!(
            merged <= want * TOL_MEASURED,
            "{name}: HYB + merge {merged} vs measured {want}"
        );
        // The remedy helps (or at least does not hurt) on both kinds of receivers.
        assert!(
            merged <= plain * 1.01,
            "{name}: merge {merged} vs plain HYB {plain}"
        );
    }
}

/// The SIMD kernel reads the merged caps the scalar reference sums: same coefficients
/// up to the kernel's f32 rounding and its table lerp (the same table).
const TOL_KERNEL_REL: f64 = 2e-3;

#[test]
fn the_frame_kernel_matches_the_scalar_merged_reference() {
    let (_, ctx, spheres, cases) = elephant_cases();
    let merge = OverlapMerge::default();
    let merged_ctx = FrameContext {
        overlap: Some(merge),
        ..ctx.clone()
    };
    let exact = VisibilityMethod::Shexp(ExpMethod::Exact);
    let nc = n_coeffs(4);
    for (name, case) in &cases {
        let kernel = frame(&merged_ctx, case, &spheres, exact);
        let mut worst = 0.0f64;
        for (i, (&p, &n)) in case.positions.iter().zip(&case.normals).enumerate() {
            let mut f = [0.0f32; MAX_COEFFS];
            accumulate_log_merged(&ctx.shexp, p, n, &spheres, merge, &mut f);
            let mut g = [0.0f32; MAX_COEFFS];
            ctx.shexp.exp(ExpMethod::Exact, &f[..nc], &mut g[..nc]);
            let want = ctx.lh.shade(n, &g[..nc]);
            let scale = want.iter().map(|x| x.abs()).fold(1e-3, f32::max) as f64;
            for c in 0..3 {
                worst = worst.max(f64::from((kernel[i][c] - want[c]).abs()) / scale);
            }
        }
        println!("{name}: worst kernel vs reference {worst:.2e}");
        assert!(worst < TOL_KERNEL_REL, "{name}: {worst}");
    }
}
