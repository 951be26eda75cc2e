//! Triple products: `shexp.md` tests 1–3, the tensor's structure, and the kernels.

mod common;
use common::*;
use prt_sh::{SQRT_4PI, TripleProduct, eval_basis_reference, n_coeffs, unit};

/// Γ is computed by an exact product rule in f64.
const TOL_EXACT: f64 = 1e-12;

#[test]
fn product_matrix_of_unit_is_identity() {
    for n in 1..=8 {
        let tp = TripleProduct::new(n);
        let mut u = vec![0.0; n * n];
        u[0] = SQRT_4PI;
        let m = tp.product_matrix(&u);
        let nc = n * n;
        for j in 0..nc {
            for k in 0..nc {
                let e = if j == k { 1.0 } else { 0.0 };
                assert!(
                    (m[j * nc + k] - e).abs() <= TOL_EXACT,
                    "n={n} ({j},{k}) = {}",
                    m[j * nc + k]
                );
            }
        }
    }
}

#[test]
fn nonzero_counts_match_the_design_notes() {
    // shexp.md step 0: 353 non-zeros at n = 4 (194 with i ≤ j), 2907 at n = 6 (1517).
    let tp4 = TripleProduct::new(4);
    assert_eq!(tp4.entries().len(), 353);
    assert_eq!(tp4.n_entries_folded(), 194);
    let tp6 = TripleProduct::new(6);
    assert_eq!(tp6.entries().len(), 2907);
    assert_eq!(tp6.n_entries_folded(), 1517);
}

#[test]
fn tensor_is_symmetric_and_obeys_selection_rules() {
    let tp = TripleProduct::new(5);
    let nc = 25;
    let mut dense = vec![0.0; nc * nc * nc];
    for e in tp.entries() {
        dense[(e.i as usize * nc + e.j as usize) * nc + e.k as usize] = e.value;
    }
    for e in tp.entries() {
        let (i, j, k) = (e.i as usize, e.j as usize, e.k as usize);
        assert_eq!(dense[(j * nc + i) * nc + k], e.value);
        assert_eq!(dense[(k * nc + j) * nc + i], e.value);
        let (li, lj, lk) = (prt_sh::band_of(i), prt_sh::band_of(j), prt_sh::band_of(k));
        assert!(
            lk >= li.abs_diff(lj) && lk <= li + lj,
            "triangle rule at {i},{j},{k}"
        );
        assert_eq!((li + lj + lk) % 2, 0, "parity rule at {i},{j},{k}");
    }
}

#[test]
fn product_is_commutative() {
    let mut rng = Rng(7);
    for n in [2, 4, 6, 8] {
        let tp = TripleProduct::new(n);
        let nc = n * n;
        for _ in 0..20 {
            let f: Vec<f32> = (0..nc).map(|_| rng.range(-1.0, 1.0) as f32).collect();
            let g: Vec<f32> = (0..nc).map(|_| rng.range(-1.0, 1.0) as f32).collect();
            let (mut fg, mut gf) = (vec![0.0; nc], vec![0.0; nc]);
            tp.product(&f, &g, &mut fg);
            tp.product(&g, &f, &mut gf);
            assert_eq!(
                fg, gf,
                "n={n}: the grouped kernel is symmetric term by term"
            );
        }
    }
}

