//! The fast CPU frame: the per-vertex pass and a rasteriser + deferred shading loop built
//! for the bi-scale frame rate, with the same values as the general-purpose path
//! ([`crate::frame::shexp_visibility`] + [`crate::frame::shadowed_lighting`],
//! `prt_render::rasterize` + `prt_render::shade` + [`crate::frame::shade_pixel`]), which
//! stays as the reference the tests compare against bit for bit.
//!
//! - [`vertex_lighting`]: SHEXP `g` and `f = g ⋆ L` per vertex. Receivers run in the order of
//!   [`prt_shexp::receiver_order`] (computed once per mesh: blocks of 8 that are close and
//!   face alike, so a block skips more spheres and HYB's squarings agree across lanes), the
//!   squarings of HYB and the three products `g ⋆ L_c` run on 8 SIMD lanes with the
//!   generated kernels of `prt-sh` (per lane the same arithmetic as the scalar kernels).
//! - [`rasterize`]: `prt_render::rasterize`'s arithmetic (near-plane clipping, edge
//!   functions at pixel centres, top-left rule, perspective-correct barycentrics, strictly
//!   nearer wins, ties keep the lower triangle) without its per-triangle allocations: the
//!   projected triangles are counting-sorted into bands of [`BAND`] rows (index order kept,
//!   so ties resolve alike), each band rasterised in parallel straight into flat `tri` /
//!   `bary` arrays that are reused from frame to frame ([`RasterTarget`]).
//! - [`shade_into`]: per covered pixel one call of a shading closure, bands in parallel,
//!   written into an image that already holds the background.

use glam::{Vec2, Vec3};
use prt_geom::Sphere;
use prt_render::CameraRig;
use prt_scene::{Camera, TriangleMesh};
use prt_sh::{ExpMethod, ShLight, Shexp, n_coeffs};
use rayon::prelude::*;
use wide::{CmpEq, f32x8};

use crate::frame::{Material, VertexLighting, surface_point, texel_of, view_bin};

/// Rows per rasteriser band (the unit of parallel work and of triangle binning).
pub const BAND: u32 = 8;

/// No triangle covers the pixel.
pub const NONE: u32 = u32::MAX;

/// Receivers per parallel task of [`vertex_lighting`] (a multiple of 8).
const TASK: usize = 256;

/// SIMD lanes of the per-vertex kernels.
const LANES: usize = 8;

/// SHEXP visibility and shadowed lighting `f = g ⋆ L` (eq. 4.4) at each receiver, equal to
/// `shadowed_lighting(&shexp.tensor, light, &shexp_visibility(shexp, method, ...))` bit for
/// bit. `order` is a permutation of the receivers ([`prt_shexp::receiver_order`]) or `None`
/// for the input order; it changes only which receivers share a SIMD block.
pub fn vertex_lighting(
    shexp: &Shexp,
    method: ExpMethod,
    light: &ShLight,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    order: Option<&[u32]>,
) -> VertexLighting {
    let nb = shexp.n_bands();
    let nc = n_coeffs(nb);
    let n = positions.len();
    assert_eq!(normals.len(), n, "one normal per receiver");
    if let Some(o) = order {
        assert_eq!(o.len(), n, "the order is a permutation of the receivers");
    }
    let lc: [Vec<f32>; 3] = std::array::from_fn(|c| {
        let mut v = vec![0.0f32; nc];
        let src = light.channel(c);
        let m = src.len().min(nc);
        v[..m].copy_from_slice(&src[..m]);
        v
    });
    let (p_ord, n_ord): (Vec<Vec3>, Vec<Vec3>) = match order {
        Some(o) => o
            .iter()
            .map(|&i| (positions[i as usize], normals[i as usize]))
            .unzip(),
        None => (positions.to_vec(), normals.to_vec()),
    };
    let mut f_ord = vec![0.0f32; n * 3 * nc];
    f_ord
        .par_chunks_mut(TASK * 3 * nc)
        .enumerate()
        .for_each(|(task, out)| {
            let base = task * TASK;
            let mut logs = [0.0f32; LANES * 64];
            let mut g = [0.0f32; LANES * 64];
            for (b, out) in out.chunks_mut(LANES * 3 * nc).enumerate() {
                let s = base + b * LANES;
                let k = out.len() / (3 * nc);
                prt_shexp::frame::accumulate_log_block(
                    shexp,
                    &p_ord[s..s + k],
                    &n_ord[s..s + k],
                    spheres,
                    &mut logs[..k * nc],
                );
                exp_block(shexp, method, &logs[..k * nc], &mut g[..k * nc], k);
                lighting_block(shexp, &lc, &g[..k * nc], out, k);
            }
        });
    let f = match order {
        None => f_ord,
        Some(o) => {
            let mut inv = vec![0u32; n];
            for (r, &v) in o.iter().enumerate() {
                inv[v as usize] = r as u32;
            }
            let mut f = vec![0.0f32; n * 3 * nc];
            f.par_chunks_mut(3 * nc).enumerate().for_each(|(v, dst)| {
                let r = inv[v] as usize;
                dst.copy_from_slice(&f_ord[r * 3 * nc..(r + 1) * 3 * nc]);
            });
            f
        }
    };
    VertexLighting { n_bands: nb, f }
}

