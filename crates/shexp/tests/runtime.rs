//! The SHEXP runtime against its references: the SIMD block kernel against the scalar
//! receiver, the LH cube map against the exact product, and every method against
//! ray-cast ground truth on an analytic scene.

use glam::Vec3;
use prt_geom::{Rng, Sphere};
use prt_sh::{ExpMethod, Window, n_coeffs};
use prt_shexp::{
    FrameContext, ShLight, ShadeMethod, VisibilityMethod,
    frame::accumulate_log_block,
    lighting::lh_exact,
    receiver::{accumulate_log, receiver_visibility},
    truth::{TruthConfig, projected_visibility, raytrace_spheres},
};

/// A sky-like light: bright from +Y, dim from below, with some colour.
fn test_lighting(n_bands: usize) -> ShLight {
    let mut rgb = vec![[0.0f32; 3]; n_coeffs(n_bands)];
    let c0 = 3.544_907_7f32;
    rgb[0] = [1.0 * c0, 0.9 * c0, 0.8 * c0];
    // A band-1 gradient towards +Y (y_1,-1 ∝ y).
    rgb[1] = [1.2, 1.0, 0.9];
    rgb[3] = [0.3, 0.2, 0.1];
    if n_bands > 2 {
        rgb[6] = [0.2, 0.2, 0.25];
    }
    ShLight::from_rgb(&rgb).windowed(Window::shexp_default(n_bands))
}

fn random_scene(
    rng: &mut Rng,
    n_receivers: usize,
    n_spheres: usize,
) -> (Vec<Vec3>, Vec<Vec3>, Vec<Sphere>) {
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    for _ in 0..n_receivers {
        positions.push(Vec3::new(
            rng.uniform_f32() * 4.0 - 2.0,
            rng.uniform_f32() * 0.5,
            rng.uniform_f32() * 4.0 - 2.0,
        ));
        let n = Vec3::new(rng.uniform_f32() - 0.5, 1.0, rng.uniform_f32() - 0.5).normalize();
        normals.push(n);
    }
    let spheres = (0..n_spheres)
        .map(|_| Sphere {
            center: Vec3::new(
                rng.uniform_f32() * 4.0 - 2.0,
                rng.uniform_f32() * 1.5,
                rng.uniform_f32() * 4.0 - 2.0,
            ),
            radius: 0.05 + 0.4 * rng.uniform_f32(),
        })
        .collect();
    (positions, normals, spheres)
}

#[test]
fn simd_block_matches_the_scalar_receiver() {
    for n_bands in [2, 4, 6, 8] {
        let ctx = FrameContext::new(test_lighting(n_bands));
        let nc = n_coeffs(n_bands);
        let mut rng = Rng::new(3 + n_bands as u64);
        let (positions, normals, mut spheres) = random_scene(&mut rng, 13, 40);
        // Edge cases: zero radius, a receiver inside a sphere, a sphere on the plane.
        spheres.push(Sphere {
            center: positions[0],
            radius: 0.0,
        });
        spheres.push(Sphere {
            center: positions[1] + normals[1] * 0.1,
            radius: 0.3,
        });
        spheres.push(Sphere {
            center: positions[2] - normals[2] * 0.05,
            radius: 0.2,
        });
        for chunk in 0..2 {
            let range = chunk * 8..(chunk * 8 + 8).min(positions.len());
            let mut f = vec![0.0f32; 8 * nc];
            accumulate_log_block(
                &ctx.shexp,
                &positions[range.clone()],
                &normals[range.clone()],
                &spheres,
                &mut f,
            );
            for (lane, i) in range.enumerate() {
                let mut scalar = vec![0.0f32; nc];
                accumulate_log(&ctx.shexp, positions[i], normals[i], &spheres, &mut scalar);
                let e = prt_sh::relative_error(&f[lane * nc..(lane + 1) * nc], &scalar);
                // Same arithmetic in a different order plus SIMD asin/sqrt: f32 noise,
                // amplified where a receiver sits inside a sphere (α → π/2, where the
                // log table is steepest).
                assert!(
                    e < 2e-3,
                    "n={n_bands} receiver {i}: relative difference {e}"
                );
            }
        }
    }
}

