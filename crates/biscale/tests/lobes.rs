//! RTT projection and ZH lobe fitting (eqs. 4.2, 4.7).

use glam::{Mat3, Vec3};
use prt_biscale::btf::{DirSampling, MicroBrdf, Pattern, SynthConfig, synthesize};
use prt_biscale::lobes::{FitConfig, fit_cell, fit_lobes, fit_zh_fixed_axes, lobe_coeffs};
use prt_biscale::rtt::project_rtt;
use prt_biscale::shade::{shade_lobes, shade_rtt_rotated};
use prt_geom::Rng;

/// The pattern search stops at steps of 1e-4 rad; a single lobe's error then is ~1e-8 of
/// its energy; 1e-6 leaves room.
const TOL_RECOVERY: f64 = 1e-6;

fn random_axis(rng: &mut Rng) -> Vec3 {
    loop {
        let v = Vec3::new(
            rng.uniform_f32() * 2.0 - 1.0,
            rng.uniform_f32() * 2.0 - 1.0,
            rng.uniform_f32() * 2.0 - 1.0,
        );
        if v.length() > 0.2 && v.length() < 1.0 {
            return v.normalize();
        }
    }
}

#[test]
fn single_random_lobe_is_recovered_exactly() {
    let nb = 5;
    let mut rng = Rng::new(11);
    for _ in 0..8 {
        let axis = random_axis(&mut rng);
        let zh: Vec<[f32; 3]> = (0..nb)
            .map(|l| {
                let g = (0.9f32).powi(l as i32) * (0.5 + rng.uniform_f32());
                [g, 0.7 * g, 0.4 * g]
            })
            .collect();
        let target = lobe_coeffs(&[axis], &zh, nb);
        let energy: f64 = target.iter().flatten().map(|x| (*x as f64).powi(2)).sum();
        let fit = fit_cell(&target, nb, 1, None);
        assert!(
            fit[0].error / energy < TOL_RECOVERY,
            "E/energy {}",
            fit[0].error / energy
        );
        let a = fit[0].axes[0];
        assert!(a.dot(axis).abs() > 1.0 - 1e-5, "axis {a} vs {axis}");
    }
}

#[test]
fn fixed_axis_fit_is_exact_for_matching_axes() {
    let nb = 4;
    let axes = [
        Vec3::new(0.3, 0.4, 0.866).normalize(),
        Vec3::new(-0.7, 0.1, 0.7).normalize(),
    ];
    let zh: Vec<[f32; 3]> = (0..2 * nb)
        .map(|i| [1.0 / (1 + i) as f32, 0.2, 0.1])
        .collect();
    let target = lobe_coeffs(&axes, &zh, nb);
    let (_, e) = fit_zh_fixed_axes(&target, nb, &axes);
    assert!(e < 1e-9, "{e}");
}

fn small_btf(pattern: Pattern, brdf: MicroBrdf) -> prt_biscale::btf::Btf {
    synthesize(&SynthConfig {
        pattern,
        brdf,
        amplitude: 0.08,
        grid: 32,
        res: 4,
        view: DirSampling::EqualArea {
            n_theta: 2,
            n_phi: 2,
        },
        light: DirSampling::default(),
        spp: 4,
        seed: 1,
    })
}

#[test]
fn error_is_non_increasing_in_lobe_count() {
    let btf = small_btf(
        Pattern::Bricks,
        MicroBrdf::Phong {
            kd: 0.5,
            ks: 0.4,
            exponent: 12.0,
        },
    );
    let rtt = project_rtt(&btf, 4);
    let (_, rep) = fit_lobes(
        &rtt,
        &FitConfig {
            n_lobes: 4,
            coherence: true,
        },
    );
    for w in rep.error_per_n.windows(2) {
        assert!(w[1] <= w[0] * (1.0 + 1e-6) + 1e-12, "{:?}", rep.error_per_n);
    }
    assert!(
        rep.error_per_n[0] < rep.energy,
        "one lobe must explain something"
    );
}