/// `exp*` of `k ≤ 8` log vectors (receiver-major, `n²` each) into `g`. HYB up to 6 bands:
/// per lane the scalar OL of the scaled log (as `prt_sh::exp_hyb`), then the squarings on
/// lanes, each lane keeping its value once it has done its own count, then the DC factor;
/// every other method: [`Shexp::exp`] per receiver.
fn exp_block(shexp: &Shexp, method: ExpMethod, logs: &[f32], g: &mut [f32], k: usize) {
    let nb = shexp.n_bands();
    let nc = nb * nb;
    let ExpMethod::Hyb { threshold } = method else {
        for r in 0..k {
            shexp.exp(
                method,
                &logs[r * nc..(r + 1) * nc],
                &mut g[r * nc..(r + 1) * nc],
            );
        }
        return;
    };
    if !(2..=6).contains(&nb) {
        for r in 0..k {
            shexp.exp(
                method,
                &logs[r * nc..(r + 1) * nc],
                &mut g[r * nc..(r + 1) * nc],
            );
        }
        return;
    }
    let sqrt_4pi = (4.0 * std::f64::consts::PI).sqrt() as f32;
    let mut steps = [0u32; LANES];
    let mut dc = [1.0f32; LANES];
    let mut x = [0.0f32; 64];
    for r in 0..k {
        let f = &logs[r * nc..(r + 1) * nc];
        let s = prt_sh::hyb_squarings(prt_sh::exp::norm_without_dc(f), threshold);
        x[..nc].copy_from_slice(f);
        dc[r] = (f[0] / sqrt_4pi).exp();
        x[0] = 0.0;
        let scale = 0.5f32.powi(s as i32);
        for c in &mut x[1..nc] {
            *c *= scale;
        }
        prt_sh::exp_ol(&shexp.ol_table, &x[..nc], &mut g[r * nc..(r + 1) * nc]);
        steps[r] = s;
    }
    let max_steps = steps[..k].iter().copied().max().unwrap_or(0);
    if max_steps > 0 {
        let mut lanes = [f32x8::ZERO; 64];
        let mut t = [0.0f32; LANES];
        for (i, lane) in lanes[..nc].iter_mut().enumerate() {
            for r in 0..k {
                t[r] = g[r * nc + i];
            }
            *lane = f32x8::from(t);
        }
        let mut sq = [f32x8::ZERO; 64];
        for step in 0..max_steps {
            let keep: [f32; LANES] =
                std::array::from_fn(|r| if r < k && step < steps[r] { 1.0 } else { 0.0 });
            let mask = f32x8::from(keep).cmp_eq(f32x8::splat(1.0));
            square_lanes(shexp, nb, &lanes[..nc], &mut sq[..nc]);
            for (a, s) in lanes[..nc].iter_mut().zip(&sq[..nc]) {
                *a = mask.blend(*s, *a);
            }
        }
        for (i, lane) in lanes[..nc].iter().enumerate() {
            let v = lane.to_array();
            for r in 0..k {
                g[r * nc + i] = v[r];
            }
        }
    }
    for r in 0..k {
        for c in &mut g[r * nc..(r + 1) * nc] {
            *c *= dc[r];
        }
    }
}

