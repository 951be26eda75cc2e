//! The bi-scale frame: per-vertex shadowed lighting and per-pixel shading of a deforming,
//! textured mesh (dissertation §4.2.3, eqs. 4.4–4.6), plus the ray-traced references the
//! error table is measured against.
//!
//! Per vertex (eq. 4.4): the SHEXP visibility `g` of the blocker spheres
//! ([`shexp_visibility`]: the SIMD log accumulation of `prt-shexp` and one exponentiation),
//! then `f = g ⋆ L` per colour channel ([`shadowed_lighting`], the SH triple product).
//! [`raytraced_visibility`] is the same `g` projected from ray casting against the true
//! geometry (the macro-visibility reference).
//!
//! Per pixel ([`shade_pixel`]): the triangle's interpolated position, normal, tangent
//! (Gram–Schmidt, handedness from the vertex tangent's `w`) and tiled UV give the deformed
//! frame `Q = [t, b, n]`, the texel (nearest, wrapped: the texture is periodic, so tile
//! borders join like any two neighbouring texels) and the view bin (the bin of the local
//! view direction); `f` is interpolated with the barycentrics; then one of
//! [`ShadePath`]: the lobes rotated by `Q` (eq. 4.5), the full RTT with an exact SH rotation
//! (the no-lobe reference), or the normal-mapped Lambertian BRDF (eq. 4.6).
//!
//! [`reference_pixel`] skips SH altogether: the BTF's own light bins, each integrated by
//! `sub × sub` stratified directions against the environment map with ray-cast visibility
//! (`L_o = Σ_j b_j ∫_{bin j} L(ω) V(ω) dω`).

use glam::{Mat3, Vec2, Vec3};
use prt_accel::Occluder;
use prt_geom::{Ray, Sphere};
use prt_scene::{EnvironmentMap, TriangleMesh};
use prt_sh::{ExpMethod, ShLight, Shexp, TripleProduct, n_coeffs};
use rayon::prelude::*;

use crate::btf::{Btf, DirSampling};
use crate::lobes::LobeRtt;
use crate::rtt::Rtt;
use crate::shade::{NormalMap, shade_lobes, shade_normal_mapped, shade_rtt_rotated};

/// Largest SH band count of a frame (SHEXP's tables go to 8).
pub const MAX_FRAME_BANDS: usize = 8;

/// How pixels are shaded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ShadePath {
    /// Eq. 4.5: ZH lobes rotated by the deformed frame (the SHEXP + LDPRT path).
    Lobes,
    /// The full RTT cell with an exact SH rotation per pixel (no lobes; the reference for
    /// the lobe-fitting error).
    RttRotation,
    /// Eq. 4.6: a Lambertian BRDF about a normal-mapped normal (the cheaper path).
    NormalMap,
}

impl ShadePath {
    /// All paths, in table order.
    pub const ALL: [ShadePath; 3] = [
        ShadePath::Lobes,
        ShadePath::RttRotation,
        ShadePath::NormalMap,
    ];

    /// Short name (`rtt-lobes`, `rtt-rotation`, `normal-map`).
    pub fn name(self) -> &'static str {
        match self {
            ShadePath::Lobes => "rtt-lobes",
            ShadePath::RttRotation => "rtt-rotation",
            ShadePath::NormalMap => "normal-map",
        }
    }
}

/// A bi-scale material: the RTT, its lobes and the normal map of the cheaper path.
#[derive(Clone, Debug)]
pub struct Material {
    /// The full RTT.
    pub rtt: Rtt,
    /// Its ZH lobes (same texels, views and bands).
    pub lobes: LobeRtt,
    /// Normal and albedo per texel (eq. 4.6), from [`normal_map_from_rtt`].
    pub normal_map: NormalMap,
    /// `prt_sh::clamped_cosine_zh(n_bands)` as f32.
    pub cosine_zh: Vec<f32>,
}

