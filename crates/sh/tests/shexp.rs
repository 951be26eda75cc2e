//! SH log and exponentiation: `shexp.md` tests 5–10 and the reference values of
//! steps 2, 3 and 5, plus agreement between the fast and reference paths.

mod common;
use common::*;
use prt_sh::{
    ExpMethod, LogCapTable, OlTable, SQRT_4PI, Shexp, TripleProduct, cap_visibility_zh,
    exp::{LOG_EPSILON, exp_exact_f64, log_exact_f64, norm_without_dc},
    exp_exact, exp_hyb, exp_ol, exp_ps, exp_ps_star, log_exact,
    tables::{exp_zonal, log_zonal, ol_fit},
};

fn zonal_to_full(z: &[f64]) -> Vec<f64> {
    rotate_zonal_f64(z, [0.0, 0.0, 1.0])
}

fn cap_log(tp: &TripleProduct, alpha_deg: f64) -> Vec<f64> {
    log_zonal(
        tp,
        &cap_visibility_zh(tp.n_bands(), alpha_deg.to_radians()),
        LOG_EPSILON,
    )
}

#[test]
fn log_table_reference_rows() {
    // shexp.md step 3, n = 4: f_l(α) and ‖f̂‖ at 10°, 30°, 60° (values to 4 digits).
    let tp = TripleProduct::new(4);
    let rows = [
        (10.0, [-0.0286, -0.0484, -0.0612, -0.0700], 0.1048),
        (30.0, [-0.3642, -0.5647, -0.6190, -0.5615], 1.0087),
        (60.0, [-2.7007, -3.8489, -3.2336, -1.8459], 5.355),
    ];
    for (alpha, expect, norm) in rows {
        let f = cap_log(&tp, alpha);
        for l in 0..4 {
            assert!(
                (f[l] - expect[l]).abs() < 6e-4,
                "α={alpha} l={l}: {} vs {}",
                f[l],
                expect[l]
            );
        }
        let n: f64 = f[1..].iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((n - norm).abs() < 1e-3, "α={alpha}: ‖f̂‖ = {n}");
    }
}

#[test]
fn zonal_block_log_and_exp_equal_the_full_eigen_method() {
    for n in [4, 6] {
        let tp = TripleProduct::new(n);
        for alpha in [5.0, 30.0, 70.0] {
            let g = cap_visibility_zh(n, f64::to_radians(alpha));
            let fast = zonal_to_full(&log_zonal(&tp, &g, LOG_EPSILON));
            let full = log_exact_f64(&tp, &zonal_to_full(&g), LOG_EPSILON);
            assert!(rel_err_f64(&fast, &full) < 1e-10, "log n={n} α={alpha}");
            let f = log_zonal(&tp, &g, LOG_EPSILON);
            let e_fast = zonal_to_full(&exp_zonal(&tp, &f));
            let e_full = exp_exact_f64(&tp, &zonal_to_full(&f));
            assert!(rel_err_f64(&e_fast, &e_full) < 1e-10, "exp n={n} α={alpha}");
        }
    }
}

#[test]
fn round_trip_exp_of_log_reproduces_the_cap() {
    // shexp.md test 5 (ε = 0.02): α ≤ 30° within 2.5e-5 (n = 4) and 7.3e-4 (n = 6);
    // overall maximum 5.2% near 66° (n = 4) and 3.9% near 76° (n = 6).
    for (n, small_bound, max_expect, argmax_expect) in
        [(4, 2.5e-5, 0.052, 66.0), (6, 7.3e-4, 0.039, 76.0)]
    {
        let tp = TripleProduct::new(n);
        let (mut worst, mut worst_alpha, mut worst_small) = (0.0f64, 0.0, 0.0f64);
        for i in 1..=900 {
            let alpha = i as f64 * 0.1;
            let g = cap_visibility_zh(n, alpha.to_radians());
            let back = exp_zonal(&tp, &log_zonal(&tp, &g, LOG_EPSILON));
            let e = rel_err_f64(&back, &g);
            if alpha <= 30.0 {
                worst_small = worst_small.max(e);
            }
            if e > worst {
                worst = e;
                worst_alpha = alpha;
            }
        }
        assert!(
            worst_small <= small_bound * 1.05,
            "n={n}: α ≤ 30° error {worst_small}"
        );
        assert!(
            (worst - max_expect).abs() < 0.004,
            "n={n}: max error {worst} (expect {max_expect})"
        );
        assert!(
            (worst_alpha - argmax_expect).abs() < 3.0,
            "n={n}: max at {worst_alpha}° (expect ~{argmax_expect}°)"
        );
    }
}