/// `out = f ⋆ f` on lanes at `nb` bands (2..=6: the generated squaring).
#[inline]
fn square_lanes(shexp: &Shexp, nb: usize, f: &[f32x8], out: &mut [f32x8]) {
    let t = &shexp.tensor;
    match nb {
        2 => t.square_lanes_n::<f32x8, 2>(f, out),
        3 => t.square_lanes_n::<f32x8, 3>(f, out),
        4 => t.square_lanes_n::<f32x8, 4>(f, out),
        5 => t.square_lanes_n::<f32x8, 5>(f, out),
        _ => t.square_lanes_n::<f32x8, 6>(f, out),
    }
}

/// `f_c = g ⋆ L_c` for `k ≤ 8` receivers, written vertex-major (`3 n²` per receiver) into
/// `out`. On lanes (the generated product) for 2..=6 bands, per receiver otherwise.
fn lighting_block(shexp: &Shexp, lc: &[Vec<f32>; 3], g: &[f32], out: &mut [f32], k: usize) {
    let nb = shexp.n_bands();
    let nc = nb * nb;
    let t = &shexp.tensor;
    if !(2..=6).contains(&nb) {
        for r in 0..k {
            for c in 0..3 {
                let o = (r * 3 + c) * nc;
                t.product(&g[r * nc..(r + 1) * nc], &lc[c], &mut out[o..o + nc]);
            }
        }
        return;
    }
    let mut gl = [f32x8::ZERO; 64];
    let mut tmp = [0.0f32; LANES];
    for (i, lane) in gl[..nc].iter_mut().enumerate() {
        for r in 0..k {
            tmp[r] = g[r * nc + i];
        }
        *lane = f32x8::from(tmp);
    }
    let mut ll = [f32x8::ZERO; 64];
    let mut fl = [f32x8::ZERO; 64];
    for c in 0..3 {
        for (a, &v) in ll[..nc].iter_mut().zip(&lc[c]) {
            *a = f32x8::splat(v);
        }
        match nb {
            2 => t.product_lanes_n::<f32x8, 2>(&gl[..nc], &ll[..nc], &mut fl[..nc]),
            3 => t.product_lanes_n::<f32x8, 3>(&gl[..nc], &ll[..nc], &mut fl[..nc]),
            4 => t.product_lanes_n::<f32x8, 4>(&gl[..nc], &ll[..nc], &mut fl[..nc]),
            5 => t.product_lanes_n::<f32x8, 5>(&gl[..nc], &ll[..nc], &mut fl[..nc]),
            _ => t.product_lanes_n::<f32x8, 6>(&gl[..nc], &ll[..nc], &mut fl[..nc]),
        }
        for (i, lane) in fl[..nc].iter().enumerate() {
            let v = lane.to_array();
            for r in 0..k {
                out[(r * 3 + c) * nc + i] = v[r];
            }
        }
    }
}

/// Which triangle covers each pixel and where, reused across frames.
#[derive(Clone, Debug, Default)]
pub struct RasterTarget {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Triangle per pixel (row-major), [`NONE`] where nothing is drawn.
    pub tri: Vec<u32>,
    /// Perspective-correct barycentrics per pixel (meaningful where `tri` is not [`NONE`]).
    pub bary: Vec<[f32; 3]>,
    depth: Vec<f32>,
    tris: Vec<ScreenTri>,
    binned: Vec<u32>,
    band_start: Vec<u32>,
}