impl Material {
    /// Checks that `rtt` and `lobes` describe the same texture and builds the normal map.
    pub fn new(rtt: Rtt, lobes: LobeRtt) -> Result<Material, String> {
        if (rtt.res_u, rtt.res_v, rtt.n_bands, rtt.view)
            != (lobes.res_u, lobes.res_v, lobes.n_bands, lobes.view)
        {
            return Err(format!(
                "the lobes ({}x{} texels, {} bands, views {}) do not match the rtt ({}x{}, {} bands, views {})",
                lobes.res_u,
                lobes.res_v,
                lobes.n_bands,
                lobes.view.label(),
                rtt.res_u,
                rtt.res_v,
                rtt.n_bands,
                rtt.view.label()
            ));
        }
        let nb = rtt.n_bands as usize;
        if !(2..=MAX_FRAME_BANDS).contains(&nb) {
            return Err(format!(
                "the rtt has {nb} bands; frames need 2..={MAX_FRAME_BANDS}"
            ));
        }
        let normal_map = normal_map_from_rtt(&rtt);
        let cosine_zh = prt_sh::clamped_cosine_zh(nb)
            .iter()
            .map(|&x| x as f32)
            .collect();
        Ok(Material {
            rtt,
            lobes,
            normal_map,
            cosine_zh,
        })
    }

    /// SH bands of the material (and of the frame's lighting).
    pub fn n_bands(&self) -> usize {
        self.rtt.n_bands as usize
    }

    /// Eq. 4.6 written as eq. 4.5: one ZH lobe per cell, its axis the texel's normal-map
    /// normal and its coefficients `albedo/π · √(4π/(2l+1)) · ẑ_l` (`ẑ` the clamped
    /// cosine), the same in every view bin. Shading these lobes by the lobe kernel is the
    /// normal-map path (up to rounding, and as long as the deformed frame is orthonormal:
    /// the normal-map kernel renormalises the rotated normal, the lobe kernel does not).
    /// This is how the GPU runs the normal-map path with the lobe shader.
    pub fn normal_map_lobes(&self) -> LobeRtt {
        let nb = self.n_bands();
        let nv = self.rtt.view.len();
        let nm = &self.normal_map;
        let scale: Vec<f32> = (0..nb)
            .map(|l| {
                (4.0 * std::f32::consts::PI / (2 * l + 1) as f32).sqrt() * self.cosine_zh[l]
                    / std::f32::consts::PI
            })
            .collect();
        let n_cells = nm.normals.len() * nv;
        let mut axes = Vec::with_capacity(n_cells);
        let mut zh = Vec::with_capacity(n_cells * nb);
        for (n, a) in nm.normals.iter().zip(&nm.albedo) {
            for _ in 0..nv {
                axes.push(*n);
                zh.extend(scale.iter().map(|&k| a.map(|c| c * k)));
            }
        }
        LobeRtt {
            res_u: self.rtt.res_u,
            res_v: self.rtt.res_v,
            view: self.rtt.view,
            n_bands: nb as u32,
            n_lobes: 1,
            axes,
            zh,
            error: vec![0.0; n_cells],
        }
    }
}

/// The normal map of eq. 4.6 from an RTT: per texel, in the view bin nearest head-on, the
/// normal is the direction of the cell's band-1 vector (the axis of the best band-1 lobe,
/// summed over channels) and the albedo is what a Lambertian `a·max(0, n·ω)/π` with that
/// DC gives: `a = 2√π · B₀₀` (the clamped cosine's DC is `√π/2`).
pub fn normal_map_from_rtt(rtt: &Rtt) -> NormalMap {
    let views = rtt.view.dirs();
    let head_on = (0..views.len())
        .max_by(|&a, &b| views[a][2].total_cmp(&views[b][2]))
        .unwrap_or(0);
    let n_texels = (rtt.res_u * rtt.res_v) as usize;
    let two_sqrt_pi = 2.0 * std::f32::consts::PI.sqrt();
    let mut normals = Vec::with_capacity(n_texels);
    let mut albedo = Vec::with_capacity(n_texels);
    for texel in 0..n_texels {
        let b = rtt.cell(texel, head_on);
        let s = |k: usize| b[k][0] + b[k][1] + b[k][2];
        // Band 1 is √(3/4π)·(y, z, x) at indices 1, 2, 3.
        let n = if b.len() >= 4 {
            Vec3::new(s(3), s(1), s(2))
                .try_normalize()
                .unwrap_or(Vec3::Z)
        } else {
            Vec3::Z
        };
        let n = if n.z < 0.05 {
            (n + Vec3::Z * (0.05 - n.z)).normalize()
        } else {
            n
        };
        normals.push(n.to_array());
        albedo.push(b[0].map(|x| (x * two_sqrt_pi).max(0.0)));
    }
    NormalMap {
        res: rtt.res_u,
        normals,
        albedo,
    }
}

