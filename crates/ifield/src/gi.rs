//! Diffuse global illumination with area lights through an intersection field, after the
//! paper's split (slides 13–17): irradiance `E(M) = Σ_k H(M, S_k)·V(M, S_k) + G(M)`.
//!
//! - `H`, the unoccluded direct irradiance of light triangle `S_k`, is exact: Lambert's
//!   polygon formula `E = L/2 · Σ_i Θ_i (n · ĝ_i)`, `ĝ_i = (v_i × v_{i+1})/|…|`, `Θ_i` the angle
//!   between `v_i` and `v_{i+1}` (vertices relative to M), after clipping the triangle to M's
//!   upper half-space (Sutherland–Hodgman) \[K\]. Lights emit from their front face only.
//! - `V`, the visibility ratio `∫ L G vis dA / ∫ L G dA`, is estimated with `light_samples`
//!   stratified points per light triangle and i-field visibility queries; `H·V` is then the
//!   occluded direct irradiance up to that quadrature.
//! - `G`, the indirect irradiance, comes from photon tracing through the field
//!   ([`IntersectionField::first_hit`]): photons leave the lights (power `π L A` per
//!   triangle, cosine directions), the first hit is not deposited (it is direct light), every
//!   later hit deposits its flux onto the hit triangle's vertices by barycentric weight
//!   (a hat kernel; vertex area = a third of the adjacent triangles' area) [I: the paper
//!   deposits into texels], and photons continue by Russian roulette with probability
//!   `max(ρ)` and flux `Φ·ρ / max(ρ)`. A deposit is unbiased for the hat-weighted average
//!   of the irradiance over a vertex's triangles, not for its value at the vertex: on a
//!   coarse mesh that average is far off wherever the indirect light varies across a
//!   triangle (the Cornell box split 4×: mean ratio 1.24, relative RMSE 56 % against the
//!   path tracer's per-vertex irradiance). So by default `G` is **final-gathered**
//!   : `GiConfig::gather` cosine rays per vertex through the
//!   field, each reading `ρ/π (E_direct + G_photon)` interpolated at its first hit
//!   (`final_gather`; the final gather of photon mapping \[K\], not in the paper's slides).
//!   For the gather the photons deposit into texels, as the paper's slides do \[I\]: a
//!   photon map of `GiConfig::photon_res` (4) texels per triangle edge
//!   ([`crate::lightmap`]'s lattice), read at each gather hit. Against reading the vertex
//!   deposits (per vertex against the path tracer, 200k photons, 4,096-sample reference):
//!   indirect 10.5 → 8.8 % on the Cornell box split 4×, 9.5 → 5.8 % in the bunny room.
//!   `gather = 0` keeps the vertex deposits as `G`.
//! - A vertex on its surface's boundary is evaluated just inside its own triangles
//!   ([`GiScene::eval_points`]), not on the line where its surface meets another, where the
//!   irradiance is not defined to within the ray offset.
//! - Synthesis per vertex: outgoing radiance `B = L_e + ρ/π · (E_direct + G)`; or, as an
//!   option, per texel of a lightmap with the same estimator ([`crate::lightmap`]).
//!
//! Lights are grouped by scene object ([`GiScene::light_groups`]): `H` is summed over the
//! group's triangles (each exact), and one visibility ratio per group is estimated from
//! `light_samples` area-stratified points over the whole group, so that a subdivided light
//! costs no more visibility queries than the same light in two triangles.
//!
//! Queries go through [`GiRays`], implemented by the field ([`FieldRays`]) and by any
//! [`prt_accel::Bvh`] (the ray-cast reference of the same estimator), so the i-field error
//! can be told apart from the estimator's own, and by a [`crate::DynamicField`] (the field
//! of the scene at rest with local fields of the objects that moved). Interactive updates
//! re-solve: a light move against the kept field (which holds the light's stale records,
//! in the ceiling's plane for a sideways move), an object move through a `DynamicField`
//! whose object was moved by [`crate::DynamicField::set_transform`], with the scene's
//! vertices moved by [`move_object`] for the direct term and the deposits.

use glam::{DVec3, Vec3, Vec3A};
use prt_geom::{Frame, Ray, Rng};
use rayon::prelude::*;

use crate::query::{IntersectionField, Refine};

/// Ray queries the GI needs: the first hit along a ray (triangle, t) up to `t_max`, and
/// occlusion of a segment.
pub trait GiRays: Sync {
    /// First hit `(triangle, t)` with `t < t_max`.
    fn first_hit(&self, ray: &Ray, t_max: f32) -> Option<(u32, f32)>;
    /// Whether anything is hit with `t < t_max`.
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.first_hit(ray, t_max).is_some()
    }
    /// A key ordering rays so that rays with close keys read close data (a batch is then
    /// queried in key order); `None`: no preferred order.
    fn order_key(&self, _ray: &Ray) -> Option<u64> {
        None
    }
}

/// An intersection field as [`GiRays`], with the refinement used for both queries.
pub struct FieldRays<'a> {
    /// The field.
    pub field: &'a IntersectionField,
    /// Refinement of every query.
    pub refine: Refine,
}

impl GiRays for FieldRays<'_> {
    fn first_hit(&self, ray: &Ray, t_max: f32) -> Option<(u32, f32)> {
        self.field
            .first_hit(ray, t_max, self.refine)
            .map(|h| (h.triangle, h.t))
    }
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.field.occluded_with(ray, t_max, self.refine)
    }
    fn order_key(&self, ray: &Ray) -> Option<u64> {
        Some(self.field.line_key(ray))
    }
}

