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
//! Bakes run on the per-receiver driver of `prt-bake` (receiver `v` draws from
//! `Rng::for_item(seed, v)`, as before the driver existed), so a shadowed or unshadowed bake
//! can be split into shards ([`TransferConfig::shard`]) whose vectors, concatenated in shard
//! order, are bit-identical to the whole bake. Interreflected bakes gather from every vertex
//! and are not sharded.
//!
//! Entry points: [`bake_transfer`] → [`TransferBake`];
//! [`interreflect`] (bounces over a given direct term); [`relight`], [`shade_vertices`],
//! [`rotate_light`], [`shade_vertices_rotated`]. A ground is
//! [`prt_scene::ground_grid_under`] appended to the mesh ([`TriangleMesh::append`]).
//!
//! What this crate does not do: no IO, no glossy transfer matrices, no RGB albedo in the
//! interreflected bounces (one scalar albedo per bake), no compression (see `allfreq`).

use glam::{Mat3, Vec3};
use prt_accel::{Bvh, Occluder};
pub use prt_bake::Shard;
use prt_bake::{BakeSettings, Progress, Receivers, bake_items, bake_records};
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
    /// Which contiguous part of the vertices to bake ([`Shard::WHOLE`] by default);
    /// interreflected bakes need the whole mesh.
    pub shard: Shard,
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
            shard: Shard::WHOLE,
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
    /// Mesh index of the first vertex in `vectors` (0 unless the bake is a shard).
    pub first_vertex: usize,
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

/// Bakes transfer vectors for the vertices of `config.shard` of `mesh` (every vertex by
/// default; see the crate docs), reporting `(done, total)` work units (vertex passes) as it
/// goes from worker threads (`&prt_bake::no_progress` for none).
///
/// Preconditions: `accel` was built from `mesh.positions` and `mesh.triangles` (so hit
/// triangle indices refer to `mesh.triangles`); `1 ≤ config.n_bands ≤ 8`; interreflected
/// bakes use [`Shard::WHOLE`].
pub fn bake_transfer(
    mesh: &TriangleMesh,
    accel: &Bvh,
    config: &TransferConfig,
    progress: Progress<'_>,
) -> TransferBake {
    check_preconditions(mesh, accel.n_triangles(), config);
    let nv = mesh.n_vertices();
    let nc = n_coeffs(config.n_bands);
    let first_vertex = config.shard.range(nv).start;
    let done = |vectors| TransferBake {
        n_bands: config.n_bands,
        kind: config.kind,
        albedo: config.albedo,
        vectors,
        first_vertex,
    };
    match config.kind {
        TransferKind::Unshadowed => {
            let settings = settings(mesh, config);
            done(bake_records(
                &Receivers::from_mesh(mesh),
                &settings,
                nc,
                progress,
                |r, _, out| unshadowed_transfer(config.n_bands, r.normal, out),
            ))
        }
        TransferKind::Shadowed => done(shadowed_pass(mesh, accel, config, progress)),
        TransferKind::Interreflected { n_bounces } => {
            assert!(
                config.shard.is_whole(),
                "interreflected bakes gather from every vertex and cannot be sharded"
            );
            let total = nv * (1 + n_bounces as usize);
            let first = |d: usize, _: usize| progress(d, total);
            let pass = gather_pass(mesh, accel, config, &first);
            done(bounce(
                mesh,
                &pass.hits,
                &pass.direct,
                nc,
                n_bounces,
                config.albedo,
                &|d, _| progress(d, total),
            ))
        }
    }
}

