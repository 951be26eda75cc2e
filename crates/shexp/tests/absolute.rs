//! Absolute accuracy of products, HYB and PS*-2 against the deterministic ray-cast
//! sphere truth (`prt_shexp::truth::raytrace_spheres`), not only against each other: a
//! bug shared by SHEXP and the products would fail here. Object vertices of the
//! elephant (they see many overlapping caps, up to 90°) and ground vertices under it.
//! Bounds are the figures measured here × 1.25 (measured values in comments): the
//! slack covers toolchain rounding, not a change of method.

use prt_sh::{ExpMethod, PS2_THRESHOLD};
use prt_shexp::{
    FrameContext, ShadeMethod, VisibilityMethod,
    cull::seen_cap,
    truth::{TruthConfig, raytrace_spheres},
};

mod common;

/// Slack on a figure measured here.
const TOL_MEASURED: f64 = 1.25;

use common::Receivers as Case;

fn errors(
    ctx: &FrameContext,
    lighting: &prt_sh::ShLight,
    spheres: &[prt_geom::Sphere],
    case: &Case,
) -> [f64; 4] {
    let truth = raytrace_spheres(
        lighting,
        &case.positions,
        &case.normals,
        spheres,
        &TruthConfig::default(),
    );
    let lum = |c: [f32; 3]| prt_scene::luminance(c) as f64;
    let mean = truth.iter().map(|c| lum(*c)).sum::<f64>() / truth.len() as f64;
    let caps: Vec<(usize, f32)> = case
        .positions
        .iter()
        .zip(&case.normals)
        .map(|(&p, &n)| {
            let seen: Vec<f32> = spheres
                .iter()
                .filter_map(|s| seen_cap(p, n, s.center, s.radius).map(|c| c.alpha))
                .collect();
            (seen.len(), seen.iter().copied().fold(0.0, f32::max))
        })
        .collect();
    let mean_caps = caps.iter().map(|c| c.0).sum::<usize>() as f64 / caps.len() as f64;
    let max_alpha = caps.iter().map(|c| c.1).fold(0.0, f32::max).to_degrees();
    let methods = [
        VisibilityMethod::Products,
        VisibilityMethod::Shexp(ExpMethod::Hyb { threshold: 0.25 }),
        VisibilityMethod::Shexp(ExpMethod::Ps2 {
            threshold: PS2_THRESHOLD,
        }),
        VisibilityMethod::Shexp(ExpMethod::Exact),
    ];
    let e = methods.map(|m| {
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
        let se: f64 = out
            .iter()
            .zip(&truth)
            .map(|(a, b)| (lum(*a) - lum(*b)).powi(2))
            .sum();
        (se / out.len() as f64).sqrt() / mean
    });
    println!(
        "{} receivers, {mean_caps:.1} caps each (largest {max_alpha:.0}°): products {:.4}, HYB {:.4}, PS*-2 {:.4}, exact {:.4}",
        case.positions.len(),
        e[0],
        e[1],
        e[2],
        e[3]
    );
    e
}

#[test]
fn products_hyb_and_ps2_against_the_sphere_truth() {
    let (lighting, ctx, spheres, object, ground) = common::elephant_cases();
    // Measured (4 bands, sky_512x256, 40 octree spheres, 23 × 46 rule per cap):
    // object vertices (309, 20.3 caps each, largest 86°): products 0.1445, HYB 0.1357,
    // PS*-2 0.1341 (exact exponentiation 0.1333); ground vertices (576, 38.0 caps each,
    // largest 85°): products 0.1686, HYB 0.1352, PS*-2 0.1365 (exact 0.1308). Most of it
    // is overlap darkening and SH truncation, which no exponentiation removes.
    let measured_object = [0.1445, 0.1357, 0.1341];
    let measured_ground = [0.1686, 0.1352, 0.1365];
    for (name, case, measured) in [
        ("object", &object, measured_object),
        ("ground", &ground, measured_ground),
    ] {
        let e = errors(&ctx, &lighting, &spheres, case);
        for (label, got, want) in [
            ("products", e[0], measured[0]),
            ("HYB", e[1], measured[1]),
            ("PS*-2", e[2], measured[2]),
        ] {
            assert!(
                got <= want * TOL_MEASURED,
                "{name} vertices: {label} {got} vs measured {want}"
            );
        }
    }
}
