//! Analytic tests of lookup, layout conversions, rotation and SH projection.

use std::f32::consts::PI;

use glam::{Mat3, Vec3};
use prt_envmap::*;
use prt_scene::{cube_direction, latlong_pixel_solid_angle, latlong_uv};
use prt_sh::ShLight;

/// f32 round-off of the basis accumulated over ~10⁵ pixels in f64.
const TOL_CONSTANT_PROJECTION: f32 = 1e-5;
/// The map holds the function's values at pixel centres, not its pixel means, which
/// costs O(Δ²) at 256×128; measured 2.0e-5 relative to the DC term.
const TOL_SH_ROUND_TRIP: f32 = 1e-4;
/// Bilinear resampling of a smooth (4-band) map through a 64² cube and back at 256×128:
/// measured max relative error 4.0e-3 (two bilinear reconstructions and box filters).
const TOL_CUBE_ROUND_TRIP: f32 = 1e-2;

fn integral(map: &EnvironmentMap) -> [f64; 3] {
    let mut s = [0.0f64; 3];
    for j in 0..map.height {
        let dw = latlong_pixel_solid_angle(j, map.width, map.height);
        for i in 0..map.width {
            let t = map.texel(i, j);
            for c in 0..3 {
                s[c] += dw * f64::from(t[c]);
            }
        }
    }
    s
}

/// A smooth positive test function: a 4-band SH expansion with a large constant term.
fn smooth_coeffs() -> ShLight {
    let rgb: Vec<[f32; 3]> = (0..16)
        .map(|i| {
            if i == 0 {
                [6.0, 5.0, 4.0]
            } else {
                let x = (i as f32 * 0.754_877_7).fract() - 0.5;
                [x, -0.7 * x, 0.3 + 0.2 * x]
            }
        })
        .collect();
    ShLight::from_rgb(&rgb)
}

/// A narrow bright spot around `centre` on a dim background.
fn spot_map(centre: Vec3, width: u32, height: u32) -> EnvironmentMap {
    EnvironmentMap::from_fn(width, height, |d| {
        let c = d.dot(centre);
        let s = (80.0 * (c - 1.0)).exp();
        [0.01 + 100.0 * s, 0.01 + 50.0 * s, 0.01]
    })
}

fn argmax_direction(map: &EnvironmentMap) -> Vec3 {
    let k = (0..map.texels.len())
        .max_by(|&a, &b| map.texels[a][0].total_cmp(&map.texels[b][0]))
        .unwrap();
    let (i, j) = (k as u32 % map.width, k as u32 / map.width);
    prt_scene::latlong_direction(
        (i as f32 + 0.5) / map.width as f32,
        (j as f32 + 0.5) / map.height as f32,
    )
}

#[test]
fn constant_map_projects_to_dc_term() {
    let c = [0.5f32, 1.0, 2.0];
    let map = EnvironmentMap::constant(128, 64, c);
    let sh = project_sh(&map, 4);
    let s4pi = (4.0 * PI).sqrt();
    assert_eq!((sh.n_bands(), sh.window()), (4, prt_sh::Window::None));
    assert!(sh.is_finite());
    let sh = sh.to_rgb();
    for k in 0..3 {
        assert!((sh[0][k] - s4pi * c[k]).abs() < TOL_CONSTANT_PROJECTION * s4pi * c[k]);
    }
    for (i, coeff) in sh.iter().enumerate().skip(1) {
        for k in 0..3 {
            assert!(
                coeff[k].abs() < TOL_CONSTANT_PROJECTION * c[k],
                "coefficient {i}: {coeff:?} {}",
                coeff[k] / c[k]
            );
        }
    }
}

#[test]
fn solid_angles_sum_to_four_pi_for_odd_sizes() {
    for (w, h) in [(3, 1), (17, 9), (1000, 333)] {
        let total: f64 = (0..h)
            .map(|j| latlong_pixel_solid_angle(j, w, h) * f64::from(w))
            .sum();
        assert!(
            (total - 4.0 * std::f64::consts::PI).abs() < 1e-12,
            "{w}×{h}: {total}"
        );
    }
}

