//! A z-buffer triangle rasterizer with perspective-correct interpolation and a per-pixel
//! shading hook: how every method of the toolkit is shown on a machine without a GPU.
//!
//! Pipeline: project vertices with [`CameraRig`] (the path tracer's camera, so images
//! align), clip triangles against the near plane in view space (Sutherland–Hodgman,
//! carrying barycentrics of the original triangle), bin them into 16×16 tiles, rasterize
//! each tile in parallel with edge functions at pixel centres and the top-left fill rule,
//! keep the nearest fragment per pixel (strictly nearer wins, so ties keep the lower
//! triangle index), then call the shading hook once per covered pixel (deferred shading).
//! Deterministic at any thread count.

use glam::{Vec2, Vec3};
use prt_scene::{Camera, EnvironmentMap, RgbImage, TriangleMesh};
use rayon::prelude::*;

use crate::camera::CameraRig;

/// Parameters of [`rasterize`] and [`shade`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RasterConfig {
    /// Output width in pixels.
    pub width: u32,
    /// Output height in pixels.
    pub height: u32,
    /// The camera.
    pub camera: Camera,
    /// Near clipping distance along the view direction (world units).
    pub near: f32,
    /// Drop triangles whose winding is clockwise on screen (seen from the back).
    pub cull_backfaces: bool,
    /// Samples per pixel axis: the image is rendered `supersample` times larger and
    /// box-filtered down (1 = one sample at each pixel centre).
    pub supersample: u32,
}

impl Default for RasterConfig {
    fn default() -> Self {
        Self {
            width: 256,
            height: 256,
            camera: Camera::default(),
            near: 1e-3,
            cull_backfaces: false,
            supersample: 1,
        }
    }
}

/// The nearest surface seen through one pixel sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coverage {
    /// Triangle index into `mesh.triangles`.
    pub triangle_idx: u32,
    /// Perspective-correct barycentrics of the triangle's three vertices.
    pub bary: [f32; 3],
    /// View-space depth along the view direction.
    pub depth: f32,
}

/// Visibility of every pixel sample.
#[derive(Clone, Debug, PartialEq)]
pub struct GBuffer {
    /// Width in samples.
    pub width: u32,
    /// Height in samples.
    pub height: u32,
    /// Row-major, `None` where no triangle covers the sample.
    pub samples: Vec<Option<Coverage>>,
}

/// What the shading hook receives for a covered pixel sample.
#[derive(Clone, Copy, Debug)]
pub struct Fragment {
    /// Sample position in the (super-sampled) image, integer pixel.
    pub pixel: [u32; 2],
    /// Triangle index.
    pub triangle_idx: u32,
    /// The triangle's vertex indices.
    pub vertices: [u32; 3],
    /// Perspective-correct barycentrics (sum to 1).
    pub bary: [f32; 3],
    /// Interpolated world position.
    pub position: Vec3,
    /// Interpolated unit shading normal (not flipped towards the viewer).
    pub normal: Vec3,
    /// Interpolated per-vertex colour (zero without vertex colours).
    pub color: Vec3,
    /// Unit direction from the surface to the eye.
    pub view_dir: Vec3,
    /// View-space depth.
    pub depth: f32,
}

impl Fragment {
    /// Perspective-correct interpolation of any per-vertex quantity.
    #[inline]
    pub fn interpolate<T>(&self, data: &[T]) -> T
    where
        T: Copy + std::ops::Mul<f32, Output = T> + std::ops::Add<Output = T>,
    {
        let [a, b, c] = self.vertices.map(|v| data[v as usize]);
        a * self.bary[0] + b * self.bary[1] + c * self.bary[2]
    }
}

/// What uncovered pixels show.
#[derive(Clone, Copy, Debug)]
pub enum Background<'a> {
    /// A constant colour.
    Constant([f32; 3]),
    /// The environment seen through the camera ray of the pixel centre (bilinear lookup).
    Environment(&'a EnvironmentMap),
}

const TILE: u32 = 16;

/// A clipped triangle ready for scan conversion.
#[derive(Clone, Copy)]
struct ScreenTri {
    idx: u32,
    /// Image positions.
    p: [Vec2; 3],
    /// `1 / depth` at each corner.
    inv_w: [f32; 3],
    /// Barycentrics of each corner with respect to the original triangle.
    orig: [Vec3; 3],
}

