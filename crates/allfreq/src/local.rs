//! The 64 local light directions (8×8) of the material and its response `b_j(ω_o)`.
//!
//! **Layout (inferred; the dissertation only says "8×8 BTF").** The upper hemisphere of a
//! vertex's tangent frame (`z` = normal, `prt_geom::Frame::from_normal`) is cut into 8 rings
//! of equal width in `cos θ` and 8 sectors in `φ` (from `+x` towards `+y`): bin
//! `j = 8·i_θ + i_φ` covers `cos θ ∈ [1 − (i_θ+1)/8, 1 − i_θ/8]`, `φ ∈ 2π[i_φ, i_φ+1]/8`.
//! This is `prt_biscale::btf::DirSampling::EqualArea { n_theta: 8, n_phi: 8 }`, the light
//! sampling of the project's BTFs, so a BTF's 64 values per view are the 64 responses
//! directly. Every bin has solid angle `2π/64`, and the cosine varies by at most `1/8`
//! inside a bin. (Round 3 used an equal-area concentric map, whose outer bins span
//! `cos θ ∈ [0, 0.44]`: its bin-mean cosine made the Lambertian error under a sun 2–3×
//! larger.)
//!
//! **Response.** With `L_{p,j} = ∫_{bin j} V(ω) L(ω) dω` (what a transfer-matrix row gives),
//! eq. 4.8's `R = Σ_j b_j L_{p,j}` holds for `b_j(ω_o) = (1/Δω_j) ∫_{bin j} f(ω_o, ω) cos θ dω`,
//! the bin-mean of BRDF × cosine. It is computed by an equal-weight `Q×Q` rule over each
//! bin's square cell (equal-area map, so equal weights are exact weights). The remaining
//! error is that light inside one bin is weighted by the bin-mean cosine instead of its own.

use glam::Vec3;
use prt_scene::{Material, MaterialKind};

/// Bins per axis of the local layout.
pub const LOCAL_RES: usize = 8;
/// Local light directions per vertex, `M = 64` (§4.3 [D]).
pub const N_LOCAL: usize = LOCAL_RES * LOCAL_RES;
/// Quadrature points per axis per bin of a view-independent response (`Q² = 64` per bin).
pub const RESPONSE_Q: usize = 8;

/// The bin of a local direction `w` (unit, tangent frame), or `None` at or below the horizon.
#[inline]
pub fn local_bin(w: Vec3) -> Option<usize> {
    if w.z <= 0.0 {
        return None;
    }
    let r = LOCAL_RES as f32;
    let it = (((1.0 - w.z) * r) as usize).min(LOCAL_RES - 1);
    let mut phi = w.y.atan2(w.x);
    if phi < 0.0 {
        phi += std::f32::consts::TAU;
    }
    let ip = ((phi * (r / std::f32::consts::TAU)) as usize).min(LOCAL_RES - 1);
    Some(it * LOCAL_RES + ip)
}

/// The local direction at position `(su, sv) ∈ [0,1]²` inside bin `j` (`su` along `φ`,
/// `sv` along `1 − cos θ`; `(½, ½)` is its centre).
#[inline]
pub fn bin_direction(j: usize, su: f32, sv: f32) -> Vec3 {
    let r = LOCAL_RES as f32;
    let z = 1.0 - ((j / LOCAL_RES) as f32 + sv) / r;
    let phi = std::f32::consts::TAU * ((j % LOCAL_RES) as f32 + su) / r;
    let s = (1.0 - z * z).max(0.0).sqrt();
    Vec3::new(s * phi.cos(), s * phi.sin(), z)
}

/// Solid angle of every bin, `2π/64`.
pub const BIN_SOLID_ANGLE: f32 = std::f32::consts::TAU / N_LOCAL as f32;

/// BRDF `f(wo, wi)` of `m` in the local frame (normal +Z), the same model as
/// `prt_render::bsdf::eval`: `albedo/π`, plus for Phong `ks (e+2)/(2π) cos^e α` about the
/// mirror direction of `wo` (Lafortune & Willems 1994).
pub fn brdf(m: &Material, wo: Vec3, wi: Vec3) -> Vec3 {
    if wi.z <= 0.0 || wo.z <= 0.0 {
        return Vec3::ZERO;
    }
    let diffuse = m.albedo * std::f32::consts::FRAC_1_PI;
    match m.kind {
        MaterialKind::Diffuse => diffuse,
        MaterialKind::Phong { exponent, ks } => {
            let mirror = Vec3::new(-wo.x, -wo.y, wo.z);
            let c = mirror.dot(wi).max(0.0);
            diffuse + Vec3::splat(ks * (exponent + 2.0) / std::f32::consts::TAU * c.powf(exponent))
        }
    }
}

/// The response `b_j(wo)` of all 64 bins (RGB) for the local view direction `wo`
/// (module docs) by a `quadrature × quadrature` rule per bin (at least 1). For a
/// Lambertian material `wo` only needs `wo.z > 0`.
pub fn response(m: &Material, wo: Vec3, quadrature: usize) -> [Vec3; N_LOCAL] {
    let nq = quadrature.max(1);
    let wo = if wo.z > 1e-4 {
        wo
    } else {
        Vec3::new(wo.x, wo.y, 1e-4).normalize()
    };
    let q = nq as f32;
    std::array::from_fn(|j| {
        let mut acc = Vec3::ZERO;
        for b in 0..nq {
            for a in 0..nq {
                let wi = bin_direction(j, (a as f32 + 0.5) / q, (b as f32 + 0.5) / q);
                acc += brdf(m, wo, wi) * wi.z;
            }
        }
        acc / (nq * nq) as f32
    })
}

/// Whether the material's response depends on the view direction (Phong does, Lambert not).
pub fn view_dependent(m: &Material) -> bool {
    !matches!(m.kind, MaterialKind::Diffuse)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bin_direction_maps_back_to_its_bin() {
        for j in 0..N_LOCAL {
            for (su, sv) in [(0.5, 0.5), (0.1, 0.9), (0.97, 0.03)] {
                let w = bin_direction(j, su, sv);
                assert!((w.length() - 1.0).abs() < 1e-5);
                assert_eq!(local_bin(w), Some(j), "bin {j} at ({su}, {sv})");
            }
        }
    }

    /// Cell-centre rule with 64 points per bin on a smooth integrand.
    const TOL_COSINE: f32 = 2e-3;

    #[test]
    fn lambert_response_integrates_the_cosine() {
        // Σ_j b_j Δω_j = albedo/π ∫ cos = albedo.
        let m = Material {
            albedo: Vec3::splat(0.8),
            ..Material::default()
        };
        let b = response(&m, Vec3::Z, RESPONSE_Q);
        let total: f32 = b.iter().map(|v| v.x * BIN_SOLID_ANGLE).sum();
        assert!((total - 0.8).abs() < TOL_COSINE, "{total}");
    }
}