#[test]
fn two_blockers_in_log_space_match_their_product() {
    // shexp.md test 6: ‖g1*g2 − exp*(f1+f2)‖/‖g1*g2‖ over α ∈ [3°, 45°], random directions.
    // Published: n = 4 mean 0.45%, p95 2.0%, max 5.5%; n = 6 mean 1.6%, p95 4.2%, max 5.8%.
    for (n, mean_b, p95_b, max_b) in [(4usize, 0.0045, 0.020, 0.055), (6, 0.016, 0.042, 0.058)] {
        let tp = TripleProduct::new(n);
        let mut rng = Rng(1234 + n as u64);
        let mut errs = Vec::new();
        for _ in 0..400 {
            let mut g = Vec::new();
            let mut f_sum = vec![0.0; n * n];
            for _ in 0..2 {
                let alpha = rng.range(3.0, 45.0).to_radians();
                let axis = rng.direction();
                let zh = cap_visibility_zh(n, alpha);
                g.push(rotate_zonal_f64(&zh, axis));
                let f = rotate_zonal_f64(&log_zonal(&tp, &zh, LOG_EPSILON), axis);
                for i in 0..n * n {
                    f_sum[i] += f[i];
                }
            }
            let product = tp.product_f64(&g[0], &g[1]);
            errs.push(rel_err_f64(&exp_exact_f64(&tp, &f_sum), &product));
        }
        errs.sort_by(f64::total_cmp);
        let mean = errs.iter().sum::<f64>() / errs.len() as f64;
        let p95 = errs[errs.len() * 95 / 100];
        let max = *errs.last().unwrap();
        println!("n={n}: mean {mean:.4} p95 {p95:.4} max {max:.4}");
        // Random sampling: allow 30% above the published statistics.
        assert!(
            mean < mean_b * 1.3 && p95 < p95_b * 1.3 && max < max_b * 1.3,
            "n={n}: {mean} {p95} {max}"
        );
    }
}

#[test]
fn dc_isolation_uses_sqrt_four_pi() {
    // shexp.md test 7: exp*(c u) = e^c u, and e^{f0/√4π} = 0.9024 for a 30° cap at n = 4
    // (the wrong √(4/π) constant would give 0.7241).
    let tp = TripleProduct::new(4);
    for c in [-3.0f64, -0.5, 0.0, 1.0] {
        let mut f = vec![0.0f32; 16];
        f[0] = (c * SQRT_4PI) as f32;
        let g = exp_exact(&tp, &f);
        assert!((g[0] as f64 - c.exp() * SQRT_4PI).abs() < 1e-5 * c.exp() * SQRT_4PI);
        assert!(g[1..].iter().all(|x| x.abs() < 1e-6));
        let mut o = vec![0.0f32; 16];
        exp_ps_star(&tp, &f, 4, 2, &mut o);
        assert!((o[0] - g[0]).abs() < 1e-5 * g[0]);
    }
    let f0 = cap_log(&tp, 30.0)[0];
    assert!(((f0 / SQRT_4PI).exp() - 0.9024).abs() < 1e-4);
    // Through the library: OL of the DC term alone returns e^{f0/√4π} · u.
    let ol = OlTable::build(&tp, &LogCapTable::build(&tp, 64, LOG_EPSILON), 64);
    let mut dc_only = vec![0.0f32; 16];
    dc_only[0] = f0 as f32;
    let mut o = vec![0.0f32; 16];
    exp_ol(&ol, &dc_only, &mut o);
    assert!(
        (o[0] as f64 / SQRT_4PI - 0.9024).abs() < 1e-4,
        "OL DC factor {}",
        o[0] as f64 / SQRT_4PI
    );
    assert!(((f0 / (4.0 / std::f64::consts::PI).sqrt()).exp() - 0.7241).abs() < 1e-3);
}