fn clip_and_project(rig: &CameraRig, mesh: &TriangleMesh, near: f32, cull: bool) -> Vec<ScreenTri> {
    let view: Vec<Vec3> = mesh.positions.par_iter().map(|&p| rig.to_view(p)).collect();
    let per_tri: Vec<Vec<ScreenTri>> = mesh
        .triangles
        .par_iter()
        .enumerate()
        .map(|(t_idx, t)| {
            let v = t.map(|i| view[i as usize]);
            if v.iter().all(|p| p.z < near) {
                return Vec::new();
            }
            // Polygon of (view point, barycentric) clipped to z ≥ near.
            let corners = [(v[0], Vec3::X), (v[1], Vec3::Y), (v[2], Vec3::Z)];
            let mut poly: Vec<(Vec3, Vec3)> = Vec::with_capacity(4);
            if v.iter().all(|p| p.z >= near) {
                poly.extend_from_slice(&corners);
            } else {
                for k in 0..3 {
                    let (a, ba) = corners[k];
                    let (b, bb) = corners[(k + 1) % 3];
                    if a.z >= near {
                        poly.push((a, ba));
                    }
                    if (a.z >= near) != (b.z >= near) {
                        let s = (near - a.z) / (b.z - a.z);
                        poly.push((a.lerp(b, s), ba.lerp(bb, s)));
                    }
                }
            }
            let mut out = Vec::new();
            for k in 1..poly.len().saturating_sub(1) {
                let c = [poly[0], poly[k], poly[k + 1]];
                let p = c.map(|(q, _)| rig.view_to_image(q));
                let area = (p[1] - p[0]).perp_dot(p[2] - p[0]);
                // Image y points down: counter-clockwise in the world is clockwise in pixels.
                if area == 0.0 || !area.is_finite() || (cull && area > 0.0) {
                    continue;
                }
                out.push(ScreenTri {
                    idx: t_idx as u32,
                    p,
                    inv_w: c.map(|(q, _)| 1.0 / q.z),
                    orig: c.map(|(_, b)| b),
                });
            }
            out
        })
        .collect();
    per_tri.into_iter().flatten().collect()
}

/// Top-left rule for edge `a → b` of a triangle with positive signed area in pixel
/// coordinates (y down): the edge owns samples exactly on it if it is a top edge
/// (horizontal, going right) or a left edge (going up, i.e. decreasing y).
#[inline]
fn is_top_left(a: Vec2, b: Vec2) -> bool {
    let d = b - a;
    (d.y == 0.0 && d.x > 0.0) || d.y < 0.0
}

/// Visibility of each pixel sample (see the module docs).
pub fn rasterize(mesh: &TriangleMesh, config: &RasterConfig) -> GBuffer {
    let ss = config.supersample.max(1);
    let (w, h) = (config.width * ss, config.height * ss);
    let rig = CameraRig::new(&config.camera, w, h);
    let tris = clip_and_project(&rig, mesh, config.near, config.cull_backfaces);
    let (tx, ty) = (w.div_ceil(TILE), h.div_ceil(TILE));
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); (tx * ty) as usize];
    for (k, t) in tris.iter().enumerate() {
        let lo = t.p[0].min(t.p[1]).min(t.p[2]);
        let hi = t.p[0].max(t.p[1]).max(t.p[2]);
        if hi.x < 0.0 || hi.y < 0.0 || lo.x >= w as f32 || lo.y >= h as f32 {
            continue;
        }
        let x0 = (lo.x.max(0.0) as u32 / TILE).min(tx - 1);
        let x1 = (hi.x.min(w as f32 - 1.0).max(0.0) as u32 / TILE).min(tx - 1);
        let y0 = (lo.y.max(0.0) as u32 / TILE).min(ty - 1);
        let y1 = (hi.y.min(h as f32 - 1.0).max(0.0) as u32 / TILE).min(ty - 1);
        for by in y0..=y1 {
            for bx in x0..=x1 {
                bins[(by * tx + bx) as usize].push(k as u32);
            }
        }
    }
    let tiles: Vec<Vec<Option<Coverage>>> = (0..tx * ty)
        .into_par_iter()
        .map(|b| {
            let (bx, by) = (b % tx, b / tx);
            let (x0, y0) = (bx * TILE, by * TILE);
            let (tw, th) = (TILE.min(w - x0), TILE.min(h - y0));
            let mut buf: Vec<Option<Coverage>> = vec![None; (tw * th) as usize];
            for &k in &bins[b as usize] {
                raster_tile(&tris[k as usize], x0, y0, tw, th, &mut buf);
            }
            buf
        })
        .collect();
    let mut samples = vec![None; (w * h) as usize];
    for (b, buf) in tiles.into_iter().enumerate() {
        let (bx, by) = (b as u32 % tx, b as u32 / tx);
        let (x0, y0) = (bx * TILE, by * TILE);
        let tw = TILE.min(w - x0);
        for (k, c) in buf.into_iter().enumerate() {
            let (i, j) = (x0 + k as u32 % tw, y0 + k as u32 / tw);
            samples[(j * w + i) as usize] = c;
        }
    }
    GBuffer {
        width: w,
        height: h,
        samples,
    }
}