/// The shadowed transfer (SKS 2002 eq. 8) of the vertices of `config.shard`, visibility
/// from any [`Occluder`].
pub fn bake_shadowed(
    mesh: &TriangleMesh,
    occluder: &dyn Occluder,
    config: &TransferConfig,
    progress: Progress<'_>,
) -> TransferBake {
    let config = TransferConfig {
        kind: TransferKind::Shadowed,
        ..*config
    };
    check_preconditions(mesh, mesh.n_triangles(), &config);
    TransferBake {
        n_bands: config.n_bands,
        kind: config.kind,
        albedo: config.albedo,
        vectors: shadowed_pass(mesh, occluder, &config, progress),
        first_vertex: config.shard.range(mesh.n_vertices()).start,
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
    check_preconditions(mesh, accel.n_triangles(), &config);
    assert_eq!(
        direct.n_vertices(),
        mesh.n_vertices(),
        "direct bake is for another mesh"
    );
    let nc = n_coeffs(config.n_bands);
    let whole = TransferConfig {
        shard: Shard::WHOLE,
        ..config
    };
    let pass = gather_pass(mesh, accel, &whole, &prt_bake::no_progress);
    let vectors = bounce(
        mesh,
        &pass.hits,
        &direct.vectors,
        nc,
        n_bounces,
        config.albedo,
        &prt_bake::no_progress,
    );
    TransferBake {
        n_bands: config.n_bands,
        kind: TransferKind::Interreflected { n_bounces },
        albedo: config.albedo,
        vectors,
        first_vertex: 0,
    }
}

fn check_preconditions(mesh: &TriangleMesh, accel_triangles: usize, config: &TransferConfig) {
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
            accel_triangles == mesh.n_triangles() || accel_triangles == 0,
            "accel scene has {} triangles but the mesh has {}: build it from the same mesh",
            accel_triangles,
            mesh.n_triangles()
        );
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

/// The driver settings of a bake: samples, seed, offset (the mesh's rule by default), shard.
fn settings(mesh: &TriangleMesh, config: &TransferConfig) -> BakeSettings {
    BakeSettings {
        n_samples: config.n_samples,
        seed: config.seed,
        ray_offset: config.ray_offset.unwrap_or_else(|| mesh.ray_offset()),
        shard: config.shard,
    }
}

/// The per-vertex sample directions (world space) and their weights for the estimator
/// `T ≈ Σ_s w_s V(ω_s) y(ω_s)` of `1/π ∫ V max(n·ω,0) y dω`; samples with zero weight are skipped.
fn for_each_sample(
    config: &TransferConfig,
    rng: &mut Rng,
    normal: Vec3,
    mut f: impl FnMut(Vec3, f32),
) {
    let n = config.n_samples;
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

/// Adds `w · y(dir)` to `acc` (the estimator of the crate docs).
fn accumulate(nb: usize, dir: Vec3, w: f32, acc: &mut [f64; MAX_COEFFS]) {
    let mut y = [0.0f32; MAX_COEFFS];
    prt_sh::eval_basis(nb, dir.to_array(), &mut y);
    for i in 0..n_coeffs(nb) {
        acc[i] += f64::from(w) * f64::from(y[i]);
    }
}

/// The shadowed transfer of the shard's vertices: any-hit visibility only.
fn shadowed_pass(
    mesh: &TriangleMesh,
    occluder: &dyn Occluder,
    config: &TransferConfig,
    progress: Progress<'_>,
) -> Vec<f32> {
    let nb = config.n_bands;
    let nc = n_coeffs(nb);
    let settings = settings(mesh, config);
    bake_records(
        &Receivers::from_mesh(mesh),
        &settings,
        nc,
        progress,
        |r, rng, out| {
            let mut acc = [0.0f64; MAX_COEFFS];
            for_each_sample(config, rng, r.normal, |dir, w| {
                if !occluder.occluded(&Ray::new(r.origin, dir), f32::INFINITY) {
                    accumulate(nb, dir, w, &mut acc);
                }
            });
            for i in 0..nc {
                out[i] = acc[i] as f32;
            }
        },
    )
}

/// The shadowed transfer of every vertex plus, per vertex, its front-face gather hits.
fn gather_pass(
    mesh: &TriangleMesh,
    accel: &Bvh,
    config: &TransferConfig,
    progress: Progress<'_>,
) -> Pass {
    let nb = config.n_bands;
    let nc = n_coeffs(nb);
    let settings = settings(mesh, config);
    let per_vertex = bake_items(
        &Receivers::from_mesh(mesh),
        &settings,
        progress,
        |r, rng| {
            let mut acc = [0.0f64; MAX_COEFFS];
            let mut list = Vec::new();
            for_each_sample(config, rng, r.normal, |dir, w| {
                match accel.intersect(&Ray::new(r.origin, dir), f32::INFINITY) {
                    Some(hit) => {
                        if faces_ray(mesh, &hit, dir) {
                            list.push(GatherHit {
                                tri: hit.prim_idx,
                                u: hit.uv.x,
                                v: hit.uv.y,
                                weight: w,
                            });
                        }
                    }
                    None => accumulate(nb, dir, w, &mut acc),
                }
            });
            list.shrink_to_fit();
            let record: Vec<f32> = acc[..nc].iter().map(|&x| x as f32).collect();
            (record, list)
        },
    );
    let mut direct = Vec::with_capacity(per_vertex.len() * nc);
    let mut hits = Vec::with_capacity(per_vertex.len());
    for (record, list) in per_vertex {
        direct.extend_from_slice(&record);
        hits.push(list);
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
    progress: Progress<'_>,
) -> Vec<f32> {
    let nv = mesh.n_vertices();
    let receivers = Receivers::from_mesh(mesh);
    let mut total: Vec<f64> = direct.iter().map(|&x| f64::from(x)).collect();
    let mut prev: Vec<f32> = direct.to_vec();
    for b in 0..n_bounces as usize {
        let done_before = nv * (1 + b);
        let report = |d: usize, _: usize| progress(done_before + d, 0);
        let next = bake_records(
            &receivers,
            &BakeSettings::default(),
            nc,
            &report,
            |r, _, o: &mut [f32]| {
                let mut acc = [0.0f64; MAX_COEFFS];
                for h in &hits[r.index] {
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
            },
        );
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
