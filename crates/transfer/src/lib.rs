//! Classic precomputed radiance transfer (Sloan, Kautz, Snyder 2002, "Precomputed radiance
//! transfer for real-time rendering in dynamic, low-frequency lighting environments").
//!
//! A diffuse vertex `p` with normal `n` reflects, under distant lighting `L(ω)`, the radiance
//! `ρ/π · ∫ L(ω) V_p(ω) max(n·ω, 0) dω`. Projecting `L` onto SH (`L ≈ Σ L_i y_i`) turns the
//! integral into a dot product with the **transfer vector**
//! `T_p,i = 1/π ∫ V_p(ω) max(n·ω, 0) y_i(ω) dω` (SKS 2002 eq. 8 without ρ; eq. 7 for the
//! unshadowed case with `V ≡ 1`). This crate stores `T_p` so that `T_p · L` is the irradiance
//! over π at `p`, i.e. the outgoing radiance for albedo 1; [`shade_vertices`] multiplies by the
//! bake's albedo.
//!
//! Three kinds ([`TransferKind`]):
//! - **Unshadowed**: exact, the clamped-cosine zonal harmonic rotated to `n`
//!   ([`unshadowed_transfer`]; Ramamoorthi & Hanrahan 2001, Sloan–Luna–Snyder 2005 eq. 4).
//! - **Shadowed**: Monte Carlo over `n_samples` directions per vertex, visibility by
//!   ray casting (`prt-accel`) from the vertex offset along its normal.
//! - **Interreflected** with `k` bounces (SKS 2002 §5, eq. 9–10): the shadowed pass also
//!   records, for every blocked direction, the closest hit (triangle and barycentrics). Bounce
//!   `b` gathers `T^b_p = ρ/π ∫ (1 − V_p(ω)) T^{b−1}_{q(ω)} max(n·ω, 0) dω`, where
//!   `T^{b−1}_q` is interpolated from the hit triangle's vertices; the result is
//!   `T^0 + T^1 + … + T^k`. Back-face hits (the hit's interpolated normal faces away from
//!   the ray's origin) gather nothing.
//!
//! Directions are Hammersley points with a per-vertex Cranley–Patterson shift drawn from
//! `Rng::for_item(seed, vertex)`, warped to the cosine-weighted hemisphere or the uniform
//! sphere ([`SampleDistribution`]). Every vertex owns its samples and accumulates in `f64`
//! in sample order, so a bake is bit-identical at any thread count.
//!
//! Entry points: [`bake_transfer`] / [`bake_transfer_with_progress`] → [`TransferBake`];
//! [`interreflect`] (bounces over a given direct term); [`relight`], [`shade_vertices`],
//! [`rotate_light`], [`shade_vertices_rotated`]. A ground is
//! [`prt_scene::ground_grid_under`] appended to the mesh ([`TriangleMesh::append`]).
//!
//! What this crate does not do: no IO, no glossy transfer matrices, no RGB albedo in the
//! interreflected bounces (one scalar albedo per bake), no compression (see `allfreq`).

use std::sync::atomic::{AtomicUsize, Ordering};

use glam::{Mat3, Vec3};
use prt_accel::Bvh;
use prt_geom::{Frame, Ray, Rng, lowdisc, sampling};
use prt_scene::TriangleMesh;
use prt_sh::{MAX_COEFFS, ShLight, ShRotation, n_coeffs};
use rayon::prelude::*;

/// Which transfer to bake.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransferKind {
    /// No visibility: the clamped cosine about the normal (exact, no sampling).
    Unshadowed,
    /// Self-shadowing by ray casting.
    Shadowed,
    /// Self-shadowing plus `n_bounces` diffuse interreflection bounces.
    Interreflected {
        /// Number of bounces `k` (0 gives the shadowed transfer).
        n_bounces: u32,
    },
}

impl TransferKind {
    /// Short lower-case name (`unshadowed`, `shadowed`, `interreflected`).
    pub fn name(&self) -> &'static str {
        match self {
            TransferKind::Unshadowed => "unshadowed",
            TransferKind::Shadowed => "shadowed",
            TransferKind::Interreflected { .. } => "interreflected",
        }
    }
}

/// How sample directions are distributed around each vertex.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SampleDistribution {
    /// Cosine-weighted hemisphere about the vertex normal (importance sampling of the
    /// clamped cosine; every sample counts).
    #[default]
    Cosine,
    /// Uniform over the whole sphere, as in SKS 2002 (half the samples fall below the horizon).
    UniformSphere,
}

