//! WGSL sources: the generated SH functions (`src/generated/*.wgsl`, written by
//! `cargo run -p prt-xtask -- codegen` from the same generators and tensor as `prt-sh`'s
//! Rust kernels) and the hand-written passes (`src/shaders/*.wgsl`), assembled per band
//! count.

use prt_sh::{MAX_BANDS, n_coeffs};

/// Generated `sh_basis_N` for 1 to 8 bands.
pub const BASIS_WGSL: &str = include_str!("generated/basis.wgsl");
/// Generated `sh_product_N` / `sh_square_N` for 2 to 8 bands (`prt_xtask::kernels::WGSL_BANDS`:
/// the Rust side's generated kernels, and its grouped sparse loop unrolled at 7 and 8).
pub const PRODUCT_WGSL: &str = include_str!("generated/product.wgsl");
/// The structs every SHEXP module shares (`Params`, `Sphere`, `Receiver`, `RestSphere`,
/// `SphereTransform`; their Rust twins are in [`crate::layout`]).
pub const TYPES_WGSL: &str = include_str!("shaders/types.wgsl");
/// The SHEXP passes (`accumulate`, `exponentiate`, `shade_diffuse`).
pub const SHEXP_WGSL: &str = include_str!("shaders/shexp.wgsl");
/// Sphere posing and distance culling (`pose`, `cull`).
pub const PREP_WGSL: &str = include_str!("shaders/prep.wgsl");

/// Glossy lookups (`shade_glossy`).
pub const GLOSSY_WGSL: &str = include_str!("shaders/glossy.wgsl");

/// The glossy module for `n_bands` (2 to 8): `NB`, `NC`, the shared structs,
/// `cube_face_st` and `cube_taps` (from [`SHEXP_WGSL`]) and [`GLOSSY_WGSL`].
///
/// # Panics
/// If `n_bands` is outside 2..=8.
pub fn glossy_source(n_bands: usize) -> String {
    assert!((2..=MAX_BANDS).contains(&n_bands), "2 to 8 bands");
    format!(
        "const NB: u32 = {n_bands}u;\nconst NC: u32 = {}u;\n\n{TYPES_WGSL}\n{}\n{}\n{GLOSSY_WGSL}",
        n_coeffs(n_bands),
        extract_function(SHEXP_WGSL, "cube_face_st").expect("cube_face_st in shexp.wgsl"),
        extract_function(SHEXP_WGSL, "cube_taps").expect("cube_taps in shexp.wgsl")
    )
}

/// The G-buffer raster pass and the pixel gather (`vs_gbuffer`, `fs_gbuffer`, `gather`).
pub const GBUFFER_WGSL: &str = include_str!("shaders/gbuffer.wgsl");

/// The G-buffer module: the shared structs and [`GBUFFER_WGSL`].
pub fn gbuffer_source() -> String {
    format!("{TYPES_WGSL}\n{GBUFFER_WGSL}")
}

/// The posing and culling module: the shared structs and [`PREP_WGSL`] (no SH code, any
/// band count).
pub fn prep_source() -> String {
    format!("{TYPES_WGSL}\n{PREP_WGSL}")
}

/// The text of function `name` in `source`: from its `fn name(` line to the first line
/// that is exactly `}` (the comment lines above it stay behind).
pub fn extract_function<'a>(source: &'a str, name: &str) -> Option<&'a str> {
    let start = source.find(&format!("fn {name}("))?;
    let end = start + source[start..].find("\n}\n")? + 3;
    Some(&source[start..end])
}

/// The complete SHEXP shader for `n_bands` (2 to 8): constants `NB`, `NC`, the generated
/// functions this band count uses, the wrappers `sh_basis`, `sh_square`, `sh_product`
/// (generated straight-line code, the statements of `prt_sh::TripleProduct`'s kernels in
/// their order), then the passes.
///
/// # Panics
/// If `n_bands` is outside 2..=8 (callers check), or a generated file lacks a function
/// (a stale checkout: `cargo run -p prt-xtask -- codegen`).
pub fn shexp_source(n_bands: usize) -> String {
    assert!((2..=MAX_BANDS).contains(&n_bands), "2 to 8 bands");
    let nc = n_coeffs(n_bands);
    let basis = format!("sh_basis_{n_bands}");
    let mut s = format!(
        "const NB: u32 = {n_bands}u;\nconst NC: u32 = {nc}u;\n\n{}\n",
        extract_function(BASIS_WGSL, &basis).expect("generated basis function")
    );
    s.push_str(&format!(
        "fn sh_basis(d: vec3<f32>) -> array<f32, NC> {{\n    return {basis}(d.x, d.y, d.z);\n}}\n\n"
    ));
    for f in ["sh_square", "sh_product"] {
        let name = format!("{f}_{n_bands}");
        s.push_str(extract_function(PRODUCT_WGSL, &name).expect("generated product kernel"));
        s.push('\n');
    }
    s.push_str(&format!(
        "fn sh_square(f: array<f32, NC>) -> array<f32, NC> {{\n    return sh_square_{n_bands}(f);\n}}\n\n\
         fn sh_product(f: array<f32, NC>, g: array<f32, NC>) -> array<f32, NC> {{\n    return sh_product_{n_bands}(f, g);\n}}\n\n"
    ));
    s.push_str(TYPES_WGSL);
    s.push_str(SHEXP_WGSL);
    s
}