/// A clipped triangle ready for scan conversion (as `prt_render`'s).
#[derive(Clone, Copy, Debug)]
struct ScreenTri {
    idx: u32,
    p: [Vec2; 3],
    inv_w: [f32; 3],
    orig: [Vec3; 3],
}

/// Near clipping distance (`prt_render::RasterConfig`'s default).
const NEAR: f32 = 1e-3;

/// Triangles per parallel task of the projection.
const PROJECT_TASK: usize = 2048;

/// Clips a triangle against `z ≥ NEAR` and projects it (at most two triangles), exactly as
/// `prt_render`'s `clip_and_project` does (no back-face culling).
#[inline]
fn project_tri(rig: &CameraRig, v: [Vec3; 3], t_idx: u32, out: &mut Vec<ScreenTri>) {
    if v.iter().all(|p| p.z < NEAR) {
        return;
    }
    let corners = [(v[0], Vec3::X), (v[1], Vec3::Y), (v[2], Vec3::Z)];
    let mut poly = [(Vec3::ZERO, Vec3::ZERO); 4];
    let mut len = 0;
    if v.iter().all(|p| p.z >= NEAR) {
        poly[..3].copy_from_slice(&corners);
        len = 3;
    } else {
        for k in 0..3 {
            let (a, ba) = corners[k];
            let (b, bb) = corners[(k + 1) % 3];
            if a.z >= NEAR {
                poly[len] = (a, ba);
                len += 1;
            }
            if (a.z >= NEAR) != (b.z >= NEAR) {
                let s = (NEAR - a.z) / (b.z - a.z);
                poly[len] = (a.lerp(b, s), ba.lerp(bb, s));
                len += 1;
            }
        }
    }
    for k in 1..len.saturating_sub(1) {
        let c = [poly[0], poly[k], poly[k + 1]];
        let p = c.map(|(q, _)| rig.view_to_image(q));
        let area = (p[1] - p[0]).perp_dot(p[2] - p[0]);
        if area == 0.0 || !area.is_finite() {
            continue;
        }
        out.push(ScreenTri {
            idx: t_idx,
            p,
            inv_w: c.map(|(q, _)| 1.0 / q.z),
            orig: c.map(|(_, b)| b),
        });
    }
}

/// Top-left rule (as `prt_render`).
#[inline]
fn is_top_left(a: Vec2, b: Vec2) -> bool {
    let d = b - a;
    (d.y == 0.0 && d.x > 0.0) || d.y < 0.0
}

