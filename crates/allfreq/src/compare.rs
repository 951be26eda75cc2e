//! The accuracy comparison of issue 12: per-vertex shading of a white Lambertian receiver
//! (irradiance / π) under a real environment map, by all-frequency relighting and by
//! shadowed SH-PRT (`prt_transfer`, 4 and 6 bands), each against the path-traced reference
//! of `prt shade-vertices --method reference-shadowed` (`prt_render::vertex_radiance`,
//! multiple importance sampling, 8,192 samples by default).
//!
//! **Metric.** Relative RMS over the compared vertices and the three channels:
//! `‖x − r‖₂ / ‖r‖₂` (a single number per method, dominated by the bright vertices, as an
//! image RMSE would be). The reference's own noise is estimated from a second reference
//! with another seed: `‖r₁ − r₀‖₂ / (√2 ‖r₀‖₂)` is the noise of one.
//!
//! **What each method approximates.** All-frequency: the lighting by 6·N² cube texels
//! (box-filtered, `CubeLighting::from_latlong`), visibility by 2×2 rays per texel, and the
//! cosine by its mean over each of the 64 local bins. SH-PRT: the lighting and the
//! transfer by `n²` SH coefficients (unwindowed projection), the transfer by
//! `sh_samples` cosine-weighted rays. Both see the same mesh, normals and ray offset
//! (`TriangleMesh::ray_offset`).

use std::time::Instant;

use glam::{Mat3, Vec3};
use prt_accel::Bvh;
use prt_bake::{Receivers, Shard};
use prt_render::{EnvLight, PathTracerInputs, VertexConfig, VertexLighting};
use prt_scene::{EnvironmentMap, Material, MaterialKind, TriangleMesh};

use crate::{
    AllFreqConfig, BiclusterConfig, CubeBasis, CubeLighting, RelightScratch, bake_transfer,
    bicluster, relight_biclustered, responses, shade, transfer_matrix,
};

/// Settings of [`compare_lambert`].
#[derive(Clone, Debug, PartialEq)]
pub struct CompareConfig {
    /// Samples per vertex of the path-traced reference (8,192 in the issue).
    pub reference_samples: u32,
    /// Seed of the reference (the noise estimate uses `seed + 1`).
    pub seed: u64,
    /// Estimate the reference noise with a second reference (doubles its cost).
    pub estimate_noise: bool,
    /// SH band counts of the SH-PRT baselines (each `1..=8`).
    pub sh_bands: Vec<usize>,
    /// Ray samples per vertex of the SH-PRT bakes.
    pub sh_samples: u32,
    /// Cube-map edge N of the all-frequency lighting (32: the dissertation's 6×32×32).
    pub face_size: u32,
    /// Bilinear samples per cube texel axis when resampling the map.
    pub env_supersample: u32,
    /// Compare the first `⌊n / vertex_fraction⌋` vertices only (1: all), to bound test time;
    /// every method still sees the whole mesh as occluder.
    pub vertex_fraction: u32,
}

impl Default for CompareConfig {
    fn default() -> Self {
        CompareConfig {
            reference_samples: 8192,
            seed: 0,
            estimate_noise: true,
            sh_bands: vec![4, 6],
            sh_samples: 2048,
            face_size: crate::DEFAULT_FACE_SIZE,
            env_supersample: 8,
            vertex_fraction: 1,
        }
    }
}

/// One method's error against the reference.
#[derive(Clone, Debug, PartialEq)]
pub struct MethodError {
    /// Short name (`allfreq 6x32x32`, `SH-PRT 6 bands`).
    pub name: String,
    /// `‖x − r‖₂ / ‖r‖₂` over vertices and channels.
    pub rel_rms: f64,
    /// RMS over vertices of the per-vertex relative error `‖x_v − r_v‖ / ‖r_v‖` (RGB
    /// norms; vertices with a black reference skipped): weighs shadowed vertices as much
    /// as lit ones.
    pub rel_rms_vertex: f64,
    /// Mean absolute error over vertices and channels (radiance units of the map).
    pub mean_abs: f64,
    /// Wall-clock seconds of its precomputation (bake, matrix, biclustering).
    pub precompute_s: f64,
    /// Wall-clock seconds of one relighting (with shading) of the compared vertices.
    pub relight_s: f64,
}