/// A dynamic field (global ⊕ local fields of moved objects, exact fallback for the lines
/// they invalidated): the GI of a scene whose objects moved rigidly, without a re-bake.
impl GiRays for crate::DynamicField {
    fn first_hit(&self, ray: &Ray, t_max: f32) -> Option<(u32, f32)> {
        crate::DynamicField::first_hit(self, ray, t_max).map(|h| (h.triangle, h.t))
    }
}

impl GiRays for prt_accel::Bvh {
    fn first_hit(&self, ray: &Ray, t_max: f32) -> Option<(u32, f32)> {
        self.intersect(ray, t_max).map(|h| (h.prim_idx, h.t))
    }
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        prt_accel::Bvh::occluded(self, ray, t_max)
    }
}

/// A diffuse scene for GI: one mesh with per-triangle albedo and emission.
#[derive(Clone, Debug, Default)]
pub struct GiScene {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Vertex normals (unit).
    pub normals: Vec<Vec3>,
    /// Triangles.
    pub triangles: Vec<[u32; 3]>,
    /// Diffuse albedo per triangle.
    pub albedo: Vec<Vec3>,
    /// Emitted radiance per triangle (front face).
    pub emission: Vec<Vec3>,
    /// Object index per triangle (lights are grouped by object); empty: every light
    /// triangle is its own group.
    pub object: Vec<u32>,
}

impl GiScene {
    /// The scene's objects joined in order, each triangle with its object's material.
    pub fn from_animated(s: &prt_scene::AnimatedScene) -> GiScene {
        let mut g = GiScene::default();
        for (k, o) in s.objects.iter().enumerate() {
            let base = g.positions.len() as u32;
            g.positions.extend(&o.mesh.positions);
            g.normals.extend(&o.mesh.normals);
            for t in &o.mesh.triangles {
                g.triangles.push(t.map(|i| i + base));
                g.albedo.push(o.material.albedo);
                g.emission.push(o.material.emission);
                g.object.push(k as u32);
            }
        }
        g
    }

    /// Vertex range of each object, when [`GiScene::object`] is filled (objects' vertices
    /// are contiguous, as [`GiScene::from_animated`] lays them out).
    pub fn object_vertices(&self, object: u32) -> std::ops::Range<usize> {
        let mut lo = usize::MAX;
        let mut hi = 0;
        for (t, &o) in self.object.iter().enumerate() {
            if o == object {
                for &v in &self.triangles[t] {
                    lo = lo.min(v as usize);
                    hi = hi.max(v as usize + 1);
                }
            }
        }
        if lo == usize::MAX { 0..0 } else { lo..hi }
    }

    /// Emissive triangles grouped by object (one group per triangle when
    /// [`GiScene::object`] is empty), in triangle order.
    pub fn light_groups(&self) -> Vec<Vec<usize>> {
        let mut groups: Vec<(u32, Vec<usize>)> = Vec::new();
        for t in self.lights() {
            let key = self.object.get(t).copied().unwrap_or(u32::MAX - t as u32);
            match groups.iter_mut().find(|g| g.0 == key) {
                Some(g) => g.1.push(t),
                None => groups.push((key, vec![t])),
            }
        }
        groups.into_iter().map(|g| g.1).collect()
    }

    /// Total emitted power `Σ π L A` (RGB).
    pub fn light_power(&self) -> Vec3 {
        self.lights()
            .iter()
            .map(|&t| self.emission[t] * self.area_normal(t).0 * std::f32::consts::PI)
            .sum()
    }

    pub(crate) fn tri(&self, t: usize) -> [Vec3; 3] {
        self.triangles[t].map(|i| self.positions[i as usize])
    }

    pub(crate) fn area_normal(&self, t: usize) -> (f32, Vec3) {
        let [a, b, c] = self.tri(t);
        let n = (b - a).cross(c - a);
        (0.5 * n.length(), n.normalize_or_zero())
    }

    /// Per-vertex albedo (of the last triangle using the vertex).
    fn vertex_albedo(&self) -> Vec<Vec3> {
        let mut v = vec![Vec3::ZERO; self.positions.len()];
        for (t, tri) in self.triangles.iter().enumerate() {
            for &i in tri {
                v[i as usize] = self.albedo[t];
            }
        }
        v
    }

    fn vertex_emission(&self) -> Vec<Vec3> {
        let mut v = vec![Vec3::ZERO; self.positions.len()];
        for (t, tri) in self.triangles.iter().enumerate() {
            for &i in tri {
                v[i as usize] = self.emission[t];
            }
        }
        v
    }

    /// Vertex `v`'s normal (+Y where the scene has none for it), the side its direct and
    /// front-side indirect terms are computed for.
    fn normal(&self, v: usize) -> Vec3 {
        self.normals.get(v).copied().unwrap_or(Vec3::Y)
    }

    /// Which of triangle `tri`'s vertices a ray along `dir` meets on their front: bit `q`
    /// is set when it arrives from the side vertex `q`'s normal faces, judged against the
    /// triangle's plane (`(n_g·d)(n_g·n_v) < 0`, so a normal averaged over a box corner
    /// still picks the right side; a vertex without a normal takes `n_g`). The photon
    /// deposits and the final gather both split by this ([`SidedIrradiance`]).
    fn front_sides(&self, tri: usize, dir: Vec3) -> u8 {
        let (_, ng) = self.area_normal(tri);
        let facing = ng.dot(dir);
        let mut front = 0u8;
        for (q, &v) in self.triangles[tri].iter().enumerate() {
            let nv = self.normals.get(v as usize).copied().unwrap_or(ng);
            if facing * ng.dot(nv) < 0.0 {
                front |= 1 << q;
            }
        }
        front
    }

