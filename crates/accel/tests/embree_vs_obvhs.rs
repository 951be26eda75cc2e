//! Embree 3 and obvhs must give the same visibility bits and closest-hit distances on real
//! meshes. Runs only with the `embree` feature (CI installs `libembree-dev` and enables it).
#![cfg(feature = "embree")]

mod common;

use prt_accel::{Backend, Bvh, Geometry, workload};

/// Largest tolerated fraction of rays on which the backends disagree. Both use Möller–Trumbore
/// in f32 but with different operation orders (Embree tests edges against a scaled
/// determinant, SIMD-wide), so a ray passing within an ulp of an edge shared by two triangles,
/// or grazing a silhouette, can fall in on one side and out on the other. Such rays have
/// measure ~(f32 ulp / triangle size) per edge crossed: with ~10⁻⁷ relative precision and ~50
/// edges near a ray's path, ~10⁻⁵ of rays; 10⁻⁴ leaves a margin and still catches any real
/// traversal bug (which shows up as whole-percent disagreement).
const TOL_DISAGREE_FRACTION: f64 = 1e-4;
/// Relative difference of closest-hit `t` on rays both backends hit: both solve the same
/// ray–plane equation in f32, a few ulps apart; 1e-4 also admits picking the other triangle
/// of an edge at equal t.
const TOL_T_REL: f32 = 1e-4;

fn compare(m: &common::Mesh, name: &str, n_points: usize) {
    let g = Geometry {
        positions: &m.positions,
        triangles: &m.triangles,
        spheres: &[],
    };
    let cfg = workload::SurfaceRays {
        n_points,
        rays_per_point: 32,
        ..Default::default()
    };
    let rays = workload::surface_hemisphere_rays(&m.positions, &m.triangles, &cfg);
    let ob = Bvh::build(&g, Backend::Obvhs).unwrap();
    let em = Bvh::build(&g, Backend::Embree).unwrap();
    let n = rays.len();
    let (mut occ_o, mut occ_e) = (vec![false; n], vec![false; n]);
    ob.occluded_batch(&rays, f32::INFINITY, &mut occ_o);
    em.occluded_batch(&rays, f32::INFINITY, &mut occ_e);
    let (mut hit_o, mut hit_e) = (vec![None; n], vec![None; n]);
    ob.intersect_batch(&rays, &mut hit_o);
    em.intersect_batch(&rays, &mut hit_e);

    let occ_diff = occ_o.iter().zip(&occ_e).filter(|(a, b)| a != b).count();
    let n_occ = occ_o.iter().filter(|&&o| o).count();
    let (mut hit_diff, mut t_bad, mut prim_diff) = (0, 0, 0);
    for (a, b) in hit_o.iter().zip(&hit_e) {
        match (a, b) {
            (Some(a), Some(b)) => {
                if (a.t - b.t).abs() > TOL_T_REL * a.t.abs().max(b.t.abs()) {
                    t_bad += 1;
                }
                prim_diff += usize::from(a.prim_idx != b.prim_idx);
            }
            (None, None) => {}
            _ => hit_diff += 1,
        }
    }
    println!(
        "{name}: {n} rays, {:.4} occluded, visibility disagreements {occ_diff}, hit/miss \
         disagreements {hit_diff}, t beyond tolerance {t_bad}, other triangle {prim_diff}",
        n_occ as f64 / n as f64
    );
    let max_diff = (TOL_DISAGREE_FRACTION * n as f64).floor() as usize;
    assert!(
        occ_diff <= max_diff,
        "{name}: {occ_diff} visibility disagreements of {n}"
    );
    assert!(
        hit_diff <= max_diff,
        "{name}: {hit_diff} hit/miss disagreements of {n}"
    );
    assert!(
        t_bad <= max_diff,
        "{name}: {t_bad} closest-hit t beyond {TOL_T_REL} relative"
    );
    assert!(
        n_occ > n / 20,
        "{name}: odd workload, only {n_occ} occluded"
    );
}

#[test]
fn embree_and_obvhs_agree_on_elephant() {
    compare(&common::asset_mesh("elephant.off"), "elephant", 10_000);
}

#[test]
fn embree_and_obvhs_agree_on_bunny00_and_armadillo() {
    for name in ["bunny00.off", "armadillo.off"] {
        if let Some(m) = common::shared_mesh(name) {
            compare(&m, name, 10_000);
        }
    }
}
