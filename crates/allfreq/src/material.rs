//! The BTF material path (eq. 4.8 with a measured-style BTF): per vertex, the 64 values
//! `b(u, v, ω_o, d_j)` of a `prt_biscale::btf::Btf` at the vertex's texel and view bin are
//! its response, dotted with the vertex's 64 local incident radiances.
//!
//! The BTF's light sampling must be the local layout of this crate,
//! `DirSampling::EqualArea { n_theta: 8, n_phi: 8 }` (same bins, same index order, same
//! frame convention `+z` = normal, `φ` from `+x` towards `+y`), which is the default of
//! `prt btf synth`. Its `b_j` is radiance per unit solid angle with the cosine included
//! (`L_o = Σ_j Δω_j b_j L_in(d_j)`), and a row of `M` holds `∫_{bin j} V L dω ≈ Δω_j L_in(d_j)`,
//! so the BTF values are the responses as they are.
//!
//! Texels (ours): the mesh's UVs when it has them, tiled `tiles` times; otherwise a
//! planar projection of the position on the two world axes most perpendicular to the
//! normal (tri-planar selection), `tiles` tiles across the bounding box. The BTF's `+x` is
//! the vertex frame's `x` (`Frame::from_normal`), not a texture tangent: on meshes without
//! tangents the pattern's orientation is arbitrary per vertex, which leaves isotropic
//! patterns (bumps, a Lambertian or Phong micro BRDF) unaffected.

use glam::Vec3;
use prt_biscale::btf::{Btf, DirSampling};
use prt_geom::Frame;
use rayon::prelude::*;

use crate::local::N_LOCAL;
use crate::relight::Responses;

/// The light sampling a BTF must have to be used here.
pub const BTF_LIGHTS: DirSampling = DirSampling::EqualArea {
    n_theta: 8,
    n_phi: 8,
};

/// Refuses a BTF whose light sampling is not [`BTF_LIGHTS`] or whose data is inconsistent.
pub fn check_btf(btf: &Btf) -> Result<(), String> {
    if btf.light != BTF_LIGHTS {
        return Err(format!(
            "the BTF's light sampling is {:?}; the all-frequency transfer needs 8x8 equal-area bins (prt btf synth --lights 8x8)",
            btf.light
        ));
    }
    let want = btf.res_u as usize * btf.res_v as usize * btf.view.len() * btf.light.len();
    if btf.data.len() != want || btf.res_u == 0 || btf.res_v == 0 || btf.view.is_empty() {
        return Err(format!(
            "the BTF has {} values, its shape implies {want}",
            btf.data.len()
        ));
    }
    Ok(())
}

/// The texel index `t_v · res_u + t_u` of every vertex (module docs).
pub fn vertex_texels(
    btf: &Btf,
    positions: &[Vec3],
    normals: &[Vec3],
    uvs: Option<&[glam::Vec2]>,
    tiles: f32,
) -> Vec<u32> {
    let (ru, rv) = (btf.res_u, btf.res_v);
    let texel = |u: f32, v: f32| -> u32 {
        let (u, v) = (u.rem_euclid(1.0), v.rem_euclid(1.0));
        let tu = ((u * ru as f32) as u32).min(ru - 1);
        let tv = ((v * rv as f32) as u32).min(rv - 1);
        tv * ru + tu
    };
    if let Some(uv) = uvs.filter(|uv| uv.len() == positions.len()) {
        return uv.iter().map(|t| texel(t.x * tiles, t.y * tiles)).collect();
    }
    let (lo, hi) = positions.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(a, b), &p| (a.min(p), b.max(p)),
    );
    let scale = tiles / (hi - lo).max_element().max(1e-12);
    positions
        .iter()
        .zip(normals)
        .map(|(&p, &n)| {
            let q = (p - lo) * scale;
            let a = n.abs();
            if a.x >= a.y && a.x >= a.z {
                texel(q.z, q.y)
            } else if a.y >= a.z {
                texel(q.x, q.z)
            } else {
                texel(q.x, q.y)
            }
        })
        .collect()
}

/// Per-vertex responses from `btf` seen from `eye`: the 64 light values at the vertex's
/// texel and the view bin of its local view direction (clamped above the horizon).
pub fn btf_responses(
    btf: &Btf,
    frames: &[[f32; 9]],
    positions: &[Vec3],
    texels: &[u32],
    eye: Vec3,
) -> Result<Responses, String> {
    check_btf(btf)?;
    if texels.len() != frames.len() || positions.len() != frames.len() {
        return Err("frames, positions and texels differ in length".into());
    }
    let n_texels = btf.res_u * btf.res_v;
    if let Some(t) = texels.iter().find(|&&t| t >= n_texels) {
        return Err(format!("texel {t} outside the BTF's {n_texels}"));
    }
    Ok(Responses::PerVertex(
        frames
            .par_iter()
            .zip(positions)
            .zip(texels)
            .map(|((f, &p), &t)| {
                let frame = Frame {
                    x: Vec3::new(f[0], f[1], f[2]),
                    y: Vec3::new(f[3], f[4], f[5]),
                    z: Vec3::new(f[6], f[7], f[8]),
                };
                let mut wo = frame.to_local((eye - p).normalize_or(frame.z));
                if wo.z < 1e-4 {
                    wo = Vec3::new(wo.x, wo.y, 1e-4).normalize();
                }
                let view = btf.view.bin_of(wo.to_array()).unwrap_or(0);
                let lights = btf.lights(t as usize, view);
                std::array::from_fn::<Vec3, N_LOCAL, _>(|j| Vec3::from_array(lights[j]))
            })
            .collect(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat Lambertian BTF (`a cos θ_l / π` at every direction's bin centre) against the
    /// crate's own Lambert response: bin centre vs bin mean of the cosine, which differ by
    /// less than the ring width's curvature term (< 1e-3 for 8 rings).
    #[test]
    fn flat_lambert_btf_matches_the_lambert_response() {
        let view = DirSampling::EqualArea {
            n_theta: 2,
            n_phi: 2,
        };
        let dirs = BTF_LIGHTS.dirs();
        let a = 0.6f32;
        let mut data = Vec::new();
        for _texel in 0..4 {
            for _v in 0..view.len() {
                for d in &dirs {
                    let x = a * d[2] / std::f32::consts::PI;
                    data.push([x, x, x]);
                }
            }
        }
        let btf = Btf {
            res_u: 2,
            res_v: 2,
            view,
            light: BTF_LIGHTS,
            data,
        };
        let frames = [crate::vertex_frame(Vec3::Y)];
        let pos = [Vec3::ZERO];
        let r = btf_responses(&btf, &frames, &pos, &[3], Vec3::new(0.3, 2.0, 0.1)).unwrap();
        let lambert = crate::local::response(
            &prt_scene::Material {
                albedo: Vec3::splat(a),
                ..prt_scene::Material::default()
            },
            Vec3::Z,
            crate::local::RESPONSE_Q,
        );
        let Responses::PerVertex(v) = r else {
            panic!("expected per-vertex responses")
        };
        for j in 0..N_LOCAL {
            assert!(
                (v[0][j].x - lambert[j].x).abs() < 1e-3,
                "bin {j}: {} vs {}",
                v[0][j].x,
                lambert[j].x
            );
        }
        assert!(
            check_btf(&Btf {
                light: DirSampling::Ubo81,
                ..btf.clone()
            })
            .is_err()
        );
    }
}