/// Per-vertex shadowed lighting `f = g ⋆ L` in world SH: index `(v * 3 + c) * n² + k`.
#[derive(Clone, Debug, PartialEq)]
pub struct VertexLighting {
    /// SH bands.
    pub n_bands: usize,
    /// Coefficients, vertex-major, then channel, then SH index.
    pub f: Vec<f32>,
}

impl VertexLighting {
    /// The three channel vectors of vertex `v`.
    pub fn vertex(&self, v: usize) -> &[f32] {
        let s = 3 * n_coeffs(self.n_bands);
        &self.f[v * s..(v + 1) * s]
    }
}

/// Receivers per parallel task of the per-vertex passes.
const TASK: usize = 256;

/// SHEXP visibility `g` (`n²` per vertex) of `spheres` at each receiver: the log sum of the
/// culled, shrunk caps ([`prt_shexp::frame::accumulate_log_block`], SIMD over 8 receivers)
/// and one exponentiation by `method`.
pub fn shexp_visibility(
    shexp: &Shexp,
    method: ExpMethod,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
) -> Vec<f32> {
    let nc = n_coeffs(shexp.n_bands());
    let mut g = vec![0.0f32; positions.len() * nc];
    g.par_chunks_mut(TASK * nc)
        .enumerate()
        .for_each(|(task, out)| {
            let base = task * TASK;
            let mut logs = vec![0.0f32; prt_shexp::frame::LANES * nc];
            for (b, out) in out.chunks_mut(prt_shexp::frame::LANES * nc).enumerate() {
                let s = base + b * prt_shexp::frame::LANES;
                let k = out.len() / nc;
                prt_shexp::frame::accumulate_log_block(
                    shexp,
                    &positions[s..s + k],
                    &normals[s..s + k],
                    spheres,
                    &mut logs[..k * nc],
                );
                for (r, g) in out.chunks_mut(nc).enumerate() {
                    shexp.exp(method, &logs[r * nc..(r + 1) * nc], g);
                }
            }
        });
    g
}

/// `n_samples` directions over the sphere (a Fibonacci spiral), equal weights `4π/n`.
pub fn sphere_directions(n_samples: usize) -> Vec<Vec3> {
    let n = n_samples.max(1);
    let ga = std::f32::consts::PI * (3.0 - 5.0f32.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f32 + 1.0) / n as f32;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = ga * i as f32;
            Vec3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect()
}

/// The ray-cast SH visibility at each vertex, in SHEXP's convention (directions below the
/// tangent plane count as visible, since SHEXP culls blockers there): `g_k = (4π/S) Σ_s
/// V(ω_s) y_k(ω_s)` over `n_samples` spiral directions, rays from `p + offset·n`.
pub fn raytraced_visibility(
    n_bands: usize,
    positions: &[Vec3],
    normals: &[Vec3],
    occluder: &dyn Occluder,
    offset: f32,
    n_samples: usize,
) -> Vec<f32> {
    let nc = n_coeffs(n_bands);
    let dirs = sphere_directions(n_samples);
    let w = 4.0 * std::f64::consts::PI / dirs.len() as f64;
    let mut basis = vec![0.0f32; dirs.len() * nc];
    for (d, y) in dirs.iter().zip(basis.chunks_mut(nc)) {
        prt_sh::eval_basis(n_bands, d.to_array(), y);
    }
    let mut g = vec![0.0f32; positions.len() * nc];
    g.par_chunks_mut(nc).enumerate().for_each(|(v, g)| {
        let (p, n) = (positions[v], normals[v]);
        let o = p + n * offset;
        let mut acc = [0.0f64; 64];
        for (d, y) in dirs.iter().zip(basis.chunks(nc)) {
            if d.dot(n) > 0.0 && occluder.occluded(&Ray::new(o, *d), f32::INFINITY) {
                continue;
            }
            for k in 0..nc {
                acc[k] += y[k] as f64;
            }
        }
        for k in 0..nc {
            g[k] = (acc[k] * w) as f32;
        }
    });
    g
}