    /// Where each vertex is evaluated (direct term, final gather, and the CLI's per-vertex
    /// reference). A vertex on the boundary of its surface (an edge used by one triangle)
    /// usually lies on the line where that surface meets another: a floor vertex at the foot
    /// of a wall, the rim of a box standing on the floor. Half of its hemisphere's horizon
    /// then lies in the other surface's plane, and a ray offset by `eps` meets that surface
    /// at t ≈ 0 or slips past it, by rounding: its irradiance there is not defined to within
    /// the offset. Such a vertex is moved towards the area-weighted centroid of its
    /// triangles, within its tangent plane, by [`NUDGE_REL`] of the scene's bounding-box
    /// diagonal (at most half the way): a point just inside its own surface, which is what
    /// Gouraud shading shows next to the vertex. Interior vertices stay where they are (on a
    /// curved surface the centroid lies under it).
    pub fn eval_points(&self) -> Vec<Vec3> {
        let nv = self.positions.len();
        let step = self.nudge_step();
        let mut uses: std::collections::HashMap<(u32, u32), u32> =
            std::collections::HashMap::with_capacity(self.triangles.len() * 3);
        for t in &self.triangles {
            for q in 0..3 {
                let (a, b) = (t[q], t[(q + 1) % 3]);
                *uses.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        let mut boundary = vec![false; nv];
        for (&(a, b), &n) in &uses {
            if n == 1 {
                boundary[a as usize] = true;
                boundary[b as usize] = true;
            }
        }
        let mut sum = vec![DVec3::ZERO; nv];
        let mut weight = vec![0.0f64; nv];
        for t in 0..self.triangles.len() {
            let q = self.tri(t);
            let a = f64::from(self.area_normal(t).0);
            let c = ((q[0] + q[1] + q[2]) / 3.0).as_dvec3();
            for &v in &self.triangles[t] {
                sum[v as usize] += c * a;
                weight[v as usize] += a;
            }
        }
        (0..nv)
            .map(|v| {
                let p = self.positions[v];
                if !boundary[v] || weight[v] <= 0.0 {
                    return p;
                }
                let n = self.normals.get(v).copied().unwrap_or(Vec3::ZERO);
                let d = (sum[v] / weight[v]).as_vec3() - p;
                nudged(p, d - n * n.dot(d), step)
            })
            .collect()
    }

    /// How far [`GiScene::eval_points`] (and a lightmap's texels) move into a triangle:
    /// [`NUDGE_REL`] of the scene's bounding-box diagonal (0 for an empty scene).
    pub(crate) fn nudge_step(&self) -> f32 {
        if self.positions.is_empty() {
            return 0.0;
        }
        let (lo, hi) = self.positions.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        );
        NUDGE_REL * (hi - lo).length()
    }

    /// Triangles that emit.
    pub fn lights(&self) -> Vec<usize> {
        (0..self.triangles.len())
            .filter(|&t| self.emission[t].max_element() > 0.0)
            .collect()
    }
}

/// `p` moved along `d` by `step`, at most half of `|d|`; `p` itself when `d` is zero or not
/// finite.
pub(crate) fn nudged(p: Vec3, d: Vec3, step: f32) -> Vec3 {
    let len = d.length();
    if len > 0.0 && len.is_finite() {
        p + d * (step.min(0.5 * len) / len)
    } else {
        p
    }
}

/// How far [`GiScene::eval_points`] moves a vertex into its triangles, relative to the
/// scene's bounding-box diagonal: 30× the default ray offset on the Cornell box, far below
/// its triangles (edge 0.5 at 4 subdivisions, diagonal 3.5).
pub const NUDGE_REL: f32 = 1e-3;

/// Settings of [`solve`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GiConfig {
    /// Stratified samples per light triangle for the visibility ratio (a square is used).
    pub light_samples: u32,
    /// Photons emitted.
    pub photons: u32,
    /// Longest photon path (bounces).
    pub max_bounces: u32,
    /// Seed.
    pub seed: u64,
    /// Offset off surfaces for visibility and photon rays (world units).
    pub eps: f32,
    /// Final-gather rays per vertex (stratified over a square of cosine-distributed
    /// directions; 0: the photon deposits are the indirect term, see [`solve_timed`]).
    pub gather: u32,
    /// Texels per triangle edge of the photon map the final gather reads (a lightmap's
    /// lattice, [`crate::lightmap`]; coarsened to at most [`MAX_PHOTON_TEXELS`] texels);
    /// 0, or `gather = 0`: the photons deposit into the vertices.
    pub photon_res: u32,
}

/// Most texels of the final gather's photon map ([`GiConfig::photon_res`]): a larger mesh
/// gets fewer texels per edge, and the vertices once even one per edge is too many.
pub const MAX_PHOTON_TEXELS: usize = 1 << 20;

/// Where the photons of a solve deposit: the texels of a photon map when the final gather
/// reads them ([`GiConfig::photon_res`]), else the vertices.
fn photon_slots<'a>(scene: &'a GiScene, cfg: &GiConfig) -> DepositSlots<'a> {
    if cfg.gather > 0 {
        let mut r = cfg.photon_res.min(crate::lightmap::MAX_LIGHTMAP_RES);
        while r > 0
            && crate::lightmap::lightmap_texels(r, scene.triangles.len())
                > MAX_PHOTON_TEXELS as u128
        {
            r -= 1;
        }
        if r > 0 {
            return crate::lightmap::texel_slots(scene, r);
        }
    }
    vertex_slots(scene)
}

impl Default for GiConfig {
    fn default() -> Self {
        GiConfig {
            light_samples: 16,
            photons: 200_000,
            max_bounces: 32,
            seed: 1,
            eps: 1e-4,
            gather: 64,
            photon_res: 4,
        }
    }
}