/// Rasterises `mesh` seen by `camera` at `width × height` into `target` (one sample at each
/// pixel centre): the same coverage and barycentrics as `prt_render::rasterize` with the
/// default `RasterConfig` (near 1e-3, no culling, no supersampling).
pub fn rasterize(
    mesh: &TriangleMesh,
    camera: &Camera,
    width: u32,
    height: u32,
    target: &mut RasterTarget,
) {
    let (w, h) = (width, height);
    let rig = CameraRig::new(camera, w, h);
    let view: Vec<Vec3> = mesh.positions.par_iter().map(|&p| rig.to_view(p)).collect();
    let chunks: Vec<Vec<ScreenTri>> = mesh
        .triangles
        .par_chunks(PROJECT_TASK)
        .enumerate()
        .map(|(c, tris)| {
            let mut out = Vec::with_capacity(tris.len());
            for (i, t) in tris.iter().enumerate() {
                let v = t.map(|i| view[i as usize]);
                project_tri(&rig, v, (c * PROJECT_TASK + i) as u32, &mut out);
            }
            out
        })
        .collect();
    let tris = &mut target.tris;
    tris.clear();
    for c in chunks {
        tris.extend_from_slice(&c);
    }
    // Counting sort of the triangles into bands, index order kept within each band.
    let n_bands = h.div_ceil(BAND) as usize;
    let band_range = |t: &ScreenTri| -> Option<(usize, usize)> {
        let lo = t.p[0].min(t.p[1]).min(t.p[2]);
        let hi = t.p[0].max(t.p[1]).max(t.p[2]);
        if hi.x < 0.0 || hi.y < 0.0 || lo.x >= w as f32 || lo.y >= h as f32 {
            return None;
        }
        let y0 = (lo.y.max(0.0) as u32 / BAND).min(n_bands as u32 - 1);
        let y1 = (hi.y.min(h as f32 - 1.0).max(0.0) as u32 / BAND).min(n_bands as u32 - 1);
        Some((y0 as usize, y1 as usize))
    };
    let start = &mut target.band_start;
    start.clear();
    start.resize(n_bands + 1, 0);
    for t in tris.iter() {
        if let Some((a, b)) = band_range(t) {
            for s in &mut start[a + 1..=b + 1] {
                *s += 1;
            }
        }
    }
    for i in 0..n_bands {
        start[i + 1] += start[i];
    }
    let binned = &mut target.binned;
    binned.clear();
    binned.resize(start[n_bands] as usize, 0);
    let mut fill: Vec<u32> = start[..n_bands].to_vec();
    for (k, t) in tris.iter().enumerate() {
        if let Some((a, b)) = band_range(t) {
            for f in &mut fill[a..=b] {
                binned[*f as usize] = k as u32;
                *f += 1;
            }
        }
    }
    let n_px = (w * h) as usize;
    target.width = w;
    target.height = h;
    target.tri.clear();
    target.tri.resize(n_px, NONE);
    target.bary.resize(n_px, [0.0; 3]);
    target.depth.resize(n_px, 0.0);
    let row = (w * BAND) as usize;
    let (tris, binned, start) = (&target.tris, &target.binned, &target.band_start);
    target
        .tri
        .par_chunks_mut(row)
        .zip(target.bary.par_chunks_mut(row))
        .zip(target.depth.par_chunks_mut(row))
        .enumerate()
        .for_each(|(band, ((tri, bary), depth))| {
            let y0 = band as u32 * BAND;
            let th = tri.len() as u32 / w;
            let (s, e) = (start[band] as usize, start[band + 1] as usize);
            for &k in &binned[s..e] {
                raster_band(&tris[k as usize], y0, w, th, tri, bary, depth);
            }
        });
}

/// Scan-converts `t` over rows `y0..y0 + th` (full width `w`): `prt_render`'s per-pixel
/// arithmetic.
#[inline]
fn raster_band(
    t: &ScreenTri,
    y0: u32,
    w: u32,
    th: u32,
    tri: &mut [u32],
    bary: &mut [[f32; 3]],
    depth: &mut [f32],
) {
    let (mut p, mut inv_w, mut orig) = (t.p, t.inv_w, t.orig);
    let mut area = (p[1] - p[0]).perp_dot(p[2] - p[0]);
    if area < 0.0 {
        p.swap(1, 2);
        inv_w.swap(1, 2);
        orig.swap(1, 2);
        area = -area;
    }
    let lo = p[0].min(p[1]).min(p[2]);
    let hi = p[0].max(p[1]).max(p[2]);
    let xa = (lo.x - 0.5).ceil().max(0.0) as u32;
    let xb = ((hi.x - 0.5).floor()).min((w - 1) as f32);
    let ya = (lo.y - 0.5).ceil().max(y0 as f32) as u32;
    let yb = ((hi.y - 0.5).floor()).min((y0 + th - 1) as f32);
    if xb < xa as f32 || yb < ya as f32 {
        return;
    }
    let (xb, yb) = (xb as u32, yb as u32);
    let edges = [(1usize, 2usize), (2, 0), (0, 1)];
    let owns = edges.map(|(a, b)| is_top_left(p[a], p[b]));
    let dirs = edges.map(|(a, b)| p[b] - p[a]);
    for y in ya..=yb {
        for x in xa..=xb {
            let s = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
            let mut e = [0.0f32; 3];
            let mut inside = true;
            for (k, &(a, _)) in edges.iter().enumerate() {
                let v = dirs[k].perp_dot(s - p[a]);
                if v < 0.0 || (v == 0.0 && !owns[k]) {
                    inside = false;
                    break;
                }
                e[k] = v;
            }
            if !inside {
                continue;
            }
            let l = e.map(|x| x / area);
            let q = [l[0] * inv_w[0], l[1] * inv_w[1], l[2] * inv_w[2]];
            let sum = q[0] + q[1] + q[2];
            if sum <= 0.0 {
                continue;
            }
            let d = 1.0 / sum;
            let i = ((y - y0) * w + x) as usize;
            if tri[i] != NONE && depth[i] <= d {
                continue;
            }
            let b = (orig[0] * q[0] + orig[1] * q[1] + orig[2] * q[2]) / sum;
            tri[i] = t.idx;
            bary[i] = b.to_array();
            depth[i] = d;
        }
    }
}