/// `f = g ⋆ L` per vertex and channel (eq. 4.4), `g` with `n²` coefficients per vertex.
pub fn shadowed_lighting(tensor: &TripleProduct, light: &ShLight, g: &[f32]) -> VertexLighting {
    let nb = tensor.n_bands();
    let nc = n_coeffs(nb);
    let lc: [Vec<f32>; 3] = std::array::from_fn(|c| {
        let mut v = vec![0.0f32; nc];
        let src = light.channel(c);
        let m = src.len().min(nc);
        v[..m].copy_from_slice(&src[..m]);
        v
    });
    let mut f = vec![0.0f32; g.len() * 3];
    f.par_chunks_mut(3 * nc)
        .zip(g.par_chunks(nc))
        .for_each(|(f, g)| {
            for c in 0..3 {
                tensor.product(g, &lc[c], &mut f[c * nc..(c + 1) * nc]);
            }
        });
    VertexLighting { n_bands: nb, f }
}

/// The surface at one pixel: position, deformed frame and texture coordinate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// World position.
    pub p: Vec3,
    /// Columns: tangent (u), bitangent (v), normal.
    pub world_from_local: Mat3,
    /// Tiled texture coordinate.
    pub uv: Vec2,
}

/// Interpolates `mesh` (which must have UVs and tangents) at barycentrics `bary` of
/// triangle `tri`.
#[inline]
pub fn surface_point(mesh: &TriangleMesh, tri: usize, bary: [f32; 3]) -> SurfacePoint {
    let vs = mesh.triangles[tri].map(|v| v as usize);
    let lerp3 = |d: &[Vec3]| d[vs[0]] * bary[0] + d[vs[1]] * bary[1] + d[vs[2]] * bary[2];
    let p = lerp3(&mesh.positions);
    let n = lerp3(&mesh.normals).normalize_or(Vec3::Z);
    let (t, w, uv) = match (&mesh.tangents, &mesh.uvs) {
        (Some(tg), Some(uvs)) => {
            let t = tg[vs[0]].truncate() * bary[0]
                + tg[vs[1]].truncate() * bary[1]
                + tg[vs[2]].truncate() * bary[2];
            let uv = uvs[vs[0]] * bary[0] + uvs[vs[1]] * bary[1] + uvs[vs[2]] * bary[2];
            (t, tg[vs[0]].w, uv)
        }
        _ => (n.any_orthonormal_vector(), 1.0, Vec2::ZERO),
    };
    let t = (t - n * n.dot(t))
        .try_normalize()
        .unwrap_or_else(|| n.any_orthonormal_vector());
    let b = n.cross(t) * if w < 0.0 { -1.0 } else { 1.0 };
    SurfacePoint {
        p,
        world_from_local: Mat3::from_cols(t, b, n),
        uv,
    }
}

/// The texel of a tiled UV (nearest, wrapped), index `t_v * res_u + t_u`.
#[inline]
pub fn texel_of(uv: Vec2, res_u: u32, res_v: u32) -> usize {
    let wrap = |x: f32, r: u32| {
        let f = x - x.floor();
        ((f * r as f32) as u32).min(r - 1)
    };
    (wrap(uv.y, res_v) * res_u + wrap(uv.x, res_u)) as usize
}

/// The view bin of world direction `wo` (towards the eye) in the frame; views below the
/// local horizon are clamped to just above it.
#[inline]
pub fn view_bin(view: &DirSampling, world_from_local: &Mat3, wo: Vec3) -> usize {
    let mut l = world_from_local.transpose() * wo;
    if l.z < 1e-3 {
        l.z = 1e-3;
    }
    view.bin_of(l.normalize_or(Vec3::Z).to_array()).unwrap_or(0)
}

