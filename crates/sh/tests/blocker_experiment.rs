//! `shexp.md` test 10 on a reduced grid: random blocker sets against the exact product
//! of their binary visibilities, for each way of approximating it. Asserts the
//! published conclusions: log-space accumulation with exact or careful exponentiation
//! (HYB, PS*) costs little accuracy over sequential products, while OL degrades as
//! ‖f̂‖ grows.

use prt_sh::{
    ExpMethod,
    experiment::{CompareConfig, compare_methods},
};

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
        let (products, exact, ol, hyb, ps) = (
            err("products"),
            err("exact"),
            err("OL"),
            err("HYB(T=0.25)"),
            err("PS4+auto(T=1)"),
        );
        println!(
            "K={}: products {products:.4} exact {exact:.4} OL {ol:.4} HYB {hyb:.4} PS* {ps:.4}",
            row.n_blockers
        );
        // The published table (K=8: 1.1%/1.1%/1.6%/1.2%; K=20: 4.5%/4.6%/6.8%/4.5%) at a
        // heavier blocker distribution: the ratios are what carries over.
        assert!(
            products > 0.005 && products < 0.2,
            "K={}: products {products}",
            row.n_blockers
        );
        for (name, e) in [("exact", exact), ("HYB", hyb), ("PS*", ps)] {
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