/// Shades every covered pixel of `target` into `image` (row-major, `width × height`, holding
/// the background): `image[i] = shader(tri, bary)`; rows of [`BAND`] in parallel.
pub fn shade_into(
    target: &RasterTarget,
    image: &mut [[f32; 3]],
    shader: &(dyn Fn(usize, [f32; 3]) -> [f32; 3] + Sync),
) {
    let row = (target.width * BAND) as usize;
    assert_eq!(image.len(), target.tri.len(), "one image texel per pixel");
    image
        .par_chunks_mut(row)
        .zip(target.tri.par_chunks(row))
        .zip(target.bary.par_chunks(row))
        .for_each(|((img, tri), bary)| {
            for ((px, &t), &b) in img.iter_mut().zip(tri).zip(bary) {
                if t != NONE {
                    *px = shader(t as usize, b);
                }
            }
        });
}

/// Receiver pixels per SIMD packet of [`shade_lobes_into`].
const PACKET: usize = 8;

/// Eq. 4.5 for every covered receiver pixel of `target` (triangles `< n_receiver`, the
/// others shaded by `other`), bit for bit [`crate::frame::shade_pixel`] with
/// [`crate::frame::ShadePath::Lobes`]: per pixel the surface point, interpolated `f`, texel
/// and view bin as there (scalar), then the lobes of 8 pixels at once on SIMD lanes (the
/// generated SH basis of each rotated axis and the band-wise dots, in the scalar order).
/// All materials must have the same lobe count and bands (else [`shade_into`] with
/// `shade_pixel` is the way).
#[allow(clippy::too_many_arguments)]
pub fn shade_lobes_into<'m>(
    target: &RasterTarget,
    image: &mut [[f32; 3]],
    material_of: &(dyn Fn(usize) -> &'m Material + Sync),
    mesh: &TriangleMesh,
    lighting: &VertexLighting,
    eye: Vec3,
    n_receiver: usize,
    other: &(dyn Fn(usize, [f32; 3]) -> [f32; 3] + Sync),
) {
    let row = (target.width * BAND) as usize;
    assert_eq!(image.len(), target.tri.len(), "one image texel per pixel");
    let nb = lighting.n_bands;
    image
        .par_chunks_mut(row)
        .zip(target.tri.par_chunks(row))
        .zip(target.bary.par_chunks(row))
        .for_each(|((img, tri), bary)| {
            let mut packet = [(0usize, 0usize, [0.0f32; 3]); PACKET];
            let mut k = 0;
            for (i, (&t, &b)) in tri.iter().zip(bary).enumerate() {
                if t == NONE {
                    continue;
                }
                if t as usize >= n_receiver {
                    img[i] = other(t as usize, b);
                    continue;
                }
                packet[k] = (i, t as usize, b);
                k += 1;
                if k == PACKET {
                    shade_packet(nb, &packet, img, material_of, mesh, lighting, eye);
                    k = 0;
                }
            }
            if k > 0 {
                shade_packet(nb, &packet[..k], img, material_of, mesh, lighting, eye);
            }
        });
}

