//! Static self-visibility for rigid objects (dissertation §3, "optional precomputed
//! self-shadowing"): instead of approximating an object's shadow on itself by its own
//! bounding spheres — which always touch its receivers and over-occlude — bake each
//! vertex's exact visibility of its own mesh once, in the object's local frame, store
//! its SH *log*, and add it (rotated with the object) to the sum of the other objects'
//! sphere logs before the single exponentiation. Rigid motion keeps the bake valid;
//! deforming objects must keep using their spheres.
//!
//! The baked function is `V'(ω) = V(ω)` above the vertex's tangent plane and 1 below
//! it, mirroring the tangent-plane culling of sphere blockers: the cosine kernel ignores
//! the lower hemisphere, and leaving it unoccluded keeps the log well conditioned.
//!
//! The bake runs on the per-receiver driver of `prt-bake`: vertex `v` draws from
//! `Rng::for_item(seed, v)`, and [`SelfVisibilityConfig::shard`] bakes a contiguous part of
//! the vertices whose logs, concatenated in shard order, equal the whole bake bit for bit.

use glam::{Mat3, Vec3};
use prt_accel::Occluder;
pub use prt_bake::Shard;
use prt_bake::{BakeSettings, Receivers, bake_records};
use prt_geom::{Ray, sampling::sample_uniform_sphere};
use prt_sh::{Projector, ShRotation, Shexp, exp::LOG_EPSILON, log_exact, n_coeffs};
use rayon::prelude::*;

/// Per-vertex SH logs of static self-visibility, in the object's local frame.
#[derive(Clone, Debug)]
pub struct SelfVisibilityBake {
    /// Band count.
    pub n_bands: usize,
    /// `n_vertices × n²` log coefficients (the vertices of the bake's shard).
    pub logs: Vec<f32>,
    /// Index of the first vertex in `logs` (0 unless the bake is a shard).
    pub first_vertex: usize,
}

/// Settings of [`bake_self_visibility`].
#[derive(Clone, Copy, Debug)]
pub struct SelfVisibilityConfig {
    /// Stratified uniform-sphere rays per vertex (rounded down to a square).
    pub n_samples: usize,
    /// Seed of the per-vertex streams.
    pub seed: u64,
    /// Ray origin offset along the normal, in mesh units.
    pub offset: f32,
    /// Which contiguous part of the vertices to bake.
    pub shard: Shard,
}

impl Default for SelfVisibilityConfig {
    fn default() -> Self {
        SelfVisibilityConfig {
            n_samples: 1024,
            seed: 0,
            offset: prt_scene::RAY_OFFSET_MIN,
            shard: Shard::WHOLE,
        }
    }
}

/// Bakes the self-visibility logs of the vertices of `config.shard` (`occluder` built over
/// the same mesh). Deterministic at any thread count and shard split. `progress(done,
/// total)` is called from worker threads.
pub fn bake_self_visibility(
    shexp: &Shexp,
    positions: &[Vec3],
    normals: &[Vec3],
    occluder: &dyn Occluder,
    config: &SelfVisibilityConfig,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> SelfVisibilityBake {
    let n = shexp.n_bands();
    let nc = n_coeffs(n);
    let side = ((config.n_samples as f64).sqrt() as usize).max(1);
    let total = side * side;
    let receivers = Receivers::new(positions, normals);
    let settings = BakeSettings {
        n_samples: total as u32,
        seed: config.seed,
        ray_offset: config.offset,
        shard: config.shard,
    };
    let logs = bake_records(&receivers, &settings, nc, progress, |r, rng, out| {
        let mut proj = Projector::<1>::new(n);
        for s in 0..total {
            let dir = sample_uniform_sphere(crate::truth::stratum(s, side, rng));
            let visible = dir.dot(r.normal) <= 0.0
                || !occluder.occluded(&Ray::new(r.origin, dir), f32::INFINITY);
            proj.add(
                dir.to_array(),
                4.0 * std::f64::consts::PI / total as f64,
                [visible as u8 as f32],
            );
        }
        let g = proj.channel(0);
        out.copy_from_slice(&log_exact(&shexp.tensor, &g[..nc], LOG_EPSILON)[..nc]);
    });
    SelfVisibilityBake {
        n_bands: n,
        logs,
        first_vertex: config.shard.range(positions.len()).start,
    }
}

impl SelfVisibilityBake {
    /// The logs rotated by the object's current world-from-local rotation, into `out`
    /// (`n_vertices × n²`): one SH rotation matrix per frame, applied per vertex.
    pub fn rotated(&self, world_from_local: Mat3, out: &mut Vec<f32>) {
        let nc = n_coeffs(self.n_bands);
        let r = world_from_local.to_cols_array_2d();
        // glam is column-major: row i of the matrix is (r[0][i], r[1][i], r[2][i]).
        let rows = [0, 1, 2].map(|i| [0, 1, 2].map(|j| r[j][i] as f64));
        let rot = ShRotation::from_matrix(self.n_bands, rows);
        out.resize(self.logs.len(), 0.0);
        out.par_chunks_mut(nc)
            .zip(self.logs.par_chunks(nc))
            .for_each(|(o, f)| rot.apply(f, o));
    }
}