/// The per-vertex solution.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GiSolution {
    /// Unoccluded direct irradiance Σ_k H_k.
    pub unoccluded: Vec<Vec3>,
    /// Occluded direct irradiance Σ_k H_k V_k.
    pub direct: Vec<Vec3>,
    /// Indirect irradiance G.
    pub indirect: Vec<Vec3>,
    /// Outgoing radiance `L_e + ρ/π (direct + indirect)`.
    pub radiance: Vec<Vec3>,
    /// Photon bookkeeping: total emitted flux, deposited (indirect) flux, absorbed flux
    /// (Russian roulette terminations, weighted), escaped flux.
    pub flux: FluxBalance,
}

/// Photon flux bookkeeping (luminance-free, RGB summed in f64).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FluxBalance {
    /// Emitted.
    pub emitted: DVec3,
    /// Arriving at the first hit (direct).
    pub first_hit: DVec3,
    /// Deposited at later hits (indirect).
    pub deposited: DVec3,
    /// Leaving the scene.
    pub escaped: DVec3,
}

/// Lambert's exact irradiance factor of triangle `q` at `p` with normal `n` (irradiance per
/// unit radiance), after clipping `q` to the half-space `n·(x − p) ≥ 0`.
pub fn polygon_irradiance(p: Vec3, n: Vec3, q: [Vec3; 3]) -> f64 {
    let (p, n) = (p.as_dvec3(), n.as_dvec3());
    let mut poly: Vec<DVec3> = Vec::with_capacity(6);
    // Sutherland–Hodgman against one plane.
    for i in 0..3 {
        let a = q[i].as_dvec3() - p;
        let b = q[(i + 1) % 3].as_dvec3() - p;
        let (da, db) = (n.dot(a), n.dot(b));
        if da >= 0.0 {
            poly.push(a);
        }
        if (da >= 0.0) != (db >= 0.0) {
            let t = da / (da - db);
            poly.push(a + (b - a) * t);
        }
    }
    if poly.len() < 3 {
        return 0.0;
    }
    let mut sum = 0.0;
    for i in 0..poly.len() {
        let a = poly[i].normalize_or_zero();
        let b = poly[(i + 1) % poly.len()].normalize_or_zero();
        let c = a.cross(b);
        let len = c.length();
        if len > 0.0 {
            let theta = a.dot(b).clamp(-1.0, 1.0).acos();
            sum += theta * n.dot(c / len);
        }
    }
    0.5 * sum.abs()
}

/// Uniform point on triangle `q` from `u ∈ [0,1)²`.
fn sample_triangle(q: [Vec3; 3], u: glam::Vec2) -> Vec3 {
    let b = prt_geom::sampling::sample_uniform_triangle(u);
    q[0] * (1.0 - b.x - b.y) + q[1] * b.x + q[2] * b.y
}

/// The direct terms at point `p` with normal `n`: `(Σ H, Σ H·V)` over the lights of
/// `lights` (triangle indices, each its own group), visibility by `vis(x, y)`.
pub fn direct_at(
    scene: &GiScene,
    lights: &[usize],
    p: Vec3,
    n: Vec3,
    cfg: &GiConfig,
    rng: &mut Rng,
    vis: &dyn Fn(Vec3, Vec3) -> bool,
) -> (Vec3, Vec3) {
    let groups: Vec<Vec<usize>> = lights.iter().map(|&l| vec![l]).collect();
    direct_at_groups(scene, &groups, p, n, cfg, rng, vis)
}

/// [`direct_at`] over light groups: `H` exact per triangle, one visibility ratio per group
/// from `light_samples` points stratified over the group's area (`u.x` picks the triangle
/// by its area share and is rescaled inside it, so the strata stay disjoint).
pub fn direct_at_groups(
    scene: &GiScene,
    groups: &[Vec<usize>],
    p: Vec3,
    n: Vec3,
    cfg: &GiConfig,
    rng: &mut Rng,
    vis: &dyn Fn(Vec3, Vec3) -> bool,
) -> (Vec3, Vec3) {
    let mut unocc = DVec3::ZERO;
    let mut occ = DVec3::ZERO;
    let side = (cfg.light_samples as f32).sqrt().ceil().max(1.0) as u32;
    let mut cdf: Vec<f32> = Vec::new();
    for g in groups {
        let mut h_sum = DVec3::ZERO;
        for &l in g {
            let q = scene.tri(l);
            let (_, nl) = scene.area_normal(l);
            if nl.dot(p - q[0]) <= 0.0 {
                continue;
            }
            let h = polygon_irradiance(p, n, q);
            if h > 0.0 {
                h_sum += scene.emission[l].as_dvec3() * h;
            }
        }
        if h_sum.max_element() <= 0.0 {
            continue;
        }
        // Area CDF over the group.
        cdf.clear();
        let mut acc = 0.0f32;
        for &l in g {
            acc += scene.area_normal(l).0;
            cdf.push(acc);
        }
        let (mut w_all, mut w_vis) = (0.0f64, 0.0f64);
        let jitter = rng.uniform_vec2();
        for s in 0..side * side {
            let ux = ((s % side) as f32 + jitter.x) / side as f32;
            let uy = ((s / side) as f32 + jitter.y) / side as f32;
            let a = ux * acc;
            let k = cdf.partition_point(|&c| c <= a).min(g.len() - 1);
            let lo = if k == 0 { 0.0 } else { cdf[k - 1] };
            let ux = ((a - lo) / (cdf[k] - lo).max(f32::MIN_POSITIVE)).clamp(0.0, 1.0);
            let l = g[k];
            let q = scene.tri(l);
            let (_, nl) = scene.area_normal(l);
            let x = sample_triangle(q, glam::Vec2::new(ux, uy));
            let d = x - p;
            let r2 = d.length_squared();
            let w = f64::from(
                n.dot(d).max(0.0) * nl.dot(-d).max(0.0) / (r2 * r2)
                    * prt_scene::luminance(scene.emission[l].to_array()),
            );
            if w > 0.0 {
                w_all += w;
                if vis(p, x) {
                    w_vis += w;
                }
            }
        }
        let v = if w_all > 0.0 { w_vis / w_all } else { 1.0 };
        unocc += h_sum;
        occ += h_sum * v;
    }
    (unocc.as_vec3(), occ.as_vec3())
}