/// One packet of up to 8 receiver pixels `(image index, triangle, barycentrics)`.
fn shade_packet<'m>(
    nb: usize,
    packet: &[(usize, usize, [f32; 3])],
    img: &mut [[f32; 3]],
    material_of: &(dyn Fn(usize) -> &'m Material + Sync),
    mesh: &TriangleMesh,
    lighting: &VertexLighting,
    eye: Vec3,
) {
    let nc = nb * nb;
    // Per lane: interpolated f (3 × nc), frame and cell.
    let mut f = [[0.0f32; 3 * 64]; PACKET];
    let mut frames = [glam::Mat3::IDENTITY; PACKET];
    let mut cells = [(0usize, 0usize); PACKET];
    for (lane, &(_, tri, bary)) in packet.iter().enumerate() {
        let m = material_of(tri);
        let sp = surface_point(mesh, tri, bary);
        let vs = mesh.triangles[tri];
        for (v, w) in vs.iter().zip(bary) {
            let src = lighting.vertex(*v as usize);
            for (a, b) in f[lane][..3 * nc].iter_mut().zip(src) {
                *a += w * b;
            }
        }
        let rtt = &m.rtt;
        let texel = texel_of(sp.uv, rtt.res_u, rtt.res_v);
        let wo = (eye - sp.p).normalize_or(sp.world_from_local.z_axis);
        let vi = view_bin(&rtt.view, &sp.world_from_local, wo);
        frames[lane] = sp.world_from_local;
        cells[lane] = (tri, texel * rtt.view.len() + vi);
    }
    let mut fl = [[f32x8::ZERO; 64]; 3];
    let mut t = [0.0f32; PACKET];
    for c in 0..3 {
        for kk in 0..nc {
            for (lane, fv) in f[..packet.len()].iter().enumerate() {
                t[lane] = fv[c * nc + kk];
            }
            fl[c][kk] = f32x8::from(t);
        }
    }
    let nl = material_of(packet[0].1).lobes.n_lobes as usize;
    let mut out = [f32x8::ZERO; 3];
    let mut y = [f32x8::ZERO; 64];
    let (mut ax, mut ay, mut az) = ([0.0f32; PACKET], [0.0f32; PACKET], [1.0f32; PACKET]);
    let mut zh = [[[0.0f32; PACKET]; 3]; 8];
    for i in 0..nl {
        for (lane, &(tri, cell)) in cells[..packet.len()].iter().enumerate() {
            let lobes = &material_of(tri).lobes;
            let a = frames[lane] * Vec3::from(lobes.axes[cell * nl + i]);
            (ax[lane], ay[lane], az[lane]) = (a.x, a.y, a.z);
            let z = &lobes.zh[(cell * nl + i) * nb..(cell * nl + i + 1) * nb];
            for l in 0..nb {
                for c in 0..3 {
                    zh[l][c][lane] = z[l][c];
                }
            }
        }
        prt_sh::eval_basis_lanes(
            nb,
            f32x8::from(ax),
            f32x8::from(ay),
            f32x8::from(az),
            &mut y[..nc],
        );
        for l in 0..nb {
            let (k0, k1) = (l * l, (l + 1) * (l + 1));
            for c in 0..3 {
                let mut s = f32x8::ZERO;
                for k in k0..k1 {
                    s += y[k] * fl[c][k];
                }
                out[c] += f32x8::from(zh[l][c]) * s;
            }
        }
    }
    let o = out.map(|v| v.to_array());
    for (lane, &(px, _, _)) in packet.iter().enumerate() {
        img[px] = [o[0][lane], o[1][lane], o[2][lane]];
    }
}
