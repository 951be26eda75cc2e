//! The deterministic truth rules of `prt_shexp::truth`: exact on one cap, convergent on
//! overlapping caps, and equal to plain ray casting at the spheres.

use glam::Vec3;
use prt_geom::{Ray, Rng, Sphere, intersect_sphere};
use prt_sh::{Window, cap_visibility_zh, n_coeffs, rotate_zonal};
use prt_shexp::truth::{TruthConfig, hemisphere_rule, project_cap_union, raytrace_spheres};

/// f32 basis evaluation and f32 rotation: rounding only.
const TOL_EXACT: f64 = 2e-5;

#[test]
fn one_cap_projects_to_its_closed_form_zh() {
    for n in [4usize, 6] {
        for alpha_deg in [5.0f64, 20.0, 45.0, 89.0] {
            let axis = Vec3::new(0.3, 0.5, 0.8).normalize().as_dvec3().to_array();
            let a = alpha_deg.to_radians();
            let zh: Vec<f32> = cap_visibility_zh(n, a).iter().map(|&x| x as f32).collect();
            let mut closed = vec![0.0f32; n_coeffs(n)];
            rotate_zonal(&zh, axis.map(|x| x as f32), &mut closed);
            // The smallest rule that is exact for degree n − 1 in each variable.
            for (n_z, n_phi) in [(n / 2 + 1, n + 1), (23, 46)] {
                let q = project_cap_union(n, &[(axis, a.cos())], n_z, n_phi);
                let err = q
                    .iter()
                    .zip(&closed)
                    .map(|(a, &b)| (a - b as f64).abs())
                    .fold(0.0, f64::max);
                assert!(
                    err < TOL_EXACT,
                    "n={n} α={alpha_deg} rule {n_z}×{n_phi}: {err}"
                );
            }
        }
    }
}

#[test]
fn hemisphere_rule_weights_are_the_cosine_measure() {
    let w: f64 = hemisphere_rule([0.0, 1.0, 0.0], 8, 16)
        .iter()
        .map(|p| p.1)
        .sum();
    assert!((w - 1.0).abs() < 1e-12, "{w}");
}

/// Random overlapping caps above the horizon of +z.
fn overlapping_caps(rng: &mut Rng, k: usize) -> Vec<([f64; 3], f64)> {
    (0..k)
        .map(|_| {
            let a = rng.uniform_f32() as f64 * 0.6 + 0.1;
            let z = (a.sin() + (1.0 - a.sin()) * rng.uniform_f32() as f64).min(1.0);
            let phi = std::f64::consts::TAU * rng.uniform_f32() as f64;
            let r = (1.0 - z * z).sqrt();
            ([r * phi.cos(), r * phi.sin(), z], a.cos())
        })
        .collect()
}

/// Measured: doubling the rule from 23 × 46 to 46 × 92 nodes per cap changes the
/// projection of 12 overlapping caps (6°–40°) by 7.2e-3 relative L2 at most over 20
/// sets, and 46 × 92 → 92 × 184 by 2.2e-3 (order ≈ 1.7: the partition's error at the
/// overlap boundaries), 6 bands; 1e-2 = the first figure × 1.4.
const TOL_CONVERGED: f64 = 1e-2;

#[test]
fn overlapping_caps_converge_under_refinement() {
    let mut rng = Rng::new(17);
    let (mut worst, mut worst_fine) = (0.0f64, 0.0f64);
    for _ in 0..20 {
        let caps = overlapping_caps(&mut rng, 12);
        let coarse = project_cap_union(6, &caps, 23, 46);
        let fine = project_cap_union(6, &caps, 46, 92);
        let finer = project_cap_union(6, &caps, 92, 184);
        let d = |a: &[f64], b: &[f64]| {
            let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
            let den: f64 = b.iter().map(|y| y * y).sum();
            (num / den).sqrt()
        };
        worst = worst.max(d(&coarse, &fine));
        worst_fine = worst_fine.max(d(&fine, &finer));
    }
    println!(
        "12 overlapping caps, 6 bands: 23×46 vs 46×92 differ by {worst:.2e} at most, 46×92 vs 92×184 by {worst_fine:.2e}"
    );
    assert!(worst < TOL_CONVERGED, "{worst}");
    // The aggregate difference shrinks with the node spacing (single sets oscillate:
    // the overlap boundaries cross the nodes).
    assert!(worst_fine < worst, "{worst_fine} vs {worst}");
}

/// Measured: 2.3e-3 relative RMS between the cap-partition rule (23 × 46 per cap) and
/// 256 × 512 rays on the cosine-weighted hemisphere (both err at first order where cap
/// edges cross their nodes); 3e-3 = measured × 1.3.
const TOL_VS_RAYS: f64 = 3e-3;

#[test]
fn sphere_truth_equals_ray_casting_at_the_spheres() {
    let mut rng = Rng::new(3);
    let spheres: Vec<Sphere> = (0..20)
        .map(|_| Sphere {
            center: Vec3::new(
                rng.uniform_f32() * 3.0 - 1.5,
                0.2 + rng.uniform_f32() * 0.8,
                rng.uniform_f32() * 3.0 - 1.5,
            ),
            radius: 0.1 + 0.3 * rng.uniform_f32(),
        })
        .collect();
    let n = 64;
    let positions: Vec<Vec3> = (0..n)
        .map(|i| Vec3::new((i % 8) as f32 * 0.3 - 1.0, 0.0, (i / 8) as f32 * 0.3 - 1.0))
        .collect();
    let normals = vec![Vec3::Y; n];
    let mut rgb = vec![[0.0f32; 3]; 16];
    rgb[0] = [3.0, 3.0, 3.0];
    rgb[2] = [1.5, 1.5, 1.5];
    rgb[3] = [0.5, 0.2, 0.1];
    let light = prt_sh::ShLight::from_rgb(&rgb).windowed(Window::shexp_default(4));
    let quad = raytrace_spheres(
        &light,
        &positions,
        &normals,
        &spheres,
        &TruthConfig::default(),
    );
    let rule = hemisphere_rule([0.0, 1.0, 0.0], 256, 512);
    let (mut se, mut mean) = (0.0f64, 0.0f64);
    for (i, &p) in positions.iter().enumerate() {
        let seen: Vec<Sphere> = spheres
            .iter()
            .filter_map(|s| {
                prt_shexp::cull::effective_sphere(p, Vec3::Y, s.center, s.radius).map(|(c, r)| {
                    Sphere {
                        center: c,
                        radius: r,
                    }
                })
            })
            .collect();
        let mut sum = 0.0f64;
        for (d, w) in &rule {
            let dir = Vec3::from_array(d.map(|x| x as f32));
            let ray = Ray::new(p, dir);
            if !seen
                .iter()
                .any(|s| intersect_sphere(&ray, s, f32::INFINITY).is_some())
            {
                sum += w * light.eval(dir.to_array())[0] as f64;
            }
        }
        se += (sum - quad[i][0] as f64).powi(2);
        mean += sum;
    }
    let rel = (se / n as f64).sqrt() / (mean / n as f64);
    println!("cap-partition truth vs 256×512 rays: {rel:.2e} relative RMS");
    assert!(rel < TOL_VS_RAYS, "{rel}");
}