/// Shades one pixel of `mesh` (UVs and tangents) at barycentrics `bary` of `tri`, seen from
/// `eye`, by `path`, with per-vertex lighting `lighting`.
pub fn shade_pixel(
    material: &Material,
    path: ShadePath,
    mesh: &TriangleMesh,
    lighting: &VertexLighting,
    tri: usize,
    bary: [f32; 3],
    eye: Vec3,
) -> [f32; 3] {
    let sp = surface_point(mesh, tri, bary);
    let nb = lighting.n_bands;
    let nc = n_coeffs(nb);
    // Interpolated f, three channels of nc.
    let mut f = [0.0f32; 3 * 64];
    let vs = mesh.triangles[tri];
    for (v, w) in vs.iter().zip(bary) {
        let src = lighting.vertex(*v as usize);
        for (a, b) in f[..3 * nc].iter_mut().zip(src) {
            *a += w * b;
        }
    }
    let fc: [&[f32]; 3] = [&f[..nc], &f[nc..2 * nc], &f[2 * nc..3 * nc]];
    let rtt = &material.rtt;
    let texel = texel_of(sp.uv, rtt.res_u, rtt.res_v);
    let mut scratch = [0.0f32; 64];
    match path {
        ShadePath::Lobes => {
            let wo = (eye - sp.p).normalize_or(sp.world_from_local.z_axis);
            let vi = view_bin(&rtt.view, &sp.world_from_local, wo);
            let cell = texel * rtt.view.len() + vi;
            shade_lobes(
                &material.lobes,
                cell,
                &sp.world_from_local,
                fc,
                &mut scratch,
            )
        }
        ShadePath::RttRotation => {
            let wo = (eye - sp.p).normalize_or(sp.world_from_local.z_axis);
            let vi = view_bin(&rtt.view, &sp.world_from_local, wo);
            shade_rtt_rotated(rtt, texel, vi, &sp.world_from_local, fc)
        }
        ShadePath::NormalMap => {
            let nm = &material.normal_map;
            let n_world = sp.world_from_local * Vec3::from(nm.normals[texel]);
            shade_normal_mapped(
                nm.albedo[texel],
                n_world.normalize_or(sp.world_from_local.z_axis),
                &material.cosine_zh,
                fc,
                &mut scratch,
            )
        }
    }
}

/// The BTF-direct reference of one pixel: `L_o = Σ_j b_j · Σ_{s ∈ bin j} (w_j / sub²)
/// L(ω_s) V(ω_s)` over the BTF's light bins (EqualArea: `sub × sub` stratified directions per
/// bin; Ubo81: the bin direction), `L` the environment map (bilinear), `V` ray cast against
/// `occluder` from `p + offset·n`.
#[allow(clippy::too_many_arguments)]
pub fn reference_pixel(
    btf: &Btf,
    mesh: &TriangleMesh,
    tri: usize,
    bary: [f32; 3],
    eye: Vec3,
    env: &EnvironmentMap,
    occluder: &dyn Occluder,
    offset: f32,
    sub: u32,
) -> [f32; 3] {
    let sp = surface_point(mesh, tri, bary);
    let m = sp.world_from_local;
    let texel = texel_of(sp.uv, btf.res_u, btf.res_v);
    let wo = (eye - sp.p).normalize_or(m.z_axis);
    let vi = view_bin(&btf.view, &m, wo);
    let b = btf.lights(texel, vi);
    let o = sp.p + m.z_axis * offset;
    let weights = btf.light.weights();
    let mut out = [0.0f64; 3];
    let mut add = |j: usize, local: Vec3, w: f32| {
        let d = (m * local).normalize_or(m.z_axis);
        if occluder.occluded(&Ray::new(o, d), f32::INFINITY) {
            return;
        }
        let l = prt_envmap::sample_bilinear(env, d);
        for c in 0..3 {
            out[c] += (w * b[j][c] * l[c]) as f64;
        }
    };
    match btf.light {
        DirSampling::EqualArea { n_theta, n_phi } => {
            let sub = sub.max(1);
            let w = weights[0] / (sub * sub) as f32;
            for it in 0..n_theta {
                for ip in 0..n_phi {
                    let j = (it * n_phi + ip) as usize;
                    for a in 0..sub {
                        for c in 0..sub {
                            let z =
                                1.0 - (it as f32 + (a as f32 + 0.5) / sub as f32) / n_theta as f32;
                            let phi = std::f32::consts::TAU
                                * (ip as f32 + (c as f32 + 0.5) / sub as f32)
                                / n_phi as f32;
                            let r = (1.0 - z * z).max(0.0).sqrt();
                            add(j, Vec3::new(r * phi.cos(), r * phi.sin(), z), w);
                        }
                    }
                }
            }
        }
        DirSampling::Ubo81 => {
            for (j, d) in btf.light.dirs().iter().enumerate() {
                add(j, Vec3::from(*d), weights[j]);
            }
        }
    }
    out.map(|x| x as f32)
}