/// Parameters of a transfer bake.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TransferConfig {
    /// SH band count, `1..=8`.
    pub n_bands: usize,
    /// What to bake.
    pub kind: TransferKind,
    /// Ray samples per vertex (shadowed and interreflected).
    pub n_samples: u32,
    /// Seed of the per-vertex sample streams.
    pub seed: u64,
    /// Direction distribution.
    pub distribution: SampleDistribution,
    /// Diffuse albedo of the mesh: scales the bounces and [`shade_vertices`].
    pub albedo: f32,
    /// Distance ray origins are moved along the vertex normal; `None` is
    /// [`TriangleMesh::ray_offset`] of the mesh.
    pub ray_offset: Option<f32>,
}

impl Default for TransferConfig {
    fn default() -> Self {
        Self {
            n_bands: 4,
            kind: TransferKind::Shadowed,
            n_samples: 256,
            seed: 0,
            distribution: SampleDistribution::Cosine,
            albedo: 0.7,
            ray_offset: None,
        }
    }
}

/// Per-vertex transfer vectors.
#[derive(Clone, Debug, PartialEq)]
pub struct TransferBake {
    /// SH band count.
    pub n_bands: usize,
    /// What was baked.
    pub kind: TransferKind,
    /// Albedo used for the bounces and by [`shade_vertices`].
    pub albedo: f32,
    /// `n_vertices × n_bands²` coefficients, vertex-major: `T_p · L` is irradiance / π.
    pub vectors: Vec<f32>,
}

impl TransferBake {
    /// Coefficients per vertex, `n_bands²`.
    pub fn n_coeffs(&self) -> usize {
        n_coeffs(self.n_bands)
    }

    /// Number of vertices.
    pub fn n_vertices(&self) -> usize {
        self.vectors.len().checked_div(self.n_coeffs()).unwrap_or(0)
    }

    /// The transfer vector of vertex `v`.
    pub fn vector(&self, v: usize) -> &[f32] {
        let nc = self.n_coeffs();
        &self.vectors[v * nc..(v + 1) * nc]
    }
}

/// The exact unshadowed transfer of a vertex with unit normal `normal`: the clamped cosine
/// zonal harmonic divided by π and rotated to `normal` (writes `n_bands²` values).
pub fn unshadowed_transfer(n_bands: usize, normal: Vec3, out: &mut [f32]) {
    let zh: Vec<f32> = prt_sh::clamped_cosine_zh(n_bands)
        .iter()
        .map(|&h| (h / std::f64::consts::PI) as f32)
        .collect();
    prt_sh::rotate_zonal(&zh, normal.to_array(), out);
}

/// Bakes transfer vectors for every vertex of `mesh` (see the crate docs).
///
/// Precondition: `accel` was built from `mesh.positions` and `mesh.triangles` (so hit
/// triangle indices refer to `mesh.triangles`); `1 ≤ config.n_bands ≤ 8`.
pub fn bake_transfer(mesh: &TriangleMesh, accel: &Bvh, config: &TransferConfig) -> TransferBake {
    bake_transfer_with_progress(mesh, accel, config, &|_, _| {})
}

