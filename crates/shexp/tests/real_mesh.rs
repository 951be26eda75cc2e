//! SHEXP on a real mesh under a real environment map, against ray-cast ground truth:
//! the accuracy targets of issue 4 as assertions. HYB and adaptive PS* stay within
//! 1.25× of the per-blocker product method's error; OL within 2× where ‖f̂‖ ≤ 1.5.

use glam::Vec3;
use prt_sh::{ExpMethod, n_coeffs};
use prt_shexp::{
    ShadeMethod, VisibilityMethod,
    receiver::accumulate_log,
    truth::{TruthConfig, raytrace_spheres},
};

mod common;

#[test]
fn methods_meet_the_accuracy_targets_on_the_elephant() {
    let n_bands = 4;
    let (mesh, lighting, ctx) = common::lit_asset("elephant.off", "sky_512x256.exr", n_bands);
    let set = prt_sphereset::fit_octree(
        &mesh,
        &prt_sphereset::OctreeConfig {
            n_spheres: 32,
            ..Default::default()
        },
    )
    .expect("octree fit");
    let stride = 9;
    let positions: Vec<Vec3> = mesh.positions.iter().step_by(stride).copied().collect();
    let normals: Vec<Vec3> = mesh
        .normals
        .iter()
        .step_by(stride)
        .map(|n| n.normalize())
        .collect();
    let truth = raytrace_spheres(
        &lighting,
        &positions,
        &normals,
        &set.spheres,
        &TruthConfig {
            n_samples: 1024,
            ..Default::default()
        },
    );
    let lum = |c: [f32; 3]| prt_scene::luminance(c) as f64;
    let mean_truth = truth.iter().map(|c| lum(*c)).sum::<f64>() / truth.len() as f64;
    let rel_rms = |v: &[[f32; 3]], keep: &dyn Fn(usize) -> bool| -> f64 {
        let (mut se, mut k) = (0.0, 0usize);
        for i in (0..v.len()).filter(|&i| keep(i)) {
            se += (lum(v[i]) - lum(truth[i])).powi(2);
            k += 1;
        }
        (se / k.max(1) as f64).sqrt() / mean_truth
    };
    let shade = |m: VisibilityMethod| {
        let mut out = vec![[0.0f32; 3]; positions.len()];
        prt_shexp::shade(
            &ctx,
            &ShadeMethod::Visibility(m).into(),
            &positions,
            &normals,
            &set.spheres,
            None,
            &mut out,
        );
        out
    };
    let all = |_: usize| true;
    let products = shade(VisibilityMethod::Products);
    let e_products = rel_rms(&products, &all);
    let e_hyb = rel_rms(
        &shade(VisibilityMethod::Shexp(ExpMethod::Hyb { threshold: 0.25 })),
        &all,
    );
    let e_ps = rel_rms(
        &shade(VisibilityMethod::Shexp(ExpMethod::PsAdaptive {
            terms: 4,
            threshold: 1.0,
        })),
        &all,
    );
    // OL where the accumulated ‖f̂‖ ≤ 1.5.
    let nc = n_coeffs(n_bands);
    let small: Vec<bool> = (0..positions.len())
        .map(|i| {
            let mut f = vec![0.0f32; nc];
            accumulate_log(&ctx.shexp, positions[i], normals[i], &set.spheres, &mut f);
            prt_sh::exp::norm_without_dc(&f) <= 1.5
        })
        .collect();
    let in_range = |i: usize| small[i];
    let ol = shade(VisibilityMethod::Shexp(ExpMethod::Ol));
    let (e_ol, e_products_small) = (rel_rms(&ol, &in_range), rel_rms(&products, &in_range));
    println!(
        "elephant, {} receivers: products {e_products:.4}, HYB {e_hyb:.4}, PS* {e_ps:.4}; ‖f̂‖ ≤ 1.5 ({} receivers): OL {e_ol:.4} vs products {e_products_small:.4}",
        positions.len(),
        small.iter().filter(|&&s| s).count()
    );
    assert!(
        e_hyb <= 1.25 * e_products,
        "HYB {e_hyb} vs products {e_products}"
    );
    assert!(
        e_ps <= 1.25 * e_products,
        "PS* {e_ps} vs products {e_products}"
    );
    assert!(
        e_ol <= 2.0 * e_products_small,
        "OL {e_ol} vs products {e_products_small} where ‖f̂‖ ≤ 1.5"
    );
    assert!(
        e_products < 0.2,
        "the product baseline itself: {e_products}"
    );
}