/// Rotation is orthogonal on each SH band, so ‖rot(B) − rot(lobes)‖² = E; the per-pixel
/// values differ by at most ‖f‖·√E (Cauchy–Schwarz) plus f32 rounding (1e-4 relative).
#[test]
fn rotated_lobes_match_rotated_rtt_within_fit_error() {
    let btf = small_btf(Pattern::Bumps, MicroBrdf::Lambertian);
    let nb = 4;
    let rtt = project_rtt(&btf, nb);
    let (lobes, _) = fit_lobes(
        &rtt,
        &FitConfig {
            n_lobes: 2,
            coherence: true,
        },
    );
    let mut rng = Rng::new(5);
    let f: Vec<Vec<f32>> = (0..3)
        .map(|_| (0..nb * nb).map(|_| rng.uniform_f32() - 0.3).collect())
        .collect();
    let f_norm = f
        .iter()
        .map(|c| c.iter().map(|x| x * x).sum::<f32>().sqrt())
        .fold(0.0f32, f32::max);
    let mut scratch = vec![0.0f32; 64];
    for cell in 0..rtt.n_cells() {
        let axis = random_axis(&mut rng);
        let q = Mat3::from_axis_angle(axis, rng.uniform_f32() * 6.0);
        let fr = [f[0].as_slice(), f[1].as_slice(), f[2].as_slice()];
        let a = shade_lobes(&lobes, cell, &q, fr, &mut scratch);
        let n_view = rtt.view.len();
        let b = shade_rtt_rotated(&rtt, cell / n_view, cell % n_view, &q, fr);
        let bound = f_norm * lobes.error[cell].sqrt() + 1e-4 * (1.0 + b[0].abs());
        for c in 0..3 {
            assert!(
                (a[c] - b[c]).abs() <= bound,
                "cell {cell}: {a:?} vs {b:?}, bound {bound}"
            );
        }
    }
}

/// With Q = identity the rotated-RTT path is B · f exactly (a check of the rotation convention).
#[test]
fn identity_frame_shading_is_a_dot_product() {
    let btf = small_btf(Pattern::Weave, MicroBrdf::Lambertian);
    let nb = 3;
    let rtt = project_rtt(&btf, nb);
    let f: Vec<f32> = (0..nb * nb).map(|k| 0.1 * k as f32 - 0.2).collect();
    let fr = [f.as_slice(), f.as_slice(), f.as_slice()];
    let got = shade_rtt_rotated(&rtt, 3, 1, &Mat3::IDENTITY, fr);
    let want: f32 = rtt.cell(3, 1).iter().zip(&f).map(|(b, x)| b[0] * x).sum();
    assert!((got[0] - want).abs() < 1e-5);
}

/// The RTT's constant term is the quadrature of b: for a flat Lambertian patch
/// Σ_j w_j a cos θ_j / π · y_0 with the 8×8 equal-area rule (midpoint in cos θ, exact for a
/// linear integrand): a · y_0 exactly, up to f32 rounding.
#[test]
fn rtt_dc_of_flat_lambertian_is_albedo_times_y0() {
    let btf = small_btf(Pattern::Flat, MicroBrdf::Lambertian);
    let rtt = project_rtt(&btf, 3);
    let a = Pattern::Flat.eval(0.0, 0.0).1[0];
    let y0 = 0.5 / std::f32::consts::PI.sqrt();
    assert!((rtt.cell(0, 0)[0][0] - a * y0).abs() < 1e-5);
}

/// Eq. 4.6 on a flat Lambertian patch against the full RTT under the same lighting: both
/// are a·(clamped cosine ⋆ f)/π; they differ only by the 8×8 light quadrature of the RTT
/// projection (not measured separately; the midpoint rule in cos θ is exact for band ≤ 1
/// zonal terms, so the gap comes from band 2); 3 % is the bound checked.
const TOL_NORMAL_MAPPED: f32 = 0.03;

#[test]
fn normal_mapped_path_matches_rtt_on_flat_lambertian() {
    use prt_biscale::btf::HeightField;
    use prt_biscale::shade::{normal_map, shade_normal_mapped};
    let btf = small_btf(Pattern::Flat, MicroBrdf::Lambertian);
    let nb = 3;
    let rtt = project_rtt(&btf, nb);
    let nm = normal_map(&HeightField::from_pattern(Pattern::Flat, 8, 0.0), 4);
    let zh: Vec<f32> = prt_sh::clamped_cosine_zh(nb)
        .iter()
        .map(|&x| x as f32)
        .collect();
    // A sky-like light: constant plus a band-1 gradient towards +z.
    let mut f = vec![0.0f32; nb * nb];
    f[0] = 2.0;
    f[2] = 0.8;
    let fr = [f.as_slice(), f.as_slice(), f.as_slice()];
    let mut scratch = vec![0.0f32; 64];
    let a = shade_normal_mapped(
        nm.albedo[5],
        Vec3::from(nm.normals[5]),
        &zh,
        fr,
        &mut scratch,
    );
    let b = shade_rtt_rotated(&rtt, 5, 0, &Mat3::IDENTITY, fr);
    assert!(
        (a[0] - b[0]).abs() <= TOL_NORMAL_MAPPED * b[0].abs(),
        "{a:?} vs {b:?}"
    );
}