/// [`bake_transfer`] reporting `(done, total)` work units (vertex passes) as it goes; the
/// callback is called from worker threads.
pub fn bake_transfer_with_progress(
    mesh: &TriangleMesh,
    accel: &Bvh,
    config: &TransferConfig,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> TransferBake {
    check_preconditions(mesh, accel, config);
    let nv = mesh.n_vertices();
    let nc = n_coeffs(config.n_bands);
    match config.kind {
        TransferKind::Unshadowed => {
            let mut vectors = vec![0.0f32; nv * nc];
            vectors
                .par_chunks_mut(nc)
                .zip(&mesh.normals)
                .for_each(|(out, &n)| unshadowed_transfer(config.n_bands, n, out));
            progress(nv, nv);
            TransferBake {
                n_bands: config.n_bands,
                kind: config.kind,
                albedo: config.albedo,
                vectors,
            }
        }
        TransferKind::Shadowed => {
            let counter = Counter::new(nv, progress);
            let pass = gather_pass(mesh, accel, config, false, &counter);
            TransferBake {
                n_bands: config.n_bands,
                kind: config.kind,
                albedo: config.albedo,
                vectors: pass.direct,
            }
        }
        TransferKind::Interreflected { n_bounces } => {
            let counter = Counter::new(nv * (1 + n_bounces as usize), progress);
            let pass = gather_pass(mesh, accel, config, true, &counter);
            let vectors = bounce(
                mesh,
                &pass.hits,
                &pass.direct,
                nc,
                n_bounces,
                config.albedo,
                &counter,
            );
            TransferBake {
                n_bands: config.n_bands,
                kind: config.kind,
                albedo: config.albedo,
                vectors,
            }
        }
    }
}

/// Adds `n_bounces` interreflection bounces (SKS 2002 eq. 10) to a given direct term:
/// the bounces gather `direct` (not the shadowed transfer) at the hit points, so `direct`
/// acts as the first light source. With `direct` = unshadowed transfer inside a closed
/// surface this is the furnace of emitting walls, whose `k`-bounce answer is `Σ_{i≤k} aⁱ`.
///
/// Uses `config.n_samples`, `seed`, `distribution`, `albedo` and `ray_offset`; the result has
/// `direct.n_bands` bands and kind `Interreflected { n_bounces }`.
pub fn interreflect(
    mesh: &TriangleMesh,
    accel: &Bvh,
    direct: &TransferBake,
    config: &TransferConfig,
    n_bounces: u32,
) -> TransferBake {
    let config = TransferConfig {
        n_bands: direct.n_bands,
        ..*config
    };
    check_preconditions(mesh, accel, &config);
    assert_eq!(
        direct.n_vertices(),
        mesh.n_vertices(),
        "direct bake is for another mesh"
    );
    let nv = mesh.n_vertices();
    let nc = n_coeffs(config.n_bands);
    let quiet = |_: usize, _: usize| {};
    let counter = Counter::new(nv * (1 + n_bounces as usize), &quiet);
    let pass = gather_pass(mesh, accel, &config, true, &counter);
    let vectors = bounce(
        mesh,
        &pass.hits,
        &direct.vectors,
        nc,
        n_bounces,
        config.albedo,
        &counter,
    );
    TransferBake {
        n_bands: config.n_bands,
        kind: TransferKind::Interreflected { n_bounces },
        albedo: config.albedo,
        vectors,
    }
}

fn check_preconditions(mesh: &TriangleMesh, accel: &Bvh, config: &TransferConfig) {
    assert!(
        (1..=prt_sh::MAX_BANDS).contains(&config.n_bands),
        "n_bands must be in 1..=8, got {}",
        config.n_bands
    );
    assert_eq!(
        mesh.normals.len(),
        mesh.positions.len(),
        "mesh needs one normal per vertex"
    );
    if !matches!(config.kind, TransferKind::Unshadowed) {
        assert!(config.n_samples > 0, "n_samples must be positive");
        assert!(
            accel.n_triangles() == mesh.n_triangles() || accel.n_triangles() == 0,
            "accel scene has {} triangles but the mesh has {}: build it from the same mesh",
            accel.n_triangles(),
            mesh.n_triangles()
        );
    }
}

/// Thread-safe progress counter reporting roughly every 1 % of the work.
struct Counter<'a> {
    done: AtomicUsize,
    total: usize,
    step: usize,
    callback: &'a (dyn Fn(usize, usize) + Sync),
}

impl<'a> Counter<'a> {
    fn new(total: usize, callback: &'a (dyn Fn(usize, usize) + Sync)) -> Self {
        Self {
            done: AtomicUsize::new(0),
            total,
            step: (total / 100).max(1),
            callback,
        }
    }

    fn add(&self, n: usize) {
        let before = self.done.fetch_add(n, Ordering::Relaxed);
        let after = before + n;
        if after / self.step != before / self.step || after == self.total {
            (self.callback)(after.min(self.total), self.total);
        }
    }
}

/// A blocked sample direction whose closest hit is a front face: where to gather from.
#[derive(Clone, Copy, Debug)]
struct GatherHit {
    tri: u32,
    u: f32,
    v: f32,
    /// Monte Carlo weight of the sample (`1/N` for cosine sampling).
    weight: f32,
}

struct Pass {
    direct: Vec<f32>,
    hits: Vec<Vec<GatherHit>>,
}

/// Vertices per rayon task: enough rays (≥ 16k at 256 samples) to amortise scheduling.
const VERTEX_CHUNK: usize = 64;