#[test]
fn sh_function_projects_back_to_its_coefficients() {
    let want = smooth_coeffs();
    let map = eval_sh_map(&want, 256, 128);
    let got = project_sh(&map, 4).to_rgb();
    let want = want.to_rgb();
    let scale = want[0][0];
    let worst = got
        .iter()
        .zip(&want)
        .flat_map(|(g, w)| (0..3).map(move |k| (g[k] - w[k]).abs()))
        .fold(0.0, f32::max);
    assert!(
        worst < TOL_SH_ROUND_TRIP * scale,
        "max coefficient error {worst} of {scale}"
    );
    // Projecting onto more bands than the function has gives zeros in the extra bands.
    let got = project_sh(&map, 6).to_rgb();
    assert!(
        got[16..]
            .iter()
            .flatten()
            .all(|x| x.abs() < TOL_SH_ROUND_TRIP * scale)
    );
}

#[test]
fn spot_orientation_survives_sh_and_every_layout() {
    let centre = Vec3::new(0.6, 0.48, -0.64).normalize();
    let map = spot_map(centre, 256, 128);
    assert!(argmax_direction(&map).dot(centre) > 0.999);
    // Band 1 is √(3/4π)(y, z, x): its vector points at the spot.
    let sh = project_sh(&map, 2).to_rgb();
    let b1 = Vec3::new(sh[3][0], sh[1][0], sh[2][0]).normalize();
    assert!(b1.dot(centre) > 0.999, "band-1 direction {b1}");
    // Lookups at the spot are bright, and away from it dim.
    assert!(sample_bilinear(&map, centre)[0] > 50.0);
    assert!(sample_bilinear(&map, -centre)[0] < 0.1);

    let cube = cube_from_latlong(&map, 32, 2);
    assert!(sample_cube_bilinear(&cube, centre)[0] > 30.0);
    let back = latlong_from_cube(&cube, 256, 128, 2);
    assert!(argmax_direction(&back).dot(centre) > 0.995);

    let probe = probe_from_latlong(&map, 256, 2);
    let back = latlong_from_probe(&probe, 256, 128, 2);
    assert!(argmax_direction(&back).dot(centre) > 0.995);

    let cross = cross_from_latlong(&map, 64, 2);
    let back = latlong_from_cross(&cross, 256, 128, 2);
    assert!(argmax_direction(&back).dot(centre) > 0.995);
}

#[test]
fn cube_texel_of_spot_is_on_the_expected_face() {
    // A spot at +Z sits at the centre of face 4; one at +X at the centre of face 0.
    for (centre, face) in [
        (Vec3::Z, CubeFace::PosZ),
        (Vec3::X, CubeFace::PosX),
        (-Vec3::Y, CubeFace::NegY),
    ] {
        let cube = cube_from_latlong(&spot_map(centre, 256, 128), 16, 2);
        let (best_face, best_idx) = (0..6)
            .flat_map(|f| (0..256).map(move |k| (f, k)))
            .max_by(|a, b| cube.faces[a.0][a.1][0].total_cmp(&cube.faces[b.0][b.1][0]))
            .unwrap();
        assert_eq!(best_face, face as usize);
        let (i, j) = (best_idx % 16, best_idx / 16);
        let d = cube_direction(face, (i as f32 + 0.5) / 16.0, (j as f32 + 0.5) / 16.0);
        assert!(d.dot(centre) > 0.99);
    }
}

#[test]
fn latlong_cube_latlong_round_trip_is_close() {
    let map = eval_sh_map(&smooth_coeffs(), 256, 128);
    let cube = cube_from_latlong(&map, 64, 2);
    let back = latlong_from_cube(&cube, 256, 128, 2);
    let mut worst = 0.0f32;
    for (a, b) in map.texels.iter().zip(&back.texels) {
        for k in 0..3 {
            worst = worst.max((a[k] - b[k]).abs() / a[k].abs().max(1.0));
        }
    }
    assert!(worst < TOL_CUBE_ROUND_TRIP, "max relative error {worst}");
}