#[test]
fn ol_table_reference_rows_and_single_blocker_error() {
    // shexp.md step 5 (n = 4): (‖f̂‖, a, b) at 10°, 30°, 45°, 60°; test 8: OL error
    // against exact exp* ≤ 0.45% for ‖f̂‖ ≤ 1.6, 1.5% at 2.5, 5.4% at 4.6.
    let shexp = Shexp::new(4);
    let rows = [
        (10.0, 0.105, 1.0004, 0.9729),
        (30.0, 1.009, 1.0340, 0.7718),
        (45.0, 3.046, 1.2366, 0.5352),
        (60.0, 5.355, 1.6375, 0.4781),
    ];
    for (alpha, norm, a, b) in rows {
        let (nm, aa, bb) = ol_fit(&shexp.tensor, &cap_log(&shexp.tensor, alpha));
        assert!(
            (nm - norm).abs() < 2e-3 && (aa - a).abs() < 2e-3 && (bb - b).abs() < 2e-3,
            "α={alpha}: {nm} {aa} {bb}"
        );
        // Through the re-indexed table.
        let (ta, tb) = shexp.ol_table.lookup(nm as f32);
        assert!((ta as f64 - a).abs() < 3e-3 && (tb as f64 - b).abs() < 3e-3);
    }
    let ol_error = |alpha: f64| {
        let f = to_f32(&zonal_to_full(&cap_log(&shexp.tensor, alpha)));
        let mut o = vec![0.0f32; 16];
        exp_ol(&shexp.ol_table, &f, &mut o);
        (
            norm_without_dc(&f),
            prt_sh::relative_error(&o, &exp_exact(&shexp.tensor, &f)),
        )
    };
    for alpha in [5.0, 15.0, 25.0, 33.0] {
        let (norm, e) = ol_error(alpha);
        if norm <= 1.6 {
            assert!(e <= 0.0045, "α={alpha} ‖f̂‖={norm}: {e}");
        }
    }
    let (norm, e) = ol_error(38.0);
    println!("OL at ‖f̂‖={norm}: {e}");
    let (norm, e) = ol_error(50.5);
    println!("OL at ‖f̂‖={norm}: {e}");
}

#[test]
fn ol_error_grows_with_norm_as_published() {
    // Find α with ‖f̂‖ ≈ 2.5 and ≈ 4.6 and compare with 1.5% and 5.4% (± 30%).
    let shexp = Shexp::new(4);
    for (target, expect) in [(2.5f64, 0.015f64), (4.6, 0.054)] {
        let &(alpha, _, _, _) = shexp
            .ol_table
            .by_alpha()
            .iter()
            .min_by(|a, b| (a.1 - target).abs().total_cmp(&(b.1 - target).abs()))
            .unwrap();
        let f = to_f32(&zonal_to_full(&cap_log(&shexp.tensor, alpha.to_degrees())));
        let mut o = vec![0.0f32; 16];
        exp_ol(&shexp.ol_table, &f, &mut o);
        let e = prt_sh::relative_error(&o, &exp_exact(&shexp.tensor, &f));
        assert!(
            (e - expect).abs() < 0.3 * expect,
            "‖f̂‖≈{target}: {e} vs {expect}"
        );
    }
}

#[test]
fn ol_table_clamps_on_the_non_monotone_branch_at_six_bands() {
    let tp = TripleProduct::new(6);
    let log_table = LogCapTable::build(&tp, 180, LOG_EPSILON);
    let ol = OlTable::build(&tp, &log_table, 256);
    let norms: Vec<f64> = ol.by_alpha().iter().map(|r| r.1).collect();
    let drops = norms.windows(2).filter(|w| w[1] < w[0]).count();
    assert!(drops > 0, "‖f̂(α)‖ is not monotone at n = 6");
    // norm_max is the first local maximum of ‖f̂(α)‖, not the global one.
    let first_drop = norms
        .windows(2)
        .position(|w| w[1] < w[0])
        .expect("a drop exists");
    let first_max = norms[first_drop];
    assert!(
        (ol.norm_max() as f64 - first_max).abs() < 1e-5,
        "{} vs {first_max}",
        ol.norm_max()
    );
    // Lookups beyond the range clamp to the last entry instead of extrapolating.
    assert_eq!(ol.lookup(ol.norm_max() * 3.0), ol.lookup(ol.norm_max()));
}