#[test]
fn lh_cube_map_matches_the_exact_product() {
    let lighting = test_lighting(4);
    let ctx = FrameContext::new(lighting.clone());
    let mut rng = Rng::new(5);
    let (mut worst, mut sum): (f64, f64) = (0.0, 0.0);
    for _ in 0..200 {
        let n = prt_geom::sampling::sample_uniform_sphere(rng.uniform_vec2());
        let mut lh = vec![0.0f32; 48];
        ctx.lh.lookup(n, &mut lh);
        let exact = lh_exact(&ctx.shexp.tensor, &lighting, n);
        let e = prt_sh::relative_error(&lh, &exact);
        worst = worst.max(e);
        sum += e;
    }
    // Bilinear interpolation of a smooth polynomial on 64² faces, clamped at face
    // edges (no interpolation across faces): measured worst 2.7e-3, mean 3e-4.
    println!("LH cube map: worst {worst}, mean {}", sum / 200.0);
    assert!(
        worst < 5e-3 && sum / 200.0 < 1e-3,
        "worst {worst}, mean {}",
        sum / 200.0
    );
}

#[test]
fn no_blockers_gives_the_unshadowed_result_for_every_method() {
    let ctx = FrameContext::new(test_lighting(4));
    let mut rng = Rng::new(9);
    let (positions, normals, _) = random_scene(&mut rng, 20, 0);
    let mut base = vec![[0.0f32; 3]; 20];
    prt_shexp::shade(
        &ctx,
        &ShadeMethod::Visibility(VisibilityMethod::Unshadowed).into(),
        &positions,
        &normals,
        &[],
        None,
        &mut base,
    );
    for method in [
        ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::Ol)),
        ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::Hyb { threshold: 0.25 })),
        ShadeMethod::Visibility(VisibilityMethod::Products),
        ShadeMethod::AmbientOcclusion,
    ] {
        let mut out = vec![[0.0f32; 3]; 20];
        prt_shexp::shade(
            &ctx,
            &method.into(),
            &positions,
            &normals,
            &[],
            None,
            &mut out,
        );
        for i in 0..20 {
            for c in 0..3 {
                assert!(
                    (out[i][c] - base[i][c]).abs() < 1e-5 * base[i][c].abs().max(1.0),
                    "{method:?}"
                );
            }
        }
    }
}

/// Slack on a figure measured here (toolchain rounding, not a change of method).
const TOL_MEASURED: f64 = 1.25;
/// The 4-band truncation error measured on this scene with the deterministic truth.
const TRUNC_MEASURED: f64 = 0.00346;