/// Solves the GI of `scene` with the field `field` (baked from the same triangles, in order)
/// and cell refinement ([`Refine::Cells`]).
pub fn solve(scene: &GiScene, field: &IntersectionField, cfg: &GiConfig) -> GiSolution {
    solve_with(
        scene,
        &FieldRays {
            field,
            refine: Refine::Cells,
        },
        cfg,
    )
}

/// Timings of one [`solve_with`] (seconds).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GiTimings {
    /// Unoccluded irradiance and visibility ratios of every vertex.
    pub direct_s: f64,
    /// Photon tracing and deposits.
    pub photons_s: f64,
    /// Final gathering (0 without it).
    pub gather_s: f64,
}

impl GiTimings {
    /// The whole solve.
    pub fn total_s(&self) -> f64 {
        self.direct_s + self.photons_s + self.gather_s
    }
}

/// [`solve`] with any [`GiRays`] (the field, or a BVH for the ray-cast reference of the same
/// estimator).
pub fn solve_with(scene: &GiScene, rays: &dyn GiRays, cfg: &GiConfig) -> GiSolution {
    solve_timed(scene, rays, cfg).0
}

/// [`solve_with`], also returning how long each part took.
pub fn solve_timed(scene: &GiScene, rays: &dyn GiRays, cfg: &GiConfig) -> (GiSolution, GiTimings) {
    let t0 = std::time::Instant::now();
    let groups = scene.light_groups();
    let lights = scene.lights();
    let nv = scene.positions.len();
    let vis = segment_visibility(rays, cfg.eps);
    let points = scene.eval_points();
    let normals: Vec<Vec3> = (0..nv).map(|v| scene.normal(v)).collect();
    let direct = direct_points(scene, &groups, &points, &normals, cfg, cfg.seed, &vis);
    let t1 = std::time::Instant::now();
    let slots = photon_slots(scene, cfg);
    let (deposits, flux) = trace_photons_through(scene, &lights, rays, cfg, &slots);
    let t2 = std::time::Instant::now();
    let indirect = gathered_indirect(
        scene,
        rays,
        cfg,
        &groups,
        (&points, &normals),
        cfg.seed ^ GATHER_STREAM,
        (deposits, &slots),
        &vis,
    );
    let t3 = std::time::Instant::now();
    let albedo = scene.vertex_albedo();
    let emission = scene.vertex_emission();
    let radiance = (0..nv)
        .map(|v| emission[v] + albedo[v] / std::f32::consts::PI * (direct[v].1 + indirect[v]))
        .collect();
    (
        GiSolution {
            unoccluded: direct.iter().map(|d| d.0).collect(),
            direct: direct.iter().map(|d| d.1).collect(),
            indirect,
            radiance,
            flux,
        },
        GiTimings {
            direct_s: (t1 - t0).as_secs_f64(),
            photons_s: (t2 - t1).as_secs_f64(),
            gather_s: (t3 - t2).as_secs_f64(),
        },
    )
}

/// Whether two points see each other through `rays`. The segment is shortened by `eps` at
/// both ends (as `IntersectionField::visible`): a vertex offset along its normal can still
/// lie in the plane of a neighbouring surface (a floor vertex at the foot of a wall), whose
/// triangle a ray from exactly there hits at t ≈ 1e-7 or not, by rounding.
pub(crate) fn segment_visibility(
    rays: &dyn GiRays,
    eps: f32,
) -> impl Fn(Vec3, Vec3) -> bool + Sync + '_ {
    move |x: Vec3, y: Vec3| {
        let d = y - x;
        let len = d.length();
        if len <= 2.0 * eps {
            return true;
        }
        let dir = d / len;
        !rays.occluded(&Ray::new(x + dir * eps, dir), len - 2.0 * eps)
    }
}

/// `(unoccluded, occluded)` direct irradiance at each point (offset by `cfg.eps` along its
/// normal); point `i` draws from `Rng::for_item(seed, i)`.
pub(crate) fn direct_points(
    scene: &GiScene,
    groups: &[Vec<usize>],
    points: &[Vec3],
    normals: &[Vec3],
    cfg: &GiConfig,
    seed: u64,
    vis: &(dyn Fn(Vec3, Vec3) -> bool + Sync),
) -> Vec<(Vec3, Vec3)> {
    (0..points.len())
        .into_par_iter()
        .with_min_len(16)
        .map(|i| {
            let mut rng = Rng::for_item(seed, i as u64);
            let n = normals[i];
            direct_at_groups(
                scene,
                groups,
                points[i] + n * cfg.eps,
                n,
                cfg,
                &mut rng,
                vis,
            )
        })
        .collect()
}

/// Photon tracing through `rays` (in waves sorted by their line key where they have one).
pub(crate) fn trace_photons_through(
    scene: &GiScene,
    lights: &[usize],
    rays: &dyn GiRays,
    cfg: &GiConfig,
    slots: &DepositSlots<'_>,
) -> (SidedIrradiance, FluxBalance) {
    let probe = Ray::new(Vec3::ZERO, Vec3::Y);
    let key = |r: &Ray| rays.order_key(r).unwrap_or(0);
    trace_photons_into(
        scene,
        lights,
        cfg,
        &|r: &Ray| rays.first_hit(r, f32::INFINITY),
        rays.order_key(&probe)
            .map(|_| &key as &(dyn Fn(&Ray) -> u64 + Sync)),
        slots,
    )
}

