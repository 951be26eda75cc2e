//! Per-pixel bi-scale shading (dissertation eqs. 4.3–4.6).
//!
//! Inputs per pixel: the texel and view bin of the RTT, the deformed tangent frame
//! `world_from_local` (columns: tangent, bitangent, normal) and the interpolated per-vertex
//! shadowed lighting `f = g ⋆ L` (eq. 4.4: SHEXP visibility `g` times the source lighting `L`,
//! in world SH), RGB as three channel slices of `n_bands²`.
//!
//! - [`shade_lobes`]: eq. 4.5, `R = Σ_i (y(Q s_i) ⊙ G_i) · f` — the lobes are rotated by
//!   rotating their axes only (the ZH rotation, eq. 4.3).
//! - [`shade_rtt_rotated`]: the exact reference without lobes, `R = B · (Q⁻¹ f)`, one full SH
//!   rotation per pixel (Ivanic–Ruedenberg, `prt_sh::ShRotation`).
//! - [`shade_normal_mapped`]: eq. 4.6, `R = H(n(u_p)) · f`, a Lambertian clamped-cosine ZH
//!   about the normal-mapped normal, scaled by the texel albedo.

use glam::{Mat3, Vec3};

use crate::btf::HeightField;
use crate::lobes::LobeRtt;
use crate::rtt::Rtt;

/// Shadowed lighting of one shading point in world SH, three channels.
pub type RgbSh<'a> = [&'a [f32]; 3];

/// Eq. 4.5 for one pixel: the lobes of `cell` rotated into world by `world_from_local`,
/// dotted with `f`. `scratch` holds at least `n_bands²` floats.
pub fn shade_lobes(
    lobes: &LobeRtt,
    cell: usize,
    world_from_local: &Mat3,
    f: RgbSh<'_>,
    scratch: &mut [f32],
) -> [f32; 3] {
    let nl = lobes.n_lobes as usize;
    let nb = lobes.n_bands as usize;
    let y = &mut scratch[..nb * nb];
    let mut out = [0.0f32; 3];
    for i in 0..nl {
        let axis = *world_from_local * Vec3::from(lobes.axes[cell * nl + i]);
        prt_sh::eval_basis(nb, axis.to_array(), y);
        let zh = &lobes.zh[(cell * nl + i) * nb..(cell * nl + i + 1) * nb];
        for l in 0..nb {
            let (k0, k1) = (l * l, (l + 1) * (l + 1));
            for c in 0..3 {
                let mut s = 0.0f32;
                for k in k0..k1 {
                    s += y[k] * f[c][k];
                }
                out[c] += zh[l][c] * s;
            }
        }
    }
    out
}

/// The exact reference: the full RTT cell rotated into world (equivalently `f` rotated into
/// the local frame) and dotted.
pub fn shade_rtt_rotated(
    rtt: &Rtt,
    texel: usize,
    view_idx: usize,
    world_from_local: &Mat3,
    f: RgbSh<'_>,
) -> [f32; 3] {
    let nb = rtt.n_bands as usize;
    // A mirrored tangent frame (det −1, tangent w < 0) is a rotation after flipping the
    // bitangent: M = M'·S with S = diag(1, −1, 1). Then local f = S(M'ᵀ f), and S (y → −y,
    // so φ → −φ) negates the real SH coefficients with m < 0.
    let mirrored = world_from_local.determinant() < 0.0;
    let proper = if mirrored {
        Mat3::from_cols(
            world_from_local.x_axis,
            -world_from_local.y_axis,
            world_from_local.z_axis,
        )
    } else {
        *world_from_local
    };
    let local_from_world = proper.transpose();
    let cols = local_from_world.to_cols_array_2d();
    // ShRotation takes a row-major matrix r with r[i][j] = row i, column j.
    let r = [
        [cols[0][0], cols[1][0], cols[2][0]],
        [cols[0][1], cols[1][1], cols[2][1]],
        [cols[0][2], cols[1][2], cols[2][2]],
    ];
    let rot = prt_sh::ShRotation::from_matrix_f32(nb, r);
    let b = rtt.cell(texel, view_idx);
    let mut local = vec![0.0f32; nb * nb];
    let mut out = [0.0f32; 3];
    for c in 0..3 {
        rot.apply(&f[c][..nb * nb], &mut local);
        if mirrored {
            for l in 1..nb {
                for x in &mut local[l * l..l * l + l] {
                    *x = -*x;
                }
            }
        }
        out[c] = b.iter().zip(&local).map(|(bk, fk)| bk[c] * fk).sum();
    }
    out
}

/// Per-texel albedo and mean normal of a height field, for the normal-mapped path.
#[derive(Clone, Debug, PartialEq)]
pub struct NormalMap {
    /// Texels per side.
    pub res: u32,
    /// Unit local normals, `t_v * res + t_u`.
    pub normals: Vec<[f32; 3]>,
    /// Mean albedo per texel.
    pub albedo: Vec<[f32; 3]>,
}

/// Averages facet normals and albedos of `hf` over each of `res × res` texels (4 × 4 samples).
pub fn normal_map(hf: &HeightField, res: u32) -> NormalMap {
    let mut normals = Vec::with_capacity((res * res) as usize);
    let mut albedo = Vec::with_capacity((res * res) as usize);
    let k = 4;
    for tv in 0..res {
        for tu in 0..res {
            let mut n = Vec3::ZERO;
            let mut a = Vec3::ZERO;
            for sy in 0..k {
                for sx in 0..k {
                    let x = (tu as f32 + (sx as f32 + 0.5) / k as f32) / res as f32;
                    let y = (tv as f32 + (sy as f32 + 0.5) / k as f32) / res as f32;
                    let hit = hf.trace_down(x, y, hf.h_max + 1.0, Vec3::Z);
                    n += hit.n;
                    a += Vec3::from(hit.albedo);
                }
            }
            normals.push(n.normalize_or(Vec3::Z).to_array());
            albedo.push((a / (k * k) as f32).to_array());
        }
    }
    NormalMap {
        res,
        normals,
        albedo,
    }
}

/// Eq. 4.6: `albedo/π · clamped-cosine ZH about n_world`, dotted with `f`.
/// `cosine_zh` is `prt_sh::clamped_cosine_zh(n_bands)` as f32.
pub fn shade_normal_mapped(
    albedo: [f32; 3],
    n_world: Vec3,
    cosine_zh: &[f32],
    f: RgbSh<'_>,
    scratch: &mut [f32],
) -> [f32; 3] {
    let nb = cosine_zh.len();
    let h = &mut scratch[..nb * nb];
    prt_sh::rotate_zonal(cosine_zh, n_world.to_array(), h);
    let mut out = [0.0f32; 3];
    for c in 0..3 {
        let s: f32 = h.iter().zip(f[c]).map(|(a, b)| a * b).sum();
        out[c] = albedo[c] / std::f32::consts::PI * s;
    }
    out
}