#[test]
fn methods_agree_with_ray_traced_ground_truth() {
    // Receivers on a ground plane under 12 random spheres: each method's mean relative
    // shading error against ray tracing of the same (culled) spheres and lighting.
    let n_bands = 4;
    let lighting = test_lighting(n_bands);
    let ctx = FrameContext::new(lighting.clone());
    let mut rng = Rng::new(21);
    let n = 300;
    let positions: Vec<Vec3> = (0..n)
        .map(|_| {
            Vec3::new(
                rng.uniform_f32() * 3.0 - 1.5,
                0.0,
                rng.uniform_f32() * 3.0 - 1.5,
            )
        })
        .collect();
    let normals = vec![Vec3::Y; n];
    let spheres: Vec<Sphere> = (0..12)
        .map(|_| Sphere {
            center: Vec3::new(
                rng.uniform_f32() * 3.0 - 1.5,
                0.3 + rng.uniform_f32() * 0.8,
                rng.uniform_f32() * 3.0 - 1.5,
            ),
            radius: 0.1 + 0.2 * rng.uniform_f32(),
        })
        .collect();
    let config = TruthConfig {
        n_samples: 1024,
        ..TruthConfig::default()
    };
    let truth = raytrace_spheres(&lighting, &positions, &normals, &spheres, &config);
    let projected = projected_visibility(n_bands, &positions, &normals, &spheres, &config);
    let luminance = prt_scene::luminance;
    let mean_err = |out: &[[f32; 3]]| -> f64 {
        out.iter()
            .zip(&truth)
            .map(|(a, b)| ((luminance(*a) - luminance(*b)).abs() / luminance(*b)) as f64)
            .sum::<f64>()
            / n as f64
    };
    // SH truncation alone: shade the projected ray-cast visibility.
    let truncated: Vec<[f32; 3]> = (0..n)
        .map(|i| ctx.lh.shade(normals[i], &projected[i]))
        .collect();
    let e_trunc = mean_err(&truncated);
    let mut report = vec![("sh-truncation".to_string(), e_trunc)];
    // Measured with the deterministic truth (issue 8): truncation 0.346 %, products 0.666 %,
    // exact 0.690 %, HYB 0.740 %, PS*-2 0.525 %, OL 0.999 % (mean relative error). Bounds: measured ×
    // 1.25 (toolchain rounding), the measured value beside each.
    for (method, bound) in [
        (VisibilityMethod::Products, 0.00666),
        (VisibilityMethod::Shexp(ExpMethod::Exact), 0.00690),
        (
            VisibilityMethod::Shexp(ExpMethod::Hyb { threshold: 0.25 }),
            0.00740,
        ),
        (
            VisibilityMethod::Shexp(ExpMethod::Ps2 {
                threshold: prt_sh::PS2_THRESHOLD,
            }),
            0.00525,
        ),
        (VisibilityMethod::Shexp(ExpMethod::Ol), 0.00999),
    ] {
        let mut out = vec![[0.0f32; 3]; n];
        prt_shexp::shade(
            &ctx,
            &ShadeMethod::Visibility(method).into(),
            &positions,
            &normals,
            &spheres,
            None,
            &mut out,
        );
        let e = mean_err(&out);
        report.push((method.label(), e));
        assert!(
            e < bound * TOL_MEASURED,
            "{}: {e} vs measured {bound} (truncation {e_trunc})",
            method.label()
        );
    }
    println!("{report:?}");
    assert!(
        e_trunc < TRUNC_MEASURED * TOL_MEASURED,
        "4-band truncation error on this scene: {e_trunc}"
    );
}

#[test]
fn simd_product_baseline_matches_the_scalar_receiver() {
    let ctx = FrameContext::new(test_lighting(4));
    let mut rng = Rng::new(31);
    let (positions, normals, spheres) = random_scene(&mut rng, 10, 20);
    let mut out = vec![[0.0f32; 3]; 10];
    prt_shexp::shade(
        &ctx,
        &ShadeMethod::Visibility(VisibilityMethod::Products).into(),
        &positions,
        &normals,
        &spheres,
        None,
        &mut out,
    );
    for i in 0..10 {
        let mut g = vec![0.0f32; 16];
        receiver_visibility(
            &ctx.shexp,
            VisibilityMethod::Products,
            positions[i],
            normals[i],
            &spheres,
            &mut g,
        );
        let s = ctx.lh.shade(normals[i], &g);
        // The frame runs the 8-lane kernel (SIMD sqrt and recurrences): f32 rounding only.
        for c in 0..3 {
            assert!(
                (s[c] - out[i][c]).abs() <= 1e-4 * s[c].abs().max(1e-2),
                "receiver {i}: {s:?} vs {:?}",
                out[i]
            );
        }
    }
}

