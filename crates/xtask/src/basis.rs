//! The generator of `prt-sh`'s hard-coded basis (`crates/sh/src/generated/basis.rs`),
//! a port of the former `crates/sh/tools/gen_basis.py`.
//!
//! The code is the Cartesian form of the associated-Legendre recurrence with every
//! normalisation constant folded in (the structure of Sloan, "Efficient spherical
//! harmonic evaluation", JCGT 2013). With `Q_l^m = s_m K_l^m P_l^m(z) / sin^m θ`
//! (`s_0 = 1`, `s_m = √2`), `c_m + i s_m = (x + i y)^m`:
//!
//! - `Q_m^m = s_m K_m^m (2m−1)!!` ([`q_diagonal`]),
//! - `Q_{m+1}^m = a z Q_m^m` and `Q_l^m = a z Q_{l−1}^m + b Q_{l−2}^m` ([`q_step`]), from
//!   `(l−m) P_l^m = (2l−1) z P_{l−1}^m − (l+m−1) P_{l−2}^m`,
//! - `y_l0 = Q_l^0`, `y_lm = Q_l^m c_m`, `y_l,−m = Q_l^m s_m`.
//!
//! The constants are computed in f64 from closed-form ratios of the `K_l^m` (a few ulps)
//! and written as the nearest `f32`, shortest round-trip form. [`eval_f64`] runs the
//! same program in f64 so that a test can check it against the reference recurrence
//! of `prt-sh`.
//!
//! Convention (must match `crates/sh/src/lib.rs`): real orthonormal SH, no
//! Condon–Shortley phase, polar axis +z, flat index `l(l+1)+m`.

use prt_sh::MAX_BANDS;
use std::f64::consts::PI;
use std::fmt::Write;

/// `K_m^m (2m−1)!!`, times `√2` for `m > 0`: the constant `Q_m^m`.
pub fn q_diagonal(m: usize) -> f64 {
    // K_m^m² = (2m+1)/(4π) / (2m)!, and (2m−1)!!² / (2m)! = Π_{t=1..m} (2t−1)/(2t).
    let mut ratio = 1.0f64;
    for t in 1..=m {
        ratio *= (2 * t - 1) as f64 / (2 * t) as f64;
    }
    let k = ((2 * m + 1) as f64 / (4.0 * PI) * ratio).sqrt();
    if m > 0 {
        std::f64::consts::SQRT_2 * k
    } else {
        k
    }
}

/// The recurrence coefficients `(a, b)` of `Q_l^m = a z Q_{l−1}^m + b Q_{l−2}^m` for
/// `l > m` (`b = 0` when `l = m + 1`).
pub fn q_step(l: usize, m: usize) -> (f64, f64) {
    debug_assert!(l > m);
    let (lf, mf) = (l as f64, m as f64);
    // K_l^m / K_{l−1}^m = √((2l+1)/(2l−1) · (l−m)/(l+m)).
    let k1 = ((2.0 * lf + 1.0) / (2.0 * lf - 1.0) * (lf - mf) / (lf + mf)).sqrt();
    if l == m + 1 {
        return (k1 * (2.0 * mf + 1.0), 0.0);
    }
    // K_l^m / K_{l−2}^m = √((2l+1)/(2l−3) · (l−m)(l−m−1) / ((l+m)(l+m−1))).
    let k2 = ((2.0 * lf + 1.0) / (2.0 * lf - 3.0) * (lf - mf) * (lf - mf - 1.0)
        / ((lf + mf) * (lf + mf - 1.0)))
        .sqrt();
    (
        k1 * (2.0 * lf - 1.0) / (lf - mf),
        -k2 * (lf + mf - 1.0) / (lf - mf),
    )
}

/// The generated program run in f64 at `dir` (unit): the basis values of `n_bands` bands.
pub fn eval_f64(n_bands: usize, dir: [f64; 3]) -> Vec<f64> {
    let [x, y, z] = dir;
    let mut out = vec![0.0; n_bands * n_bands];
    let (mut c, mut s) = (1.0f64, 0.0f64);
    for m in 0..n_bands {
        if m == 1 {
            (c, s) = (x, y);
        } else if m > 1 {
            (c, s) = (x * c - y * s, x * s + y * c);
        }
        let (mut q2, mut q1) = (0.0, q_diagonal(m));
        for l in m..n_bands {
            let q = if l == m {
                q1
            } else {
                let (a, b) = q_step(l, m);
                let q = a * z * q1 + b * q2;
                (q2, q1) = (q1, q);
                q
            };
            if m == 0 {
                out[l * (l + 1)] = q;
            } else {
                out[l * (l + 1) + m] = q * c;
                out[l * (l + 1) - m] = q * s;
            }
        }
    }
    out
}

/// A constant as an `f32` literal inside `T::splat(..)`: the nearest `f32`, shortest form.
fn lit(v: f64) -> String {
    format!("T::splat({:?}_f32)", v as f32)
}