/// What [`compare_lambert`] measured.
#[derive(Clone, Debug, PartialEq)]
pub struct CompareReport {
    /// Vertices compared.
    pub n_vertices: usize,
    /// Mean of the reference over vertices and channels.
    pub reference_mean: f64,
    /// Estimated relative RMS noise of the reference (NaN when not estimated).
    pub reference_noise: f64,
    /// Seconds of the reference (both seeds when the noise is estimated).
    pub reference_s: f64,
    /// All-frequency first, then SH-PRT per band count.
    pub methods: Vec<MethodError>,
}

/// RMS over vertices of `‖x_v − r_v‖ / ‖r_v‖` (vertices with `r_v = 0` skipped).
pub fn vertex_relative_rms(x: &[[f32; 3]], r: &[[f32; 3]]) -> f64 {
    let (mut acc, mut n) = (0.0f64, 0usize);
    for (a, b) in x.iter().zip(r) {
        let (mut e2, mut r2) = (0.0f64, 0.0f64);
        for c in 0..3 {
            e2 += (f64::from(a[c]) - f64::from(b[c])).powi(2);
            r2 += f64::from(b[c]).powi(2);
        }
        if r2 > 0.0 {
            acc += e2 / r2;
            n += 1;
        }
    }
    (acc / n.max(1) as f64).sqrt()
}

/// `‖x − r‖₂ / ‖r‖₂` and the mean absolute error.
pub fn relative_rms(x: &[[f32; 3]], r: &[[f32; 3]]) -> (f64, f64) {
    assert_eq!(x.len(), r.len(), "compared arrays differ in length");
    let (mut e2, mut r2, mut ea) = (0.0f64, 0.0f64, 0.0f64);
    for (a, b) in x.iter().zip(r) {
        for c in 0..3 {
            let d = f64::from(a[c]) - f64::from(b[c]);
            e2 += d * d;
            r2 += f64::from(b[c]).powi(2);
            ea += d.abs();
        }
    }
    (
        (e2 / r2.max(f64::MIN_POSITIVE)).sqrt(),
        ea / (3 * x.len().max(1)) as f64,
    )
}

/// The path-traced reference of the first `n` vertices (`prt shade-vertices --method
/// reference-shadowed --albedo 1 --samples S --seed seed`).
pub fn reference_lambert(
    mesh: &TriangleMesh,
    accel: &Bvh,
    env: &EnvLight,
    n: usize,
    samples: u32,
    seed: u64,
) -> Vec<[f32; 3]> {
    let materials = [Material {
        albedo: Vec3::ONE,
        kind: MaterialKind::Diffuse,
        ..Material::default()
    }];
    let inputs = PathTracerInputs {
        mesh,
        accel,
        materials: &materials,
        triangle_materials: &[],
        env,
    };
    let config = VertexConfig {
        lighting: VertexLighting::Shadowed,
        n_samples: samples,
        seed,
        ray_offset: Some(mesh.ray_offset()),
    };
    prt_render::vertex_radiance(&inputs, n, &config, &prt_bake::no_progress)
}

/// All-frequency relighting of the first `n` vertices for a white Lambertian receiver
/// (bake, matrix, lossless biclustering, Algorithm 4, 64-D shading): the colours, the
/// precompute seconds and the relight seconds.
pub fn allfreq_lambert(
    mesh: &TriangleMesh,
    accel: &Bvh,
    map: &EnvironmentMap,
    n: usize,
    face_size: u32,
    env_supersample: u32,
) -> (Vec<[f32; 3]>, f64, f64) {
    let t0 = Instant::now();
    let receivers = Receivers::new(&mesh.positions[..n], &mesh.normals[..n]);
    let config = AllFreqConfig {
        face_size,
        ray_offset: mesh.ray_offset(),
        shard: Shard::WHOLE,
    };
    let bake = bake_transfer(&receivers, accel, &config, &prt_bake::no_progress);
    let m = transfer_matrix(&bake);
    let b = bicluster(&m, &BiclusterConfig::default());
    let precompute = t0.elapsed().as_secs_f64();
    let light = CubeLighting::from_latlong(map, face_size, Mat3::IDENTITY, env_supersample);
    let scaled = light.scaled(&CubeBasis::new(face_size).column_scales());
    let white = Material {
        albedo: Vec3::ONE,
        ..Material::default()
    };
    let resp = responses(
        &white,
        &bake.frames,
        &mesh.positions[..n],
        None,
        crate::local::RESPONSE_Q,
    );
    let t1 = Instant::now();
    let mut rows = Vec::new();
    relight_biclustered(&b, &scaled, &mut RelightScratch::default(), &mut rows);
    let colors = shade(&rows, &resp);
    (colors, precompute, t1.elapsed().as_secs_f64())
}