#[test]
fn product_is_exact_for_band_limited_factors() {
    // If l_max(f) + l_max(g) ≤ n − 1, the pointwise product lies in the first n bands.
    let mut rng = Rng(11);
    for (n, lf, lg) in [(4usize, 1usize, 2usize), (6, 2, 3), (8, 3, 4), (8, 0, 7)] {
        let tp = TripleProduct::new(n);
        let nc = n * n;
        let mut f = vec![0.0; nc];
        let mut g = vec![0.0; nc];
        for i in 0..(lf + 1) * (lf + 1) {
            f[i] = rng.range(-1.0, 1.0);
        }
        for i in 0..(lg + 1) * (lg + 1) {
            g[i] = rng.range(-1.0, 1.0);
        }
        let fg = tp.product_f64(&f, &g);
        let eval = |c: &[f64], d: [f64; 3]| -> f64 {
            eval_basis_reference(n, d)
                .iter()
                .zip(c)
                .map(|(y, c)| y * c)
                .sum()
        };
        let brute = project_smooth(n, 16, 33, |d| eval(&f, d) * eval(&g, d));
        for k in 0..nc {
            assert!(
                (fg[k] - brute[k]).abs() < 1e-11,
                "n={n} k={k}: {} vs {}",
                fg[k],
                brute[k]
            );
        }
        // The f32 kernel agrees to f32 precision.
        let (f32f, f32g) = (to_f32(&f), to_f32(&g));
        let mut out = vec![0.0f32; nc];
        tp.product(&f32f, &f32g, &mut out);
        assert!(rel_err_f64(&to_f64(&out), &fg) < 1e-5);
    }
}

#[test]
fn square_matches_product_with_itself() {
    let mut rng = Rng(3);
    for n in 1..=8 {
        let tp = TripleProduct::new(n);
        let nc = n_coeffs(n);
        let f: Vec<f32> = (0..nc).map(|_| rng.range(-1.0, 1.0) as f32).collect();
        let (mut p, mut s) = (vec![0.0; nc], vec![0.0; nc]);
        tp.product(&f, &f, &mut p);
        tp.square(&f, &mut s);
        for k in 0..nc {
            assert!(
                (p[k] - s[k]).abs() < 1e-5 * (1.0 + p[k].abs()),
                "n={n} k={k}"
            );
        }
    }
}

#[test]
fn unit_is_the_product_identity() {
    let tp = TripleProduct::new(6);
    let mut rng = Rng(5);
    let f: Vec<f32> = (0..36).map(|_| rng.range(-1.0, 1.0) as f32).collect();
    let mut out = vec![0.0; 36];
    tp.product(&unit(6), &f, &mut out);
    for k in 0..36 {
        assert!((out[k] - f[k]).abs() < 1e-6);
    }
}

#[test]
fn truncated_product_is_not_associative_but_close() {
    // shexp.md step 0: ~0.1% mean and a few % max difference over three caps.
    let n = 4;
    let tp = TripleProduct::new(n);
    let mut rng = Rng(21);
    let mut max_diff: f64 = 0.0;
    let mut any_diff = false;
    for _ in 0..30 {
        let caps: Vec<Vec<f64>> = (0..3)
            .map(|_| {
                let alpha = rng.range(5.0, 45.0).to_radians();
                rotate_zonal_f64(&prt_sh::cap_visibility_zh(n, alpha), rng.direction())
            })
            .collect();
        let left = tp.product_f64(&tp.product_f64(&caps[0], &caps[1]), &caps[2]);
        let right = tp.product_f64(&caps[0], &tp.product_f64(&caps[1], &caps[2]));
        let d = rel_err_f64(&left, &right);
        any_diff |= d > 1e-9;
        max_diff = max_diff.max(d);
    }
    assert!(any_diff, "truncation makes the product non-associative");
    assert!(max_diff < 0.05, "but only slightly: {max_diff}");
}

#[test]
fn multiply_counts_are_reported_and_near_the_factored_kernels() {
    // Snyder's factored products use 399 (n = 4) and 2527 (n = 6) multiplies.
    let tp4 = TripleProduct::new(4);
    let tp6 = TripleProduct::new(6);
    let (m4, m6) = (tp4.n_multiplies_product(), tp6.n_multiplies_product());
    println!(
        "multiplies per product: n=4 {m4}, n=6 {m6}; per square: n=4 {}, n=6 {}",
        tp4.n_multiplies_square(),
        tp6.n_multiplies_square()
    );
    assert!(
        m4 < 2 * 399 && m6 < 2 * 2527,
        "within 2× of the factored counts"
    );
    assert!(tp4.n_multiplies_square() < m4 && tp6.n_multiplies_square() < m6);
}