/// The function for `n` bands.
fn function(n: usize) -> String {
    let nc = n * n;
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(
        w,
        "/// Real SH basis for {n} band(s) ({nc} coefficients) at the unit direction (x, y, z)."
    );
    let _ = writeln!(w, "#[inline(always)]");
    if n == 1 {
        // The constant band reads no coordinate.
        let _ = writeln!(w, "#[allow(unused_variables)]");
    }
    let _ = writeln!(
        w,
        "pub(crate) fn eval_{n}<T: ShLane>(x: T, y: T, z: T, out: &mut [T]) {{"
    );
    let _ = writeln!(w, "let out = &mut out[..{nc}];");
    for m in 0..n {
        if m == 1 {
            let _ = writeln!(w, "let c1 = x;\nlet s1 = y;");
        } else if m > 1 {
            let p = m - 1;
            let _ = writeln!(w, "let c{m} = x * c{p} - y * s{p};");
            let _ = writeln!(w, "let s{m} = x * s{p} + y * c{p};");
        }
        for l in m..n {
            if l == m {
                let _ = writeln!(w, "let q{l}_{m} = {};", lit(q_diagonal(m)));
            } else {
                let (a, b) = q_step(l, m);
                if l == m + 1 {
                    let _ = writeln!(w, "let q{l}_{m} = {} * z * q{}_{m};", lit(a), l - 1);
                } else {
                    let _ = writeln!(
                        w,
                        "let q{l}_{m} = {} * z * q{}_{m} + {} * q{}_{m};",
                        lit(a),
                        l - 1,
                        lit(b),
                        l - 2
                    );
                }
            }
            if m == 0 {
                let _ = writeln!(w, "out[{}] = q{l}_0;", l * (l + 1));
            } else {
                let _ = writeln!(w, "out[{}] = q{l}_{m} * c{m};", l * (l + 1) + m);
                let _ = writeln!(w, "out[{}] = q{l}_{m} * s{m};", l * (l + 1) - m);
            }
        }
    }
    s.push_str("}\n");
    s
}

/// The unformatted source of `crates/sh/src/generated/basis.rs`.
pub fn source() -> String {
    let mut s = format!(
        "// @generated by `{}` (crates/xtask/src/basis.rs). Do not edit by hand.\n\
         //! Hard-coded real SH evaluation for 1 to {MAX_BANDS} bands, generic over\n\
         //! [`ShLane`]: `f32` for one direction, `wide::f32x8` for eight. The derivation is in\n\
         //! the generator's docs (`prt_xtask::basis`).\n\n\
         use crate::lanes::ShLane;\n",
        crate::REGENERATE
    );
    for n in 1..=MAX_BANDS {
        s.push('\n');
        s.push_str(&function(n));
    }
    s
}

/// A constant as a WGSL `f32` literal: the nearest `f32`, shortest round-trip form, with the
/// `f` suffix (the same value as the Rust literal of [`source`]).
fn wgsl_lit(v: f64) -> String {
    format!("{:?}f", v as f32)
}

/// The WGSL function for `n` bands: `fn sh_basis_N(x, y, z) -> array<f32, N²>`, the same
/// program and constants as the Rust `eval_N`.
fn wgsl_function(n: usize) -> String {
    let nc = n * n;
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(
        w,
        "// Real SH basis for {n} band(s) ({nc} coefficients) at the unit direction (x, y, z)."
    );
    let _ = writeln!(
        w,
        "fn sh_basis_{n}(x: f32, y: f32, z: f32) -> array<f32, {nc}> {{"
    );
    let _ = writeln!(w, "    var out: array<f32, {nc}>;");
    if n == 1 {
        let _ = writeln!(w, "    _ = x + y + z;");
    }
    for m in 0..n {
        if m == 1 {
            let _ = writeln!(w, "    let c1 = x;\n    let s1 = y;");
        } else if m > 1 {
            let p = m - 1;
            let _ = writeln!(w, "    let c{m} = x * c{p} - y * s{p};");
            let _ = writeln!(w, "    let s{m} = x * s{p} + y * c{p};");
        }
        for l in m..n {
            if l == m {
                let _ = writeln!(w, "    let q{l}_{m} = {};", wgsl_lit(q_diagonal(m)));
            } else {
                let (a, b) = q_step(l, m);
                if l == m + 1 {
                    let _ = writeln!(
                        w,
                        "    let q{l}_{m} = {} * z * q{}_{m};",
                        wgsl_lit(a),
                        l - 1
                    );
                } else {
                    let _ = writeln!(
                        w,
                        "    let q{l}_{m} = {} * z * q{}_{m} + {} * q{}_{m};",
                        wgsl_lit(a),
                        l - 1,
                        wgsl_lit(b),
                        l - 2
                    );
                }
            }
            if m == 0 {
                let _ = writeln!(w, "    out[{}] = q{l}_0;", l * (l + 1));
            } else {
                let _ = writeln!(w, "    out[{}] = q{l}_{m} * c{m};", l * (l + 1) + m);
                let _ = writeln!(w, "    out[{}] = q{l}_{m} * s{m};", l * (l + 1) - m);
            }
        }
    }
    s.push_str("    return out;\n}\n");
    s
}

/// The WGSL twin of [`source`] (`crates/gpu/src/generated/basis.wgsl`): one function
/// `sh_basis_N` per band count 1 to 8, the same program and `f32` constants.
pub fn wgsl_source() -> String {
    let mut s = format!(
        "// @generated by `{}` (crates/xtask/src/basis.rs). Do not edit by hand.\n\
         // Hard-coded real SH evaluation for 1 to {MAX_BANDS} bands: the WGSL twin of\n\
         // crates/sh/src/generated/basis.rs (same program, same f32 constants).\n",
        crate::REGENERATE
    );
    for n in 1..=MAX_BANDS {
        s.push('\n');
        s.push_str(&wgsl_function(n));
    }
    s
}