/// The random stream of the vertices' final-gather rays.
pub(crate) const GATHER_STREAM: u64 = 0x2545_f491_4f6c_dd1d;

/// The indirect term at `points`: the final gather of `cfg.gather` rays each reading the
/// photons' sided irradiance through `slots`, or with `gather = 0` the front deposits
/// themselves (then `slots` must be the points' own: the vertices, or a lightmap's texels).
#[allow(clippy::too_many_arguments)]
pub(crate) fn gathered_indirect(
    scene: &GiScene,
    rays: &dyn GiRays,
    cfg: &GiConfig,
    groups: &[Vec<usize>],
    points: (&[Vec3], &[Vec3]),
    seed: u64,
    photons: (SidedIrradiance, &DepositSlots<'_>),
    vis: &(dyn Fn(Vec3, Vec3) -> bool + Sync),
) -> Vec<Vec3> {
    let (deposits, slots) = photons;
    if cfg.gather == 0 {
        deposits.front
    } else {
        final_gather(
            scene,
            rays,
            cfg,
            groups,
            points,
            seed,
            (&deposits, slots),
            vis,
        )
    }
}

/// Final gathering: the indirect irradiance of each vertex as `π · mean L` over
/// `cfg.gather` cosine-distributed rays (stratified over a square), `L = ρ/π · E` the
/// radiance the first hit reflects, with `E` interpolated (barycentric) from the hit
/// triangle's vertices: direct + photon irradiance on the side its vertex normals face, the
/// photons that arrived from the other side there (a box's rim seen from under the floor).
/// Emission is left out (the direct term has it). The photon deposits spread flux over
/// each vertex's triangles, which biases the indirect term wherever it varies across a
/// triangle (the corners of a room, under an object); one gathering bounce moves that bias
/// to the second bounce. The rays of point `i` (`points.0[i]`, normal `points.1[i]`) draw
/// from `Rng::for_item(seed, i)` (for the vertices, `seed = cfg.seed ^ GATHER_STREAM`).
#[allow(clippy::too_many_arguments)]
fn final_gather(
    scene: &GiScene,
    rays: &dyn GiRays,
    cfg: &GiConfig,
    groups: &[Vec<usize>],
    points: (&[Vec3], &[Vec3]),
    seed: u64,
    photons: (&SidedIrradiance, &DepositSlots<'_>),
    vis: &(dyn Fn(Vec3, Vec3) -> bool + Sync),
) -> Vec<Vec3> {
    let (dep, photons) = photons;
    let one_sample = GiConfig {
        light_samples: 1,
        ..*cfg
    };
    let (points, normals) = points;
    let side = (cfg.gather as f32).sqrt().ceil().max(1.0) as u32;
    let n_rays = side * side;
    (0..points.len())
        .into_par_iter()
        .with_min_len(4)
        .map(|v| {
            let mut rng = Rng::for_item(seed, v as u64);
            let n = normals[v];
            let frame = Frame::from_normal(n);
            let o = points[v] + n * cfg.eps;
            let mut sum = DVec3::ZERO;
            for k in 0..n_rays {
                let j = rng.uniform_vec2();
                let u = glam::Vec2::new(
                    ((k % side) as f32 + j.x) / side as f32,
                    ((k / side) as f32 + j.y) / side as f32,
                );
                let d = frame.to_world(prt_geom::sampling::sample_cosine_hemisphere(u));
                let ray = Ray::new(o, d);
                let Some((tri, t)) = rays.first_hit(&ray, f32::INFINITY) else {
                    continue;
                };
                let tri = tri as usize;
                let hit = ray.at(t);
                let w = barycentrics(scene.tri(tri), hit);
                let front = scene.front_sides(tri, d);
                let mut e = DVec3::ZERO;
                for (k, wk, side) in (photons.slots)(tri as u32, w, front) {
                    let ek = if side == 0 { dep.front[k] } else { dep.back[k] };
                    e += ek.as_dvec3() * f64::from(wk);
                }
                let (_, ng) = scene.area_normal(tri);
                let nh = if ng.dot(d) > 0.0 { -ng } else { ng };
                let x = hit + nh * cfg.eps;
                let (_, direct) =
                    direct_at_groups(scene, groups, x, nh, &one_sample, &mut rng, vis);
                sum += scene.albedo[tri].as_dvec3() * (e + direct.as_dvec3());
            }
            (sum / f64::from(n_rays)).as_vec3()
        })
        .collect()
}

/// Moves the vertices of `object` by `world_from_old` in place (positions and normals).
pub fn move_object(scene: &mut GiScene, object: u32, world_from_old: glam::Affine3A) {
    for v in scene.object_vertices(object) {
        scene.positions[v] = world_from_old.transform_point3(scene.positions[v]);
        scene.normals[v] = world_from_old
            .transform_vector3(scene.normals[v])
            .normalize_or_zero();
    }
}

/// Photon tracing: per-vertex indirect irradiance (on the side each vertex's normal faces,
/// see [`SidedIrradiance`]) and the flux balance. `hit(ray)` returns
/// the first `(triangle, t)`. Photon `i` uses `Rng::for_item(seed ^ PHOTON_STREAM, i)`;
/// photons are traced in waves (see [`trace_photons_ordered`]) and their events summed in
/// photon order (deterministic, independent of the thread count).
pub fn trace_photons(
    scene: &GiScene,
    lights: &[usize],
    cfg: &GiConfig,
    hit: &(dyn Fn(&Ray) -> Option<(u32, f32)> + Sync),
) -> (Vec<Vec3>, FluxBalance) {
    trace_photons_ordered(scene, lights, cfg, hit, None)
}

/// One photon in flight.
struct Photon {
    id: u32,
    rng: Rng,
    flux: DVec3,
    ray: Ray,
    bounce: u32,
}

/// [`trace_photons`] with the rays of each wave queried in the order of `key(ray)` when
/// given (the field's [`IntersectionField::line_key`]: rays reading the same pages run
/// together, which keeps a query's lines in cache). Waves: every photon in flight is
/// advanced by one bounce (query, event, Russian roulette, next ray), in parallel tasks of
/// consecutive rays in that order; a photon's events depend on its own stream only, so the
/// result is bit for bit the same in any order and at any thread count.
pub fn trace_photons_ordered(
    scene: &GiScene,
    lights: &[usize],
    cfg: &GiConfig,
    hit: &(dyn Fn(&Ray) -> Option<(u32, f32)> + Sync),
    key: Option<&(dyn Fn(&Ray) -> u64 + Sync)>,
) -> (Vec<Vec3>, FluxBalance) {
    let (e, bal) = trace_photons_sided(scene, lights, cfg, hit, key);
    (e.front, bal)
}

/// Photon irradiance per vertex, split by the side a photon arrived from: `front` when it
/// came from the side the vertex normal faces (`GiScene::front_sides`), `back` otherwise.
/// The direct term is computed on the front side only, so `front` is the indirect term
/// that goes with it; `back` is seen only by gather rays
/// arriving from behind (the rim of a box under the floor's plane).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SidedIrradiance {
    /// Irradiance on the side of the vertex normal.
    pub front: Vec<Vec3>,
    /// Irradiance on the other side.
    pub back: Vec<Vec3>,
}

/// [`trace_photons_ordered`] with both sides' deposits.
pub fn trace_photons_sided(
    scene: &GiScene,
    lights: &[usize],
    cfg: &GiConfig,
    hit: &(dyn Fn(&Ray) -> Option<(u32, f32)> + Sync),
    key: Option<&(dyn Fn(&Ray) -> u64 + Sync)>,
) -> (SidedIrradiance, FluxBalance) {
    trace_photons_into(scene, lights, cfg, hit, key, &vertex_slots(scene))
}

/// The vertices as deposit slots: the hit triangle's vertices with barycentric weights, on
/// the side [`GiScene::front_sides`] gives each; kernel area a third of the adjacent
/// triangles' area.
pub(crate) fn vertex_slots(scene: &GiScene) -> DepositSlots<'_> {
    let mut area = vec![0.0f64; scene.positions.len()];
    for t in 0..scene.triangles.len() {
        let a = scene.area_normal(t).0 as f64 / 3.0;
        for &v in &scene.triangles[t] {
            area[v as usize] += a;
        }
    }
    DepositSlots {
        area,
        slots: Box::new(move |tri, w, front| {
            let t = scene.triangles[tri as usize];
            std::array::from_fn(|q| (t[q] as usize, w[q], usize::from(front & (1 << q) == 0)))
        }),
    }
}