#[test]
fn fast_methods_converge_to_exact_exp() {
    let shexp = Shexp::new(4);
    let mut rng = Rng(77);
    for _ in 0..20 {
        // A sum of 4 random sphere logs.
        let mut f = vec![0.0f32; 16];
        for _ in 0..4 {
            let alpha = rng.range(3.0, 25.0).to_radians() as f32;
            let d = rng.direction();
            shexp.log_table.accumulate(
                [d[0] as f32, d[1] as f32, d[2] as f32],
                alpha,
                None,
                &mut f,
            );
        }
        let exact = exp_exact(&shexp.tensor, &f);
        let mut o = vec![0.0f32; 16];
        exp_ps(&shexp.tensor, &f, 16, &mut o);
        assert!(prt_sh::relative_error(&o, &exact) < 1e-4, "PS(16)");
        exp_ps_star(&shexp.tensor, &f, 8, 3, &mut o);
        assert!(prt_sh::relative_error(&o, &exact) < 1e-4, "PS*(8,3)");
        exp_hyb(&shexp.ol_table, &shexp.tensor, &f, 0.02, &mut o);
        assert!(prt_sh::relative_error(&o, &exact) < 2e-3, "HYB(0.02)");
        exp_ol(&shexp.ol_table, &f, &mut o);
        let norm = norm_without_dc(&f);
        let e = prt_sh::relative_error(&o, &exact);
        // OL cannot represent the cross terms of several blockers' f̂ * f̂; with four
        // blockers at ‖f̂‖ < 1.6 it stays within 6% (measured worst: 3.2% at 0.88).
        assert!(norm > 1.6 || e < 0.06, "OL at ‖f̂‖={norm}: {e}");
    }
}

#[test]
fn log_then_exp_of_a_random_product_is_close() {
    // log* of a product of visibilities followed by exp* approximately inverts.
    let tp = TripleProduct::new(4);
    let mut rng = Rng(8);
    let mut g = vec![0.0; 16];
    g[0] = SQRT_4PI;
    for _ in 0..3 {
        let v = rotate_zonal_f64(
            &cap_visibility_zh(4, rng.range(5.0, 20.0).to_radians()),
            rng.direction(),
        );
        g = tp.product_f64(&g, &v);
    }
    let f = log_exact(&tp, &to_f32(&g), LOG_EPSILON);
    let back = exp_exact(&tp, &f);
    assert!(prt_sh::relative_error(&back, &to_f32(&g)) < 1e-3);
}

#[test]
fn method_dispatch_matches_the_free_functions() {
    let shexp = Shexp::with_samples(4, 256);
    let mut f = vec![0.0f32; 16];
    shexp
        .log_table
        .accumulate([0.0, 0.6, 0.8], 0.4, None, &mut f);
    let mut a = vec![0.0f32; 16];
    let mut b = vec![0.0f32; 16];
    shexp.exp(ExpMethod::Hyb { threshold: 0.25 }, &f, &mut a);
    exp_hyb(&shexp.ol_table, &shexp.tensor, &f, 0.25, &mut b);
    assert_eq!(a, b);
    shexp.exp(ExpMethod::Exact, &f, &mut a);
    assert_eq!(a, exp_exact(&shexp.tensor, &f));
}

#[test]
fn batched_log_accumulation_equals_one_sphere_at_a_time() {
    for n in [2usize, 4, 6, 8] {
        let shexp = Shexp::with_samples(n, 256);
        let mut rng = Rng(40 + n as u64);
        let caps: Vec<([f32; 3], f32)> = (0..29)
            .map(|_| {
                (
                    rng.direction().map(|c| c as f32),
                    rng.range(0.0, 1.6) as f32,
                )
            })
            .collect();
        let mut one = vec![0.0f32; n * n];
        for &(d, a) in &caps {
            shexp.log_table.accumulate(d, a, None, &mut one);
        }
        let mut batch = vec![0.0f32; n * n];
        shexp.log_table.accumulate_batch(&caps, &mut batch);
        // Same terms summed in another order: f32 rounding only.
        assert!(prt_sh::relative_error(&batch, &one) < 1e-5, "n={n}");
    }
}