/// The per-vertex sample directions (world space) and their weights for the estimator
/// `T ≈ Σ_s w_s V(ω_s) y(ω_s)` of `1/π ∫ V max(n·ω,0) y dω`; samples with zero weight are skipped.
fn for_each_sample(
    config: &TransferConfig,
    vertex: usize,
    normal: Vec3,
    mut f: impl FnMut(Vec3, f32),
) {
    let n = config.n_samples;
    let mut rng = Rng::for_item(config.seed, vertex as u64);
    let offset = rng.uniform_vec2();
    let frame = Frame::from_normal(normal);
    for s in 0..n {
        let u = lowdisc::cranley_patterson(lowdisc::hammersley(s, n), offset);
        match config.distribution {
            SampleDistribution::Cosine => {
                // pdf = cos/π, so the weight (cos/π)/(pdf N) is 1/N.
                let local = sampling::sample_cosine_hemisphere(u);
                if local.z <= 0.0 {
                    continue;
                }
                f(frame.to_world(local).normalize(), 1.0 / n as f32);
            }
            SampleDistribution::UniformSphere => {
                // pdf = 1/(4π): weight (cos/π)·4π/N = 4 cos / N.
                let w = sampling::sample_uniform_sphere(u);
                let c = w.dot(normal);
                if c <= 0.0 {
                    continue;
                }
                f(w, 4.0 * c / n as f32);
            }
        }
    }
}

fn gather_pass(
    mesh: &TriangleMesh,
    accel: &Bvh,
    config: &TransferConfig,
    want_hits: bool,
    counter: &Counter<'_>,
) -> Pass {
    let nv = mesh.n_vertices();
    let nb = config.n_bands;
    let nc = n_coeffs(nb);
    let offset = config.ray_offset.unwrap_or_else(|| mesh.ray_offset());
    let mut direct = vec![0.0f32; nv * nc];
    let mut hits: Vec<Vec<GatherHit>> = if want_hits {
        vec![Vec::new(); nv]
    } else {
        Vec::new()
    };
    let process = |v: usize, out: &mut [f32], hit_list: Option<&mut Vec<GatherHit>>| {
        let n = mesh.normals[v];
        let origin = mesh.positions[v] + n * offset;
        let mut acc = [0.0f64; MAX_COEFFS];
        let mut y = [0.0f32; MAX_COEFFS];
        let mut list = Vec::new();
        for_each_sample(config, v, n, |dir, w| {
            let ray = Ray::new(origin, dir);
            let blocked = if want_hits {
                match accel.intersect(&ray, f32::INFINITY) {
                    Some(hit) => {
                        if faces_ray(mesh, &hit, dir) {
                            list.push(GatherHit {
                                tri: hit.prim_idx,
                                u: hit.uv.x,
                                v: hit.uv.y,
                                weight: w,
                            });
                        }
                        true
                    }
                    None => false,
                }
            } else {
                accel.occluded(&ray, f32::INFINITY)
            };
            if !blocked {
                prt_sh::eval_basis(nb, dir.to_array(), &mut y);
                for i in 0..nc {
                    acc[i] += f64::from(w) * f64::from(y[i]);
                }
            }
        });
        for i in 0..nc {
            out[i] = acc[i] as f32;
        }
        if let Some(h) = hit_list {
            list.shrink_to_fit();
            *h = list;
        }
    };
    if want_hits {
        direct
            .par_chunks_mut(nc * VERTEX_CHUNK)
            .zip(hits.par_chunks_mut(VERTEX_CHUNK))
            .enumerate()
            .for_each(|(c, (out, hl))| {
                for (k, (o, h)) in out.chunks_mut(nc).zip(hl.iter_mut()).enumerate() {
                    process(c * VERTEX_CHUNK + k, o, Some(h));
                }
                counter.add(hl.len());
            });
    } else {
        direct
            .par_chunks_mut(nc * VERTEX_CHUNK)
            .enumerate()
            .for_each(|(c, out)| {
                let n_here = out.len() / nc;
                for (k, o) in out.chunks_mut(nc).enumerate() {
                    process(c * VERTEX_CHUNK + k, o, None);
                }
                counter.add(n_here);
            });
    }
    Pass { direct, hits }
}

/// Whether the ray meets the front of the hit triangle: the geometric normal, oriented to
/// agree with the triangle's vertex normals (so meshes with either winding work), faces the
/// ray. The interpolated shading normal is not used: for grazing rays hitting a neighbouring
/// facet it often points along the ray although the facet is seen from the front.
fn faces_ray(mesh: &TriangleMesh, hit: &prt_accel::Hit, dir: Vec3) -> bool {
    let t = mesh.triangles[hit.prim_idx as usize];
    let n_sum: Vec3 = t.iter().map(|&i| mesh.normals[i as usize]).sum();
    let ng = if hit.normal.dot(n_sum) < 0.0 {
        -hit.normal
    } else {
        hit.normal
    };
    ng.dot(dir) < 0.0
}