/// Where a photon deposit goes: per deposit (hit triangle, its barycentrics there, the
/// front bits of [`GiScene::front_sides`]) three `(slot, weight, side)` (side 0 front,
/// 1 back), and per slot the integral of its kernel (area), which turns the summed flux
/// into irradiance. The vertices' slots are the hit triangle's vertices with barycentric
/// weights (a hat kernel, a third of the adjacent triangles' area); a lightmap's are its
/// texels ([`crate::lightmap`]).
pub(crate) struct DepositSlots<'a> {
    pub area: Vec<f64>,
    #[allow(clippy::type_complexity)]
    pub slots: Box<dyn Fn(u32, [f32; 3], u8) -> [(usize, f32, usize); 3] + Sync + 'a>,
}

/// Photon tracing (as [`trace_photons_sided`]) with the deposits summed into `slots`.
pub(crate) fn trace_photons_into(
    scene: &GiScene,
    lights: &[usize],
    cfg: &GiConfig,
    hit: &(dyn Fn(&Ray) -> Option<(u32, f32)> + Sync),
    key: Option<&(dyn Fn(&Ray) -> u64 + Sync)>,
    slots: &DepositSlots<'_>,
) -> (SidedIrradiance, FluxBalance) {
    let nv = slots.area.len();
    let mut bal = FluxBalance::default();
    if lights.is_empty() || cfg.photons == 0 {
        let zero = vec![Vec3::ZERO; nv];
        return (
            SidedIrradiance {
                front: zero.clone(),
                back: zero,
            },
            bal,
        );
    }
    // Light selection by power luminance.
    let power: Vec<DVec3> = lights
        .iter()
        .map(|&l| {
            scene.emission[l].as_dvec3() * scene.area_normal(l).0 as f64 * std::f64::consts::PI
        })
        .collect();
    let lum = |c: DVec3| c.x + c.y + c.z;
    let total: f64 = power.iter().map(|&p| lum(p)).sum();
    let mut cdf = Vec::with_capacity(lights.len());
    let mut acc = 0.0;
    for &p in &power {
        acc += lum(p) / total;
        cdf.push(acc);
    }
    // The sums are formed per `CHUNK` photons in photon order and the chunks added in
    // order: bit for bit the sums of the chunked loop this replaced (whose 5 chunks of 4096
    // photons kept one of two threads idle a third of the time).
    const CHUNK: u32 = 4096;
    const TASK: usize = 256;
    const PHOTON_STREAM: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut live: Vec<Photon> = (0..cfg.photons)
        .into_par_iter()
        .with_min_len(TASK)
        .map(|i| {
            let mut rng = Rng::for_item(cfg.seed ^ PHOTON_STREAM, u64::from(i));
            let u = rng.uniform_f32() as f64;
            let k = cdf.partition_point(|&x| x < u).min(lights.len() - 1);
            let pk = if k == 0 { cdf[0] } else { cdf[k] - cdf[k - 1] };
            let flux = power[k] / (pk * f64::from(cfg.photons));
            let l = lights[k];
            let q = scene.tri(l);
            let (_, nl) = scene.area_normal(l);
            let x = sample_triangle(q, rng.uniform_vec2());
            let d = Frame::from_normal(nl).to_world(prt_geom::sampling::sample_cosine_hemisphere(
                rng.uniform_vec2(),
            ));
            Photon {
                id: i,
                rng,
                flux,
                ray: Ray::new(x + nl * cfg.eps, d),
                bounce: 0,
            }
        })
        .collect();
    let mut events: Vec<Vec<Event>> = live
        .iter()
        .map(|p| {
            let mut v = Vec::with_capacity(4);
            v.push(Event::Emitted(p.flux));
            v
        })
        .collect();
    while !live.is_empty() {
        if let Some(key) = key {
            let mut keyed: Vec<(u64, Photon)> = live
                .into_par_iter()
                .with_min_len(TASK)
                .map(|p| (key(&p.ray), p))
                .collect();
            keyed.par_sort_unstable_by_key(|(k, p)| (*k, p.id));
            live = keyed.into_iter().map(|(_, p)| p).collect();
        }
        let stepped: Vec<(u32, Event, Option<Photon>)> = live
            .into_par_iter()
            .with_min_len(TASK)
            .map(|mut ph| {
                let Some((tri, t)) = hit(&ph.ray) else {
                    return (ph.id, Event::Escaped(ph.flux), None);
                };
                let tri = tri as usize;
                let p = ph.ray.at(t);
                let ev = if ph.bounce == 0 {
                    Event::FirstHit(ph.flux)
                } else {
                    let front = scene.front_sides(tri, ph.ray.dir);
                    Event::Deposited(ph.flux, tri as u32, barycentrics(scene.tri(tri), p), front)
                };
                let rho = scene.albedo[tri].as_dvec3();
                let q_surv = rho.max_element().min(1.0);
                if ph.bounce == cfg.max_bounces || q_surv <= 0.0 || ph.rng.uniform_f64() >= q_surv {
                    return (ph.id, ev, None);
                }
                ph.flux *= rho / q_surv;
                let (_, mut n) = scene.area_normal(tri);
                if n.dot(ph.ray.dir) > 0.0 {
                    n = -n;
                }
                let d = Frame::from_normal(n).to_world(
                    prt_geom::sampling::sample_cosine_hemisphere(ph.rng.uniform_vec2()),
                );
                ph.ray = Ray::new(p + n * cfg.eps, d);
                ph.bounce += 1;
                (ph.id, ev, Some(ph))
            })
            .collect();
        live = Vec::with_capacity(stepped.len());
        for (id, ev, next) in stepped {
            events[id as usize].push(ev);
            if let Some(p) = next {
                live.push(p);
            }
        }
    }
    let tasks = events;
    // Per vertex: [front, back].
    let mut dep = vec![[DVec3::ZERO; 2]; nv];
    for chunk in tasks.chunks(CHUNK as usize) {
        let mut d = vec![[DVec3::ZERO; 2]; nv];
        let mut b = FluxBalance::default();
        for e in chunk.iter().flatten() {
            match *e {
                Event::Emitted(f) => b.emitted += f,
                Event::FirstHit(f) => b.first_hit += f,
                Event::Escaped(f) => b.escaped += f,
                Event::Deposited(f, tri, w, front) => {
                    b.deposited += f;
                    for (v, wv, side) in (slots.slots)(tri, w, front) {
                        d[v][side] += f * f64::from(wv);
                    }
                }
            }
        }
        for (a, x) in dep.iter_mut().zip(d) {
            a[0] += x[0];
            a[1] += x[1];
        }
        bal.emitted += b.emitted;
        bal.first_hit += b.first_hit;
        bal.deposited += b.deposited;
        bal.escaped += b.escaped;
    }
    let side = |s: usize| -> Vec<Vec3> {
        dep.iter()
            .zip(&slots.area)
            .map(|(d, &a)| {
                if a > 0.0 {
                    (d[s] / a).as_vec3()
                } else {
                    Vec3::ZERO
                }
            })
            .collect()
    };
    (
        SidedIrradiance {
            front: side(0),
            back: side(1),
        },
        bal,
    )
}