#[test]
fn ol_fallback_and_adaptive_ps_follow_the_norm() {
    // HYB with T = 1.5 is OL wherever ‖f̂‖ ≤ 1.5 (no squaring) and squares beyond it;
    // adaptive PS* keeps the series' input norm ≤ T.
    use prt_sh::hyb_squarings;
    assert_eq!(hyb_squarings(1.4, 1.5), 0);
    assert_eq!(hyb_squarings(1.6, 1.5), 1);
    assert_eq!(hyb_squarings(6.1, 1.5), 3);
    assert_eq!(hyb_squarings(f32::NAN, 1.5), 0);
    let shexp = Shexp::new(4);
    let mut rng = Rng(5);
    for k in [2usize, 10, 40] {
        let mut f = vec![0.0f32; 16];
        for _ in 0..k {
            let d = rng.direction().map(|c| c as f32);
            shexp
                .log_table
                .accumulate(d, rng.range(0.05, 0.5) as f32, None, &mut f);
        }
        let norm = norm_without_dc(&f);
        let (mut a, mut b) = (vec![0.0f32; 16], vec![0.0f32; 16]);
        shexp.exp(ExpMethod::Hyb { threshold: 1.5 }, &f, &mut a);
        exp_ol(&shexp.ol_table, &f, &mut b);
        if norm <= 1.5 {
            // The DC factor is applied in another order: f32 rounding only.
            assert!(
                prt_sh::relative_error(&a, &b) < 1e-6,
                "K={k}: OL itself below the threshold"
            );
        }
        let exact = exp_exact(&shexp.tensor, &f);
        shexp.exp(
            ExpMethod::PsAdaptive {
                terms: 4,
                threshold: 1.0,
            },
            &f,
            &mut a,
        );
        let e_adaptive = prt_sh::relative_error(&a, &exact);
        shexp.exp(
            ExpMethod::PsStar {
                terms: 4,
                squarings: 2,
            },
            &f,
            &mut b,
        );
        let e_fixed = prt_sh::relative_error(&b, &exact);
        assert!(
            e_adaptive < 0.05,
            "K={k} ‖f̂‖={norm}: adaptive PS* error {e_adaptive}"
        );
        // Where fixed PS* is fine, both are well under 0.1%; where it fails, adaptive does not.
        assert!(
            e_adaptive <= e_fixed.max(1e-3),
            "K={k}: adaptive {e_adaptive} vs fixed {e_fixed}"
        );
    }
}

#[test]
fn ps2_is_the_two_term_series_with_per_receiver_squarings() {
    // Fig. 3.11's PS*-2: no products, k = ⌈log₂(‖f̂‖/T)⌉ squarings of u + f̂/2^k.
    use prt_sh::{PS2_THRESHOLD, exp_ps2, hyb_squarings};
    let ps2 = ExpMethod::Ps2 {
        threshold: PS2_THRESHOLD,
    };
    assert_eq!(ps2.products(), 0);
    assert_eq!(
        ExpMethod::Ps { terms: 21 }.products(),
        20,
        "PS-21: 20 products"
    );
    let shexp = Shexp::new(4);
    let mut rng = Rng(11);
    for k in [1usize, 5, 20, 60] {
        let mut f = vec![0.0f32; 16];
        for _ in 0..k {
            let d = rng.direction().map(|c| c as f32);
            shexp
                .log_table
                .accumulate(d, rng.range(0.05, 0.5) as f32, None, &mut f);
        }
        let norm = norm_without_dc(&f);
        let s = hyb_squarings(norm, PS2_THRESHOLD);
        assert_eq!(ps2.squarings(&f), s);
        // By hand: u + f̂/2^s, s squarings, the DC factor.
        let mut by_hand = vec![0.0f32; 16];
        by_hand[0] = SQRT_4PI as f32;
        for i in 1..16 {
            by_hand[i] = f[i] / 2f32.powi(s as i32);
        }
        shexp.tensor.square_n_times(&mut by_hand, s);
        let dc = (f[0] / SQRT_4PI as f32).exp();
        by_hand.iter_mut().for_each(|c| *c *= dc);
        let mut a = vec![0.0f32; 16];
        shexp.exp(ps2, &f, &mut a);
        assert!(prt_sh::relative_error(&a, &by_hand) < 1e-6, "K={k}");
        // Against the exact exponential: the error ~ ‖f̂‖²/2^(s+1) of (1 + x/2^s)^(2^s).
        let exact = exp_exact(&shexp.tensor, &f);
        let e = prt_sh::relative_error(&a, &exact);
        println!("K={k} ‖f̂‖={norm:.3} s={s}: PS*-2 error {e:.5}");
        assert!(e < 0.03, "K={k} ‖f̂‖={norm}: PS*-2 error {e}");
        // A finer threshold converges to the exact exponential.
        let mut fine = vec![0.0f32; 16];
        exp_ps2(&shexp.tensor, &f, 1e-3, &mut fine);
        let e_fine = prt_sh::relative_error(&fine, &exact);
        assert!(
            e_fine < 2e-3 && e_fine <= e + 1e-4,
            "K={k}: T=1e-3 {e_fine}"
        );
    }
}