/// SKS 2002 eq. 10: `T^b_p = ρ Σ_hits w · T^{b−1}(q)` (the 1/π and cosine are in `w`), summed
/// over `b = 0..=n_bounces` with `T^0 = direct`.
fn bounce(
    mesh: &TriangleMesh,
    hits: &[Vec<GatherHit>],
    direct: &[f32],
    nc: usize,
    n_bounces: u32,
    albedo: f32,
    counter: &Counter<'_>,
) -> Vec<f32> {
    let mut total: Vec<f64> = direct.iter().map(|&x| f64::from(x)).collect();
    let mut prev: Vec<f32> = direct.to_vec();
    for _ in 0..n_bounces {
        let mut next = vec![0.0f32; prev.len()];
        next.par_chunks_mut(nc * VERTEX_CHUNK)
            .enumerate()
            .for_each(|(c, out)| {
                let n_here = out.len() / nc;
                for (k, o) in out.chunks_mut(nc).enumerate() {
                    let v = c * VERTEX_CHUNK + k;
                    let mut acc = [0.0f64; MAX_COEFFS];
                    for h in &hits[v] {
                        let t = mesh.triangles[h.tri as usize];
                        let b = [1.0 - h.u - h.v, h.u, h.v];
                        for j in 0..3 {
                            let wj = f64::from(h.weight * b[j]);
                            let src = &prev[t[j] as usize * nc..(t[j] as usize + 1) * nc];
                            for i in 0..nc {
                                acc[i] += wj * f64::from(src[i]);
                            }
                        }
                    }
                    for i in 0..nc {
                        o[i] = (f64::from(albedo) * acc[i]) as f32;
                    }
                }
                counter.add(n_here);
            });
        for (t, &x) in total.iter_mut().zip(&next) {
            *t += f64::from(x);
        }
        prev = next;
    }
    total.into_iter().map(|x| x as f32).collect()
}

/// Per-vertex `T_p · L` for RGB light coefficients `light` (at least `n_bands²` of them;
/// extra bands are ignored): irradiance / π, the outgoing radiance for albedo 1.
pub fn relight(bake: &TransferBake, light: &ShLight) -> Vec<[f32; 3]> {
    shade_scaled(bake, light, 1.0)
}

/// Per-vertex outgoing radiance `ρ · T_p · L` for the bake's albedo `ρ` (see [`relight`]).
pub fn shade_vertices(bake: &TransferBake, light: &ShLight) -> Vec<[f32; 3]> {
    shade_scaled(bake, light, bake.albedo)
}

fn shade_scaled(bake: &TransferBake, light: &ShLight, scale: f32) -> Vec<[f32; 3]> {
    let nc = bake.n_coeffs();
    assert!(
        light.n_coeffs() >= nc,
        "light has {} coefficients, the bake needs {nc}",
        light.n_coeffs()
    );
    // Scale the light's channels once so the inner loops are plain dot products.
    let ch: [Vec<f32>; 3] =
        std::array::from_fn(|c| light.channel(c)[..nc].iter().map(|l| l * scale).collect());
    bake.vectors
        .par_chunks(nc)
        .map(|t| std::array::from_fn(|c| t.iter().zip(&ch[c]).map(|(a, b)| a * b).sum()))
        .collect()
}

/// The light rotated by `rotation` (the environment `L'(ω) = L(Rᵀω)`, as
/// `prt_envmap::rotate` with the same matrix), by Ivanic–Ruedenberg SH rotation.
pub fn rotate_light(light: &ShLight, rotation: Mat3) -> ShLight {
    // glam is column-major; ShRotation wants row-major rows.
    let r = rotation.transpose().to_cols_array_2d();
    light.rotated(&ShRotation::from_matrix_f32(light.n_bands(), r))
}

/// [`shade_vertices`] under the light rotated by `rotation` (see [`rotate_light`]).
pub fn shade_vertices_rotated(
    bake: &TransferBake,
    light: &ShLight,
    rotation: Mat3,
) -> Vec<[f32; 3]> {
    let rotated = rotate_light(&light.truncated(bake.n_bands), rotation);
    shade_vertices(bake, &rotated)
}