#[test]
fn hierarchy_with_a_tiny_cut_angle_equals_the_flat_frame() {
    use prt_shexp::hierarchy::HierarchyConfig;
    let ctx = FrameContext::new(test_lighting(4));
    let mut rng = Rng::new(77);
    let (positions, normals, spheres) = random_scene(&mut rng, 100, 30);
    let method = ExpMethod::Hyb { threshold: 0.25 };
    let mut flat = vec![[0.0f32; 3]; 100];
    prt_shexp::shade(
        &ctx,
        &ShadeMethod::Visibility(VisibilityMethod::Shexp(method)).into(),
        &positions,
        &normals,
        &spheres,
        None,
        &mut flat,
    );
    let config = HierarchyConfig {
        theta_max_deg: 1e-4,
        theta_min_deg: 1e-5,
        cluster_size: 16,
    };
    let mut tree = vec![[0.0f32; 3]; 100];
    let per_receiver = prt_shexp::shade(
        &ctx,
        &prt_shexp::Shading {
            method: prt_shexp::ShadeMethod::Visibility(prt_shexp::VisibilityMethod::Shexp(method)),
            hierarchy: Some(config),
        },
        &positions,
        &normals,
        &spheres,
        None,
        &mut tree,
    );
    assert_eq!(per_receiver, 30.0, "every leaf, once");
    for i in 0..100 {
        for c in 0..3 {
            // Same spheres summed in tree order instead of list order.
            assert!(
                (tree[i][c] - flat[i][c]).abs() <= 1e-4 * flat[i][c].abs().max(1e-3),
                "receiver {i}"
            );
        }
    }
}

#[test]
fn hierarchy_cuts_far_spheres_and_stays_close_to_the_flat_frame() {
    use prt_shexp::hierarchy::HierarchyConfig;
    // A ground grid of receivers under 400 small spheres spread over a wide area.
    let ctx = FrameContext::new(test_lighting(4));
    let mut rng = Rng::new(91);
    let side = 40;
    let positions: Vec<Vec3> = (0..side * side)
        .map(|i| {
            Vec3::new(
                (i % side) as f32 / side as f32 * 8.0 - 4.0,
                0.0,
                (i / side) as f32 / side as f32 * 8.0 - 4.0,
            )
        })
        .collect();
    let normals = vec![Vec3::Y; positions.len()];
    let spheres: Vec<Sphere> = (0..400)
        .map(|_| Sphere {
            center: Vec3::new(
                rng.uniform_f32() * 8.0 - 4.0,
                0.2 + rng.uniform_f32() * 0.6,
                rng.uniform_f32() * 8.0 - 4.0,
            ),
            radius: 0.04 + 0.06 * rng.uniform_f32(),
        })
        .collect();
    let method = ExpMethod::Hyb { threshold: 0.25 };
    let mut flat = vec![[0.0f32; 3]; positions.len()];
    prt_shexp::shade(
        &ctx,
        &ShadeMethod::Visibility(VisibilityMethod::Shexp(method)).into(),
        &positions,
        &normals,
        &spheres,
        None,
        &mut flat,
    );
    let mut tree = vec![[0.0f32; 3]; positions.len()];
    let per_receiver = prt_shexp::shade(
        &ctx,
        &prt_shexp::Shading {
            method: prt_shexp::ShadeMethod::Visibility(prt_shexp::VisibilityMethod::Shexp(method)),
            hierarchy: Some(HierarchyConfig::default()),
        },
        &positions,
        &normals,
        &spheres,
        None,
        &mut tree,
    );
    let lum = prt_scene::luminance;
    let mean = flat.iter().map(|c| lum(*c) as f64).sum::<f64>() / flat.len() as f64;
    let rms = (flat
        .iter()
        .zip(&tree)
        .map(|(a, b)| ((lum(*a) - lum(*b)) as f64).powi(2))
        .sum::<f64>()
        / flat.len() as f64)
        .sqrt();
    println!(
        "hierarchy: {per_receiver:.1} blockers per receiver instead of 400, relative RMS {:.4}",
        rms / mean
    );
    assert!(
        per_receiver < 200.0,
        "the cut merges far spheres: {per_receiver}"
    );
    assert!(
        rms / mean < 0.02,
        "relative RMS difference to the flat frame {}",
        rms / mean
    );
}

