//! Rotation: Ivanic–Ruedenberg against re-projection of the rotated function, band
//! norms, composition, and zonal rotation (part of `shexp.md` test 4).

mod common;
use common::*;
use proptest::prelude::*;
use prt_sh::{ShRotation, cap_visibility_zh, eval_basis_reference, rotate_zonal};

/// f64 rotation matrices built by recurrence: a few ulps per band.
const TOL_ROT: f64 = 1e-10;

fn eval_f64(c: &[f64], n: usize, d: [f64; 3]) -> f64 {
    eval_basis_reference(n, d)
        .iter()
        .zip(c)
        .map(|(y, c)| y * c)
        .sum()
}

#[test]
fn rotation_agrees_with_reprojection_of_the_rotated_function() {
    let mut rng = Rng(42);
    for n in 1..=8 {
        for _ in 0..5 {
            let r = rng.rotation();
            let f: Vec<f64> = (0..n * n).map(|_| rng.range(-1.0, 1.0)).collect();
            let rot = ShRotation::from_matrix(n, r);
            let g = rot.apply_f64(&f);
            // g(ω) = f(Rᵀ ω), projected exactly by a product rule.
            let rt = transpose(&r);
            let brute = project_smooth(n, n + 2, 2 * n + 3, |d| eval_f64(&f, n, mat_vec(&rt, d)));
            let e = rel_err_f64(&g, &brute);
            assert!(e < TOL_ROT, "n={n}: relative error {e}");
        }
    }
}

#[test]
fn rotation_moves_a_feature_from_d_to_r_d() {
    // A zonal lobe about +z rotated by R peaks at R·z.
    let n = 6;
    let mut rng = Rng(1);
    let r = rng.rotation();
    let z = cap_visibility_zh(n, 0.4)
        .iter()
        .map(|x| -x)
        .collect::<Vec<_>>();
    let f = rotate_zonal_f64(&z, [0.0, 0.0, 1.0]);
    let g = ShRotation::from_matrix(n, r).apply_f64(&f);
    let expect = rotate_zonal_f64(&z, mat_vec(&r, [0.0, 0.0, 1.0]));
    assert!(rel_err_f64(&g, &expect) < TOL_ROT);
}

#[test]
fn zonal_rotation_matches_projection_of_the_rotated_cap() {
    // shexp.md test 4: rotate_zonal of the cap visibility against brute-force
    // projection of the binary visibility about the same axis.
    let mut rng = Rng(9);
    let n = 4;
    for _ in 0..3 {
        let s = rng.direction();
        let alpha = rng.range(10.0, 50.0).to_radians();
        let zh = to_f32(&cap_visibility_zh(n, alpha));
        let mut fast = vec![0.0f32; n * n];
        rotate_zonal(&zh, [s[0] as f32, s[1] as f32, s[2] as f32], &mut fast);
        let cos_a = alpha.cos();
        let brute = project_binary(n, 1000, 2000, |d| {
            if d[0] * s[0] + d[1] * s[1] + d[2] * s[2] > cos_a {
                0.0
            } else {
                1.0
            }
        });
        let max_abs = fast
            .iter()
            .zip(&brute)
            .map(|(a, b)| (*a as f64 - b).abs())
            .fold(0.0, f64::max);
        // The binary edge costs O(1/grid) with a midpoint rule: measured ≤ 2.6e-5.
        assert!(max_abs < 1e-4, "max abs difference {max_abs}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]

    #[test]
    fn rotation_preserves_band_norms(seed in any::<u64>(), n in 1usize..=8) {
        let mut rng = Rng(seed);
        let rot = ShRotation::from_matrix(n, rng.rotation());
        let f: Vec<f32> = (0..n * n).map(|_| rng.range(-2.0, 2.0) as f32).collect();
        let mut g = vec![0.0f32; n * n];
        rot.apply(&f, &mut g);
        for l in 0..n {
            let band = l * l..(l + 1) * (l + 1);
            let a: f32 = f[band.clone()].iter().map(|x| x * x).sum();
            let b: f32 = g[band].iter().map(|x| x * x).sum();
            prop_assert!((a - b).abs() <= 1e-4 * (1.0 + a), "band {} norm {} -> {}", l, a, b);
        }
    }

    #[test]
    fn rotations_compose(seed in any::<u64>(), n in 2usize..=7) {
        let mut rng = Rng(seed);
        let (r1, r2) = (rng.rotation(), rng.rotation());
        let r12 = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| r1[i][k] * r2[k][j]).sum::<f64>()));
        let f: Vec<f64> = (0..n * n).map(|_| rng.range(-1.0, 1.0)).collect();
        let two_steps = ShRotation::from_matrix(n, r1).apply_f64(&ShRotation::from_matrix(n, r2).apply_f64(&f));
        let one_step = ShRotation::from_matrix(n, r12).apply_f64(&f);
        prop_assert!(rel_err_f64(&two_steps, &one_step) < TOL_ROT);
    }

    #[test]
    fn inverse_rotation_undoes_rotation(seed in any::<u64>(), n in 1usize..=8) {
        let mut rng = Rng(seed);
        let r = rng.rotation();
        let f: Vec<f64> = (0..n * n).map(|_| rng.range(-1.0, 1.0)).collect();
        let back = ShRotation::from_matrix(n, transpose(&r)).apply_f64(&ShRotation::from_matrix(n, r).apply_f64(&f));
        prop_assert!(rel_err_f64(&back, &f) < TOL_ROT);
    }

    #[test]
    fn zonal_rotation_equals_general_rotation_of_the_zonal_vector(seed in any::<u64>(), n in 1usize..=8) {
        let mut rng = Rng(seed);
        let z: Vec<f64> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
        let axis = rng.direction();
        // Any rotation that takes +z to the axis.
        let zaxis = [0.0, 0.0, 1.0];
        let r = rotation_between(zaxis, axis);
        let general = ShRotation::from_matrix(n, r).apply_f64(&rotate_zonal_f64(&z, zaxis));
        let mut fast = vec![0.0f32; n * n];
        rotate_zonal(&to_f32(&z), [axis[0] as f32, axis[1] as f32, axis[2] as f32], &mut fast);
        prop_assert!(rel_err_f64(&to_f64(&fast), &general) < 1e-5);
    }
}

/// The rotation about `a × b` taking unit `a` to unit `b` (Rodrigues).
fn rotation_between(a: [f64; 3], b: [f64; 3]) -> [[f64; 3]; 3] {
    let v = [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ];
    let c = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    if c < -0.999_999 {
        return [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];
    }
    let k = 1.0 / (1.0 + c);
    [
        [
            v[0] * v[0] * k + c,
            v[0] * v[1] * k - v[2],
            v[0] * v[2] * k + v[1],
        ],
        [
            v[1] * v[0] * k + v[2],
            v[1] * v[1] * k + c,
            v[1] * v[2] * k - v[0],
        ],
        [
            v[2] * v[0] * k - v[1],
            v[2] * v[1] * k + v[0],
            v[2] * v[2] * k + c,
        ],
    ]
}
