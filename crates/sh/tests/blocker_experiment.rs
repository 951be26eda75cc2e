//! `shexp.md` test 10 on a reduced grid: random blocker sets against the exact product
//! of their binary visibilities, for each way of approximating it.
//!
//! Blocker distribution (stated, since the figures depend on it): `K` caps per
//! configuration, axes uniform over the upper hemisphere, half-angles uniform in
//! 3°–30°, 8 configurations per `K` from seed 3, 4 bands, truth on a 160 × 320
//! equal-area grid. The bounds are the figures this code measures there × 1.25 (the
//! measured values in comments); the design note's test-10 table states no distribution
//! and is not an oracle. Asserts also the conclusions that carry over: log-space
//! accumulation with exact or careful exponentiation (HYB, PS*-2, PS4+auto) costs little
//! accuracy over sequential products, while OL degrades as ‖f̂‖ grows.

use prt_sh::{
    ExpMethod,
    experiment::{CompareConfig, compare_methods},
};

/// Slack on a figure measured here: another Rust toolchain or libm may move the sums a
/// little; 25 % still separates the methods (OL is 1.7–2.2× the others).
const TOL_MEASURED: f64 = 1.25;

#[test]
fn exponentiation_methods_against_exact_blocker_products() {
    let config = CompareConfig {
        n_bands: 4,
        blocker_counts: vec![8, 20],
        trials: 8,
        alpha_range_deg: (3.0, 30.0),
        grid: (160, 320),
        seed: 3,
        methods: vec![
            ExpMethod::Exact,
            ExpMethod::Ol,
            ExpMethod::Hyb { threshold: 0.25 },
            ExpMethod::Ps2 {
                threshold: prt_sh::PS2_THRESHOLD,
            },
            ExpMethod::PsAdaptive {
                terms: 4,
                threshold: 1.0,
            },
        ],
    };
    let rows = compare_methods(&config, |_, _| {});
    assert_eq!(rows.len(), 2);
    for row in &rows {
        let err = |label: &str| {
            row.methods
                .iter()
                .find(|m| m.label == label)
                .unwrap()
                .coeff_error
        };
        let (products, exact, ol, hyb, ps2, ps) = (
            err("products"),
            err("exact"),
            err("OL"),
            err("HYB(T=0.25)"),
            err("PS*-2(T=0.125)"),
            err("PS4+auto(T=1)"),
        );
        println!(
            "K={}: products {products:.4} exact {exact:.4} OL {ol:.4} HYB {hyb:.4} PS*-2 {ps2:.4} PS4+auto {ps:.4}",
            row.n_blockers
        );
        // Measured here: K=8 products 0.0309, exact 0.0332, OL 0.0537, HYB 0.0324,
        // PS*-2 0.0330, PS4+auto 0.0332; K=20 products 0.0846, exact 0.0891, OL 0.1887,
        // HYB 0.0880, PS*-2 0.0885, PS4+auto 0.0892.
        let measured_products = if row.n_blockers == 8 { 0.0309 } else { 0.0846 };
        assert!(
            products > measured_products / TOL_MEASURED
                && products < measured_products * TOL_MEASURED,
            "K={}: products {products}, measured {measured_products}",
            row.n_blockers
        );
        for (name, e) in [
            ("exact", exact),
            ("HYB", hyb),
            ("PS*-2", ps2),
            ("PS4+auto", ps),
        ] {
            assert!(
                e <= 1.25 * products,
                "K={}: {name} {e} vs products {products}",
                row.n_blockers
            );
        }
        assert!(ol > hyb, "K={}: OL {ol} is the crudest", row.n_blockers);
        // Every shading error is finite and every cost was measured.
        assert!(
            row.methods
                .iter()
                .all(|m| m.shading_error.is_finite() && m.micros_per_receiver > 0.0)
        );
    }
    // OL degrades with the number of blockers (‖f̂‖ grows), much faster than HYB.
    let ol_growth = rows[1].methods[2].coeff_error / rows[0].methods[2].coeff_error;
    let hyb_growth = rows[1].methods[3].coeff_error / rows[0].methods[3].coeff_error;
    assert!(rows[1].mean_norm > rows[0].mean_norm);
    assert!(
        ol_growth > hyb_growth,
        "OL error grows {ol_growth}×, HYB {hyb_growth}×"
    );
}