#[test]
fn conversions_preserve_total_energy() {
    let map = eval_sh_map(&smooth_coeffs(), 128, 64);
    let e0 = integral(&map);
    let cube = cube_from_latlong(&map, 32, 2);
    let probe = probe_from_latlong(&map, 128, 3);
    let cross = cross_from_latlong(&map, 32, 2);
    let strip = strip_from_cube(&cube, true);
    for (name, m) in [
        ("cube", latlong_from_cube(&cube, 128, 64, 2)),
        ("probe", latlong_from_probe(&probe, 128, 64, 2)),
        ("cross", latlong_from_cross(&cross, 128, 64, 2)),
        (
            "strip",
            latlong_from_cube(&cube_from_strip(&strip), 128, 64, 2),
        ),
    ] {
        let e = integral(&m);
        for k in 0..3 {
            // Bilinear resampling of a smooth map loses well under 0.5 % of its energy;
            // the probe's rim (all of -Z squeezed into one ring) is the weakest.
            assert!(
                ((e[k] - e0[k]) / e0[k]).abs() < 5e-3,
                "{name}: {e:?} vs {e0:?}"
            );
        }
    }
}

#[test]
fn rotation_about_y_moves_plus_z_to_plus_x() {
    // The texel at +Z (image centre) is marked; rotating by +90° about Y maps +Z to +X,
    // so the mark appears at u = 0.25.
    let map = spot_map(Vec3::Z, 128, 64);
    let r = Mat3::from_rotation_y(PI / 2.0);
    assert!((r * Vec3::Z - Vec3::X).length() < 1e-6);
    let rotated = rotate(&map, r, 1);
    let d = argmax_direction(&rotated);
    assert!(d.dot(Vec3::X) > 0.999, "spot moved to {d}");
    let (u, v) = latlong_uv(d);
    assert!((u - 0.25).abs() < 1.0 / 128.0 && (v - 0.5).abs() < 1.0 / 64.0);
    // Rotating SH coefficients' band 1 agrees with rotating the map.
    let sh = project_sh(&rotated, 2).to_rgb();
    let b1 = Vec3::new(sh[3][0], sh[1][0], sh[2][0]).normalize();
    assert!(b1.dot(Vec3::X) > 0.999);
}

#[test]
fn rotation_by_identity_is_exact_and_inverse_round_trips() {
    let map = eval_sh_map(&smooth_coeffs(), 64, 32);
    let same = rotate(&map, Mat3::IDENTITY, 1);
    for (a, b) in map.texels.iter().zip(&same.texels) {
        // Only the f32 round trip of (u, v) through a direction moves the bilinear weights.
        assert!((a[0] - b[0]).abs() < 1e-3 * a[0].abs().max(1.0));
    }
    let r = Mat3::from_euler(glam::EulerRot::YXZ, 0.7, -0.3, 0.2);
    let back = rotate(&rotate(&map, r, 1), r.transpose(), 1);
    let worst = map
        .texels
        .iter()
        .zip(&back.texels)
        .map(|(a, b)| (a[0] - b[0]).abs())
        .fold(0.0, f32::max);
    assert!(worst < 0.05 * map.texels[0][0].abs().max(1.0), "{worst}");
}

#[test]
fn projection_of_an_overflowing_map_is_not_finite() {
    // Texels near f32::MAX are finite, but their SH sums are not representable in f32:
    // callers refuse such a light through `is_finite`.
    let map = EnvironmentMap::constant(16, 8, [3e38, 1.0, 1.0]);
    let sh = project_sh(&map, 2);
    assert!(!sh.is_finite());
    assert!(project_sh(&EnvironmentMap::constant(16, 8, [1.0; 3]), 2).is_finite());
}