/// Shadowed SH-PRT of the first `n` vertices with `n_bands` bands, relit for albedo 1:
/// the colours, the bake seconds and the relight seconds.
pub fn sh_prt_lambert(
    mesh: &TriangleMesh,
    accel: &Bvh,
    map: &EnvironmentMap,
    fraction: u32,
    n_bands: usize,
    samples: u32,
    seed: u64,
) -> (Vec<[f32; 3]>, f64, f64) {
    let t0 = Instant::now();
    let shard = Shard::new(0, fraction.max(1)).unwrap_or(Shard::WHOLE);
    let config = prt_transfer::TransferConfig {
        n_bands,
        kind: prt_transfer::TransferKind::Shadowed,
        n_samples: samples,
        seed,
        albedo: 1.0,
        ray_offset: Some(mesh.ray_offset()),
        shard,
        ..prt_transfer::TransferConfig::default()
    };
    let bake = prt_transfer::bake_shadowed(mesh, accel, &config, &prt_bake::no_progress);
    let precompute = t0.elapsed().as_secs_f64();
    let light = prt_envmap::project_sh(map, n_bands);
    let t1 = Instant::now();
    let colors = prt_transfer::relight(&bake, &light);
    (colors, precompute, t1.elapsed().as_secs_f64())
}

/// Runs the comparison (module docs) on the first `⌊n / vertex_fraction⌋` vertices of `mesh`
/// (`accel` built from it) under `map`. `progress` receives a line per finished step.
pub fn compare_lambert(
    mesh: &TriangleMesh,
    accel: &Bvh,
    map: &EnvironmentMap,
    config: &CompareConfig,
    progress: &dyn Fn(&str),
) -> CompareReport {
    let fraction = config.vertex_fraction.max(1);
    let n = Shard::new(0, fraction)
        .unwrap_or(Shard::WHOLE)
        .range(mesh.n_vertices())
        .end;
    let env = EnvLight::new(map);
    let t0 = Instant::now();
    let reference = reference_lambert(mesh, accel, &env, n, config.reference_samples, config.seed);
    let reference_noise = if config.estimate_noise {
        let second = reference_lambert(
            mesh,
            accel,
            &env,
            n,
            config.reference_samples,
            config.seed + 1,
        );
        relative_rms(&second, &reference).0 / std::f64::consts::SQRT_2
    } else {
        f64::NAN
    };
    let reference_s = t0.elapsed().as_secs_f64();
    progress(&format!(
        "reference: {n} vertices x {} samples in {reference_s:.1} s",
        config.reference_samples
    ));
    let reference_mean = reference
        .iter()
        .flatten()
        .map(|&x| f64::from(x))
        .sum::<f64>()
        / (3 * n.max(1)) as f64;
    let mut methods = Vec::new();
    let (colors, pre, rel) = allfreq_lambert(
        mesh,
        accel,
        map,
        n,
        config.face_size,
        config.env_supersample,
    );
    let (rel_rms, mean_abs) = relative_rms(&colors, &reference);
    let rel_rms_vertex = vertex_relative_rms(&colors, &reference);
    let name = format!("allfreq 6x{0}x{0}", config.face_size);
    progress(&format!(
        "{name}: {:.2} % (per vertex {:.2} %) in {pre:.1} s",
        100.0 * rel_rms,
        100.0 * rel_rms_vertex
    ));
    methods.push(MethodError {
        name,
        rel_rms,
        rel_rms_vertex,
        mean_abs,
        precompute_s: pre,
        relight_s: rel,
    });
    for &bands in &config.sh_bands {
        let (colors, pre, rel) = sh_prt_lambert(
            mesh,
            accel,
            map,
            fraction,
            bands,
            config.sh_samples,
            config.seed,
        );
        let (rel_rms, mean_abs) = relative_rms(&colors[..n], &reference);
        let rel_rms_vertex = vertex_relative_rms(&colors[..n], &reference);
        let name = format!("SH-PRT {bands} bands");
        progress(&format!(
            "{name}: {:.2} % (per vertex {:.2} %) in {pre:.1} s",
            100.0 * rel_rms,
            100.0 * rel_rms_vertex
        ));
        methods.push(MethodError {
            name,
            rel_rms,
            rel_rms_vertex,
            mean_abs,
            precompute_s: pre,
            relight_s: rel,
        });
    }
    CompareReport {
        n_vertices: n,
        reference_mean,
        reference_noise,
        reference_s,
        methods,
    }
}
