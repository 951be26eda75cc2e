//! The checked-in generated sources of `prt-sh` are what the generators emit now, and the
//! basis generator's program is the SH basis of `prt-sh`'s convention.

use prt_xtask::{REGENERATE, basis, generated_files, workspace_root};

/// The generator's constants and recurrence are f64: agreement with the textbook
/// recurrence to a few ulps of values ≤ 2.2.
const TOL_PROGRAM_VS_REFERENCE: f64 = 1e-13;

#[test]
fn generated_files_are_up_to_date() {
    let root = workspace_root();
    let files = generated_files().expect("rustfmt must be installed to check generated files");
    assert_eq!(
        files.len(),
        4,
        "the basis and the product kernels, in Rust and in WGSL"
    );
    let stale: Vec<&str> = files
        .iter()
        .filter(|f| std::fs::read_to_string(root.join(f.path)).unwrap_or_default() != f.contents)
        .map(|f| f.path)
        .collect();
    assert!(
        stale.is_empty(),
        "stale generated file(s) {stale:?}: regenerate them with `{REGENERATE}`"
    );
}

#[test]
fn basis_program_matches_the_reference_recurrence() {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut dirs = vec![
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    for i in 0..300 {
        let z = 1.0 - 2.0 * (i as f64 + 0.5) / 300.0;
        let r = (1.0f64 - z * z).sqrt();
        let phi = golden * i as f64;
        dirs.push([r * phi.cos(), r * phi.sin(), z]);
    }
    for n in 1..=prt_sh::MAX_BANDS {
        for d in &dirs {
            let got = basis::eval_f64(n, *d);
            let want = prt_sh::eval_basis_reference(n, *d);
            for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                assert!(
                    (g - w).abs() < TOL_PROGRAM_VS_REFERENCE,
                    "n={n} i={i} dir={d:?}: {g} vs {w}"
                );
            }
        }
    }
}

#[test]
fn generated_basis_is_generic_code_for_every_band_count() {
    let src = basis::source();
    for n in 1..=prt_sh::MAX_BANDS {
        assert!(src.contains(&format!("pub(crate) fn eval_{n}<T: ShLane>(")));
    }
    // One copy only: no f32-specific duplicate.
    assert!(!src.contains("x: f32"));
}