/// The environment as a deterministic quadrature for [`reference_pixel_quadrature`]: the
/// map box-filtered onto `width × width/2` lat-long cells (each source pixel's radiance
/// times its exact solid angle added to the cell holding its centre, so the power of every
/// light is kept however small it is), one `(direction, power)` per cell with non-zero power,
/// the direction the cell's centre.
pub fn env_quadrature(env: &EnvironmentMap, width: u32) -> Vec<(Vec3, [f32; 3])> {
    use std::f64::consts::PI;
    let w = width.clamp(2, env.width.max(2));
    let h = (w / 2).max(1);
    let mut power = vec![[0.0f64; 3]; (w * h) as usize];
    for j in 0..env.height {
        let (t0, t1) = (
            PI * j as f64 / env.height as f64,
            PI * (j + 1) as f64 / env.height as f64,
        );
        let omega = 2.0 * PI / env.width as f64 * (t0.cos() - t1.cos());
        let tj = ((j as u64 * h as u64) / env.height as u64) as u32;
        for i in 0..env.width {
            let ti = ((i as u64 * w as u64) / env.width as u64) as u32;
            let l = env.texels[(j * env.width + i) as usize];
            let p = &mut power[(tj * w + ti) as usize];
            for c in 0..3 {
                p[c] += l[c].max(0.0) as f64 * omega;
            }
        }
    }
    let mut out = Vec::new();
    for tj in 0..h {
        let theta = PI * (tj as f64 + 0.5) / h as f64;
        for ti in 0..w {
            let p = power[(tj * w + ti) as usize];
            if p.iter().all(|&x| x <= 0.0) {
                continue;
            }
            let u = (ti as f64 + 0.5) / w as f64;
            let phi = (0.5 - u) * 2.0 * PI;
            let d = Vec3::new(
                (theta.sin() * phi.sin()) as f32,
                theta.cos() as f32,
                (theta.sin() * phi.cos()) as f32,
            );
            out.push((d, p.map(|x| x as f32)));
        }
    }
    out
}

/// The BTF-direct reference of one pixel against a quadrature of the environment
/// ([`env_quadrature`]): `L_o = Σ_q b_{j(q)} P_q V(ω_q)` over the quadrature directions above
/// the local horizon, `j(q)` the BTF light bin of `ω_q` in the pixel's frame, `P_q` the
/// cell's power (radiance × solid angle), `V` ray cast against `occluder` from
/// `p + offset·n`. Unlike [`reference_pixel`] no small bright light falls between samples.
#[allow(clippy::too_many_arguments)]
pub fn reference_pixel_quadrature(
    btf: &Btf,
    mesh: &TriangleMesh,
    tri: usize,
    bary: [f32; 3],
    eye: Vec3,
    quadrature: &[(Vec3, [f32; 3])],
    occluder: &dyn Occluder,
    offset: f32,
) -> [f32; 3] {
    let sp = surface_point(mesh, tri, bary);
    let m = sp.world_from_local;
    let texel = texel_of(sp.uv, btf.res_u, btf.res_v);
    let wo = (eye - sp.p).normalize_or(m.z_axis);
    let vi = view_bin(&btf.view, &m, wo);
    let b = btf.lights(texel, vi);
    let o = sp.p + m.z_axis * offset;
    let local_from_world = m.transpose();
    let mut out = [0.0f64; 3];
    for (d, p) in quadrature {
        let l = local_from_world * *d;
        if l.z <= 0.0 {
            continue;
        }
        let Some(j) = btf.light.bin_of(l.to_array()) else {
            continue;
        };
        if occluder.occluded(&Ray::new(o, *d), f32::INFINITY) {
            continue;
        }
        for c in 0..3 {
            out[c] += (b[j][c] * p[c]) as f64;
        }
    }
    out.map(|x| x as f32)
}