/// What one photon did, in order (see [`trace_photons`]).
#[derive(Clone, Copy)]
enum Event {
    /// Left its light with this flux.
    Emitted(DVec3),
    /// Arrived at its first hit (direct light, not deposited).
    FirstHit(DVec3),
    /// Deposited onto the vertices of a triangle with these weights, on the front side of
    /// the vertices whose bit is set ([`SidedIrradiance`]).
    Deposited(DVec3, u32, [f32; 3], u8),
    /// Left the scene.
    Escaped(DVec3),
}

/// Barycentric weights of `p` (on the triangle's plane) in triangle `q`, clamped to ≥ 0 and
/// renormalised.
fn barycentrics(q: [Vec3; 3], p: Vec3) -> [f32; 3] {
    let (a, b, c) = (Vec3A::from(q[0]), Vec3A::from(q[1]), Vec3A::from(q[2]));
    let p = Vec3A::from(p);
    let n = (b - a).cross(c - a);
    let nn = n.length_squared();
    if nn == 0.0 {
        return [1.0 / 3.0; 3];
    }
    let w1 = ((p - a).cross(c - a)).dot(n) / nn;
    let w2 = ((b - a).cross(p - a)).dot(n) / nn;
    let w = [(1.0 - w1 - w2).max(0.0), w1.max(0.0), w2.max(0.0)];
    let s = w[0] + w[1] + w[2];
    if s > 0.0 {
        w.map(|x| x / s)
    } else {
        [1.0 / 3.0; 3]
    }
}
