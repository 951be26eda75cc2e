//! Projection: equal-area quadratures and Monte Carlo samples
//! recover the coefficients of band-limited functions; properties of products and
//! exponentials on random coefficient vectors.

mod common;
use common::*;
use proptest::prelude::*;
use prt_sh::{Projector, SQRT_4PI, TripleProduct, eval, exp_exact, exp_ps_star, rotate_zonal};

#[test]
fn quadrature_projection_recovers_a_band_limited_function() {
    // Midpoint rule on equal-area cells in (cos θ, φ), each of weight 4π/(w·h):
    // error O(1/h²). (Lat-long maps are projected by `prt_envmap::project_sh`.)
    let n = 4;
    let mut rng = Rng(4);
    let coeffs: Vec<f32> = (0..16).map(|_| rng.range(-1.0, 1.0) as f32).collect();
    let (w, h) = (512, 256);
    let weight = 4.0 * std::f64::consts::PI / (w * h) as f64;
    let mut p = Projector::<1>::new(n);
    for row in 0..h {
        let z = 1.0 - 2.0 * (row as f64 + 0.5) / h as f64;
        let s = (1.0 - z * z).sqrt();
        for col in 0..w {
            let phi = 2.0 * std::f64::consts::PI * (col as f64 + 0.5) / w as f64;
            let d = [(s * phi.cos()) as f32, (s * phi.sin()) as f32, z as f32];
            p.add(d, weight, [eval(&coeffs, d)]);
        }
    }
    assert!((p.total_weight() - 4.0 * std::f64::consts::PI).abs() < 1e-9);
    let got = p.channel(0);
    let e = prt_sh::relative_error(&got, &coeffs);
    assert!(e < 1e-3, "relative error {e}");
}

#[test]
fn monte_carlo_projection_converges_at_the_expected_rate() {
    // Uniform sphere samples with weight 4π/N: the error shrinks like 1/√N.
    let n = 3;
    let mut rng = Rng(99);
    let coeffs: Vec<f32> = (0..9).map(|_| rng.range(-1.0, 1.0) as f32).collect();
    let mut errs = Vec::new();
    for n_samples in [4_000usize, 64_000] {
        let mut p = Projector::<1>::new(n);
        for _ in 0..n_samples {
            let d = rng.direction().map(|c| c as f32);
            p.add(
                d,
                4.0 * std::f64::consts::PI / n_samples as f64,
                [eval(&coeffs, d)],
            );
        }
        errs.push(prt_sh::relative_error(&p.channel(0), &coeffs));
    }
    // 16× the samples: ~4× smaller error; allow statistical slack (2×).
    assert!(errs[0] < 0.1 && errs[1] < errs[0] / 2.0, "{errs:?}");
}

#[test]
fn rgb_projection_keeps_channels_apart() {
    let mut p = Projector::<3>::new(2);
    p.add([0.0, 0.0, 1.0], 1.0, [1.0, 2.0, 3.0]);
    let c = p.coefficients();
    assert!((c[0][1] / c[0][0] - 2.0).abs() < 1e-6 && (c[2][2] / c[2][0] - 3.0).abs() < 1e-6);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, .. ProptestConfig::default() })]

    #[test]
    fn product_is_bilinear(seed in any::<u64>(), n in 2usize..=6, s in -3.0f32..3.0) {
        let tp = TripleProduct::new(n);
        let mut rng = Rng(seed);
        let nc = n * n;
        let f: Vec<f32> = (0..nc).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        let g: Vec<f32> = (0..nc).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        let h: Vec<f32> = (0..nc).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        let fg_sh: Vec<f32> = g.iter().zip(&h).map(|(a, b)| a + s * b).collect();
        let (mut a, mut b, mut c) = (vec![0.0; nc], vec![0.0; nc], vec![0.0; nc]);
        tp.product(&f, &fg_sh, &mut a);
        tp.product(&f, &g, &mut b);
        tp.product(&f, &h, &mut c);
        for k in 0..nc {
            prop_assert!((a[k] - (b[k] + s * c[k])).abs() < 1e-4 * (1.0 + a[k].abs()));
        }
    }

    #[test]
    fn exp_of_sum_with_a_constant_factors_out(seed in any::<u64>(), c in -2.0f64..1.0) {
        // exp*(f + c·u) = e^c exp*(f): DC isolation is exact.
        let tp = TripleProduct::new(4);
        let mut rng = Rng(seed);
        let f: Vec<f32> = (0..16).map(|_| rng.range(-0.5, 0.5) as f32).collect();
        let mut shifted = f.clone();
        shifted[0] += (c * SQRT_4PI) as f32;
        let a = exp_exact(&tp, &shifted);
        let b: Vec<f32> = exp_exact(&tp, &f).iter().map(|x| x * c.exp() as f32).collect();
        prop_assert!(prt_sh::relative_error(&a, &b) < 1e-5);
        let mut ps = vec![0.0f32; 16];
        exp_ps_star(&tp, &shifted, 8, 2, &mut ps);
        let e = prt_sh::relative_error(&ps, &a);
        // Series truncation and f32 rounding through two squarings: measured ≤ 1.4e-4.
        prop_assert!(e < 5e-4, "PS* error {}", e);
    }

    #[test]
    fn exp_of_a_zonal_rotated_function_is_the_rotated_exp(seed in any::<u64>()) {
        // exp* commutes with rotation: exp*(rot(f)) = rot(exp*(f)).
        let tp = TripleProduct::new(4);
        let mut rng = Rng(seed);
        let zh: Vec<f32> = (0..4).map(|_| rng.range(-0.6, 0.6) as f32).collect();
        let axis = rng.direction().map(|c| c as f32);
        let mut f = vec![0.0f32; 16];
        rotate_zonal(&zh, axis, &mut f);
        let e = exp_exact(&tp, &f);
        let mut z = vec![0.0f32; 16];
        rotate_zonal(&zh, [0.0, 0.0, 1.0], &mut z);
        let ez = exp_exact(&tp, &z);
        // Rotating to +z leaves the zonal coefficients as they are: f_l0 = zh_l.
        let ez_zonal: Vec<f32> = (0..4).map(|l| ez[l * l + l]).collect();
        let mut rotated = vec![0.0f32; 16];
        rotate_zonal(&ez_zonal, axis, &mut rotated);
        prop_assert!(prt_sh::relative_error(&rotated, &e) < 1e-4);
    }
}