#[test]
fn baked_self_visibility_beats_own_spheres_on_the_elephant() {
    use prt_shexp::{
        selfvis::{SelfVisibilityConfig, bake_self_visibility},
        truth::raytrace_mesh,
    };
    let n_bands = 4;
    let (mesh, lighting, ctx) = common::lit_asset("elephant.off", "studio_512x256.exr", n_bands);
    // The variational set (E ≈ 1 on the elephant), the best spheres the toolkit fits.
    let set = prt_sphereset::fit_variational(
        &mesh,
        &prt_sphereset::VariationalConfig {
            n_spheres: 32,
            ..Default::default()
        },
        &|_, _| {},
    )
    .expect("variational fit");
    let accel = prt_accel::Bvh::build(
        &prt_accel::Geometry {
            positions: &mesh.positions,
            triangles: &mesh.triangles,
            spheres: &[],
        },
        prt_accel::Backend::Obvhs,
    )
    .expect("accel");
    let stride = 7;
    let positions: Vec<Vec3> = mesh.positions.iter().step_by(stride).copied().collect();
    let normals: Vec<Vec3> = mesh
        .normals
        .iter()
        .step_by(stride)
        .map(|n| n.normalize())
        .collect();
    let offset = mesh.ray_offset();
    let truth = raytrace_mesh(
        &lighting,
        &accel,
        &positions,
        &normals,
        &TruthConfig {
            n_samples: 1024,
            seed: 3,
            offset,
        },
    );
    let bake = bake_self_visibility(
        &ctx.shexp,
        &positions,
        &normals,
        &accel,
        &SelfVisibilityConfig {
            n_samples: 1024,
            seed: 5,
            offset,
            ..Default::default()
        },
        &|_, _| {},
    );
    let lum = |c: [f32; 3]| prt_scene::luminance(c) as f64;
    let mean = truth.iter().map(|c| lum(*c)).sum::<f64>() / truth.len() as f64;
    let err = |v: &[[f32; 3]]| {
        (v.iter()
            .zip(&truth)
            .map(|(a, b)| (lum(*a) - lum(*b)).powi(2))
            .sum::<f64>()
            / v.len() as f64)
            .sqrt()
            / mean
    };
    let method =
        ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::Hyb { threshold: 0.25 }));
    let mut with_spheres = vec![[0.0f32; 3]; positions.len()];
    prt_shexp::shade(
        &ctx,
        &method.into(),
        &positions,
        &normals,
        &set.spheres,
        None,
        &mut with_spheres,
    );
    let mut with_bake = vec![[0.0f32; 3]; positions.len()];
    prt_shexp::shade(
        &ctx,
        &method.into(),
        &positions,
        &normals,
        &[],
        Some(&bake.logs),
        &mut with_bake,
    );
    let (e_spheres, e_bake) = (err(&with_spheres), err(&with_bake));
    println!(
        "elephant vs ray-traced mesh: own spheres {e_spheres:.4}, baked self-visibility {e_bake:.4}"
    );
    assert!(
        e_bake < 0.7 * e_spheres,
        "baked self-visibility {e_bake} vs spheres {e_spheres}"
    );

    // Rotating the bake with the object equals baking the rotated object.
    let rotation = glam::Mat3::from_rotation_y(0.7) * glam::Mat3::from_rotation_x(-0.4);
    let mut rotated = Vec::new();
    bake.rotated(rotation, &mut rotated);
    let turned: Vec<Vec3> = mesh.positions.iter().map(|&p| rotation * p).collect();
    let accel_turned = prt_accel::Bvh::build(
        &prt_accel::Geometry {
            positions: &turned,
            triangles: &mesh.triangles,
            spheres: &[],
        },
        prt_accel::Backend::Obvhs,
    )
    .expect("accel");
    let p2: Vec<Vec3> = positions.iter().map(|&p| rotation * p).collect();
    let n2: Vec<Vec3> = normals.iter().map(|&n| rotation * n).collect();
    let rebaked = bake_self_visibility(
        &ctx.shexp,
        &p2,
        &n2,
        &accel_turned,
        &SelfVisibilityConfig {
            n_samples: 1024,
            seed: 5,
            offset,
            ..Default::default()
        },
        &|_, _| {},
    );
    let mut a = vec![[0.0f32; 3]; p2.len()];
    let mut b = vec![[0.0f32; 3]; p2.len()];
    prt_shexp::shade(&ctx, &method.into(), &p2, &n2, &[], Some(&rotated), &mut a);
    prt_shexp::shade(
        &ctx,
        &method.into(),
        &p2,
        &n2,
        &[],
        Some(&rebaked.logs),
        &mut b,
    );
    let mean_b = b.iter().map(|c| lum(*c)).sum::<f64>() / b.len() as f64;
    let diff = (a
        .iter()
        .zip(&b)
        .map(|(x, y)| (lum(*x) - lum(*y)).powi(2))
        .sum::<f64>()
        / a.len() as f64)
        .sqrt()
        / mean_b;
    // Only the Monte Carlo noise of two bakes with different ray directions remains.
    assert!(diff < 0.03, "rotated bake vs rebake: relative RMS {diff}");
}