#[test]
fn glossy_lobe_shading_matches_direct_integration() {
    // R = ∫ L(ω) g(ω) lobe(ω) dω with band-limited L and g and the Phong lobe projected
    // on the same bands: check against a quadrature of the three reconstructed functions
    // (their product is a polynomial of degree ≤ 3(n−1), integrated exactly).
    use prt_shexp::lighting::shade_glossy;
    let n_bands = 4;
    let lighting = test_lighting(n_bands);
    let ctx = FrameContext::new(lighting.clone());
    let r = Vec3::new(0.3, 0.8, -0.52).normalize();
    let mut g = vec![0.0f32; 16];
    ctx.shexp
        .log_table
        .accumulate([0.0, 1.0, 0.0], 0.5, None, &mut g);
    let mut vis = vec![0.0f32; 16];
    ctx.shexp.exp(ExpMethod::Exact, &g, &mut vis);
    let exponent = 8.0;
    let fast = shade_glossy(&ctx.shexp.tensor, &lighting, &vis, r, exponent);
    let lobe_zh: Vec<f32> = prt_sh::phong_lobe_zh(n_bands, exponent as f64)
        .iter()
        .map(|&x| x as f32)
        .collect();
    let mut lobe = vec![0.0f32; 16];
    prt_sh::rotate_zonal(&lobe_zh, r.to_array(), &mut lobe);
    let (zs, ws) = prt_sh::linalg::gauss_legendre(12);
    let mut brute = [0.0f64; 3];
    for (&z, &wz) in zs.iter().zip(&ws) {
        for k in 0..24 {
            let phi = std::f64::consts::TAU * (k as f64 + 0.5) / 24.0;
            let s = (1.0 - z * z).sqrt();
            let d = [(s * phi.cos()) as f32, (s * phi.sin()) as f32, z as f32];
            let w = wz * std::f64::consts::TAU / 24.0;
            let common = prt_sh::eval(&vis, d) as f64 * prt_sh::eval(&lobe, d) as f64 * w;
            let l = lighting.eval(d);
            for c in 0..3 {
                brute[c] += l[c] as f64 * common;
            }
        }
    }
    for c in 0..3 {
        // The SH product truncates L·g to n bands, but the lobe has only n bands, so the
        // dot product sees exactly the retained part: equal up to f32 rounding.
        assert!(
            (fast[c] as f64 - brute[c]).abs() < 1e-4 * brute[c].abs().max(1e-3),
            "channel {c}: {} vs {}",
            fast[c],
            brute[c]
        );
    }
}

#[test]
fn weighted_simd_block_matches_the_scalar_weighted_accumulation() {
    use prt_shexp::{cull::seen_cap, frame::accumulate_log_block_weighted};
    let ctx = FrameContext::new(test_lighting(4));
    let mut rng = Rng::new(123);
    let (positions, normals, spheres) = random_scene(&mut rng, 8, 25);
    let weights: Vec<f32> = (0..25 * 4).map(|_| 0.5 + rng.uniform_f32()).collect();
    let mut f = vec![0.0f32; 8 * 16];
    accumulate_log_block_weighted(
        &ctx.shexp,
        &positions,
        &normals,
        &spheres,
        Some(&weights),
        &mut f,
    );
    for i in 0..8 {
        let mut scalar = vec![0.0f32; 16];
        for (s, sphere) in spheres.iter().enumerate() {
            if let Some(cap) = seen_cap(positions[i], normals[i], sphere.center, sphere.radius) {
                ctx.shexp.log_table.accumulate(
                    cap.dir.to_array(),
                    cap.alpha,
                    Some(&weights[s * 4..s * 4 + 4]),
                    &mut scalar,
                );
            }
        }
        let e = prt_sh::relative_error(&f[i * 16..(i + 1) * 16], &scalar);
        assert!(e < 2e-3, "receiver {i}: {e}");
    }
}