fn raster_tile(t: &ScreenTri, x0: u32, y0: u32, tw: u32, th: u32, buf: &mut [Option<Coverage>]) {
    // Orient counter-clockwise in pixel space (positive area) so edge functions are ≥ 0 inside.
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
    let xa = (lo.x - 0.5).ceil().max(x0 as f32) as u32;
    let xb = ((hi.x - 0.5).floor()).min((x0 + tw - 1) as f32);
    let ya = (lo.y - 0.5).ceil().max(y0 as f32) as u32;
    let yb = ((hi.y - 0.5).floor()).min((y0 + th - 1) as f32);
    if xb < xa as f32 || yb < ya as f32 {
        return;
    }
    let (xb, yb) = (xb as u32, yb as u32);
    let edges = [(1usize, 2usize), (2, 0), (0, 1)];
    let owns = edges.map(|(a, b)| is_top_left(p[a], p[b]));
    for y in ya..=yb {
        for x in xa..=xb {
            let s = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
            let mut e = [0.0f32; 3];
            let mut inside = true;
            for (k, &(a, b)) in edges.iter().enumerate() {
                // Edge function of edge a→b: the doubled area of (a, b, s), weight of the
                // opposite vertex k.
                let v = (p[b] - p[a]).perp_dot(s - p[a]);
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
            let depth = 1.0 / sum;
            let slot = &mut buf[((y - y0) * tw + (x - x0)) as usize];
            if slot.is_some_and(|c| c.depth <= depth) {
                continue;
            }
            let b = (orig[0] * q[0] + orig[1] * q[1] + orig[2] * q[2]) / sum;
            *slot = Some(Coverage {
                triangle_idx: t.idx,
                bary: b.to_array(),
                depth,
            });
        }
    }
}

/// Shades a [`GBuffer`]: `hook` for covered samples, `background` elsewhere, then the
/// box filter of `config.supersample`. `vertex_colors` (one per vertex) fills
/// [`Fragment::color`]. Returns linear radiance.
pub fn shade(
    gbuffer: &GBuffer,
    mesh: &TriangleMesh,
    vertex_colors: Option<&[[f32; 3]]>,
    config: &RasterConfig,
    background: &Background<'_>,
    hook: &(dyn Fn(&Fragment) -> [f32; 3] + Sync),
) -> RgbImage {
    let (w, h) = (gbuffer.width, gbuffer.height);
    let rig = CameraRig::new(&config.camera, w, h);
    let full: Vec<[f32; 3]> = gbuffer
        .samples
        .par_iter()
        .enumerate()
        .map(|(k, c)| {
            let (i, j) = (k as u32 % w, k as u32 / w);
            match c {
                None => match background {
                    Background::Constant(c) => *c,
                    Background::Environment(map) => {
                        let d = rig.ray_dir(Vec2::new(i as f32 + 0.5, j as f32 + 0.5));
                        prt_envmap::sample_bilinear(map, d)
                    }
                },
                Some(c) => {
                    let vertices = mesh.triangles[c.triangle_idx as usize];
                    let b = c.bary;
                    let lerp = |d: &[Vec3]| {
                        vertices
                            .iter()
                            .zip(b)
                            .map(|(&v, bk)| d[v as usize] * bk)
                            .sum::<Vec3>()
                    };
                    let position = lerp(&mesh.positions);
                    let normal = lerp(&mesh.normals).normalize_or_zero();
                    let color = match vertex_colors {
                        Some(vc) => vertices
                            .iter()
                            .zip(b)
                            .map(|(&v, bk)| Vec3::from(vc[v as usize]) * bk)
                            .sum(),
                        None => Vec3::ZERO,
                    };
                    let view_dir = (rig.eye - position).normalize_or_zero();
                    let frag = Fragment {
                        pixel: [i, j],
                        triangle_idx: c.triangle_idx,
                        vertices,
                        bary: b,
                        position,
                        normal,
                        color,
                        view_dir,
                        depth: c.depth,
                    };
                    hook(&frag)
                }
            }
        })
        .collect();
    let ss = config.supersample.max(1);
    if ss == 1 {
        return RgbImage {
            width: w,
            height: h,
            texels: full,
        };
    }
    let (ow, oh) = (config.width, config.height);
    let inv = 1.0 / (ss * ss) as f32;
    let texels = (0..ow * oh)
        .into_par_iter()
        .map(|k| {
            let (i, j) = (k % ow, k / ow);
            let mut acc = [0.0f32; 3];
            for dy in 0..ss {
                for dx in 0..ss {
                    let t = full[((j * ss + dy) * w + i * ss + dx) as usize];
                    for c in 0..3 {
                        acc[c] += t[c];
                    }
                }
            }
            acc.map(|x| x * inv)
        })
        .collect();
    RgbImage {
        width: ow,
        height: oh,
        texels,
    }
}

/// Rasterizes and shades in one call: the image of `mesh` with the given hook.
pub fn render_raster(
    mesh: &TriangleMesh,
    vertex_colors: Option<&[[f32; 3]]>,
    config: &RasterConfig,
    background: &Background<'_>,
    hook: &(dyn Fn(&Fragment) -> [f32; 3] + Sync),
) -> RgbImage {
    let g = rasterize(mesh, config);
    shade(&g, mesh, vertex_colors, config, background, hook)
}
