//! Overlapping blockers: binary visibility is idempotent (`V·V = V`), truncated SH
//! products are not, so `k` copies of one cap darken again with every product. The
//! truth for `k` coincident copies is the single cap's closed-form ZH, rotated.
//! Issue 8 states 8 %, 19 %, 29 % coefficient error for 2, 4, 8 copies of a 20° cap
//! (4 bands); this test reproduces them.

use prt_sh::{
    ExpMethod, Shexp, cap_visibility_zh,
    experiment::{CapBlocker, accumulate_log, sequential_products},
    n_coeffs, relative_error, rotate_zonal,
};

/// Relative L2 coefficient error of `k` coincident 20° caps, by products and by SHEXP
/// (exact exponentiation of the summed logs, and HYB).
fn overlap_errors(k: usize) -> (f64, f64, f64) {
    let n = 4;
    let nc = n_coeffs(n);
    let shexp = Shexp::new(n);
    let axis = [0.3f32, 0.2, 0.932_737_9];
    let alpha = 20f64.to_radians();
    let zh: Vec<f32> = cap_visibility_zh(n, alpha)
        .iter()
        .map(|&x| x as f32)
        .collect();
    let mut truth = vec![0.0f32; nc];
    rotate_zonal(&zh, axis, &mut truth);
    let blockers = vec![
        CapBlocker {
            axis,
            alpha: alpha as f32,
        };
        k
    ];
    let mut g = vec![0.0f32; nc];
    sequential_products(&shexp, &blockers, &mut g);
    let e_products = relative_error(&g, &truth);
    let mut f = vec![0.0f32; nc];
    accumulate_log(&shexp, &blockers, &mut f);
    shexp.exp(ExpMethod::Exact, &f, &mut g);
    let e_exact = relative_error(&g, &truth);
    shexp.exp(ExpMethod::Hyb { threshold: 0.25 }, &f, &mut g);
    let e_hyb = relative_error(&g, &truth);
    (e_products, e_exact, e_hyb)
}

/// The figures of issue 8, to the precision it gives them (whole percent).
const TOL_PERCENT: f64 = 0.6;

#[test]
fn coincident_caps_darken_truncated_products() {
    let mut last = 0.0;
    for (k, stated) in [(2usize, 8.0f64), (4, 19.0), (8, 29.0)] {
        let (products, exact, hyb) = overlap_errors(k);
        println!(
            "{k} copies of a 20° cap: products {:.2} %, SHEXP exact {:.2} %, HYB {:.2} %",
            100.0 * products,
            100.0 * exact,
            100.0 * hyb
        );
        assert!(
            (100.0 * products - stated).abs() < TOL_PERCENT,
            "{k} copies: products {products}, issue 8 says {stated} %"
        );
        // Log-space accumulation sees the same k-fold darkening: exp*(k log*(g)) is
        // the k-th power of g in the product algebra (what the products compute, up to
        // their truncation order), so it cannot undo the overlap either.
        assert!(exact > 0.5 * products, "{k} copies: exact {exact}");
        assert!(products > last, "the error grows with the copies");
        last = products;
    }
    // One copy: the product with the unit function is exact (to rounding).
    assert!(overlap_errors(1).0 < 1e-5);
}
