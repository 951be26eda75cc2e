//! Ray casting for the `prt` toolkit: occlusion (any hit) and closest-hit queries over a
//! triangle mesh and a sphere set, single or batched.
//!
//! Entry points: [`Bvh::build`] from a [`Geometry`] and a [`Backend`], then
//! [`Bvh::occluded`] / [`Bvh::intersect`] for one ray and [`Bvh::occluded_batch`] /
//! [`Bvh::intersect_batch`] for many (parallel over chunks with rayon, in the current rayon
//! pool: wrap calls in `ThreadPool::install` to choose the thread count). [`reference`] holds
//! the slow, obvious brute-force loops that the tests compare every backend against;
//! [`workload`] makes the standard surface-hemisphere ray sets of benchmarks and tests.
//!
//! Backends (a closed set, dispatched with a `match`):
//! - [`Backend::Obvhs`] (default, pure Rust): compressed wide BVH8 (Ylitie, Karras, Laine
//!   2017, "Efficient Incoherent Ray Traversal on GPUs Through Compressed Wide BVHs") built by
//!   PLOC (Meister & Bittner 2018) with the `obvhs` crate; triangles are tested with
//!   Möller–Trumbore from `prt-geom`, spheres with Haines et al. 2019, child boxes with our
//!   own slab test (8 children per AVX2 + FMA pass where the CPU has them, detected at run
//!   time; a portable loop otherwise). Occlusion stops at the first hit.
//! - [`Backend::Embree`]: Intel Embree 3 (Wald et al. 2014) through the system library
//!   (Debian `libembree-dev`), compiled only with the cargo feature `embree`; without it,
//!   building an Embree scene returns [`AccelError::Unsupported`]. Spheres use Embree's
//!   `RTC_GEOMETRY_TYPE_SPHERE_POINT`.
//!
//! Query semantics, identical for all backends: a ray `origin + t·dir` hits at `0 < t ≤ t_max`;
//! both triangle faces are hit; a ray starting inside a sphere hits its far side. There is no
//! self-intersection handling: offset shadow-ray origins along the surface normal.
//! Results are deterministic and independent of the thread count (each ray is independent).
//!
//! What this crate does not do: IO (see `prt-io`), instancing, motion, or ray differentials.

use glam::{Vec2, Vec3};
use prt_geom::{Ray, Sphere};
use rayon::prelude::*;

#[cfg(feature = "embree")]
mod embree_backend;
mod obvhs_backend;
pub mod reference;
pub mod workload;

pub use prt_geom;

/// Which ray-casting implementation a [`Bvh`] uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Backend {
    /// Pure-Rust compressed wide BVH (`obvhs`). Always available.
    #[default]
    Obvhs,
    /// Intel Embree 3; available only when compiled with the `embree` feature.
    Embree,
}

impl Backend {
    /// Every backend, available or not.
    pub const ALL: [Backend; 2] = [Backend::Obvhs, Backend::Embree];

    /// Whether this build can construct scenes with this backend.
    pub const fn is_available(self) -> bool {
        match self {
            Backend::Obvhs => true,
            Backend::Embree => cfg!(feature = "embree"),
        }
    }

    /// Lower-case name, as the CLI spells it.
    pub const fn name(self) -> &'static str {
        match self {
            Backend::Obvhs => "obvhs",
            Backend::Embree => "embree",
        }
    }
}

impl std::fmt::Display for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Backend {
    type Err = AccelError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "obvhs" => Ok(Backend::Obvhs),
            "embree" => Ok(Backend::Embree),
            _ => Err(AccelError::Invalid(format!(
                "unknown backend `{s}` (expected obvhs or embree)"
            ))),
        }
    }
}

/// What a scene is built from: an indexed triangle mesh and a set of spheres, either may be
/// empty. Borrowed; the scene copies what it needs.
#[derive(Clone, Copy, Debug, Default)]
pub struct Geometry<'a> {
    /// Vertex positions.
    pub positions: &'a [Vec3],
    /// Triangles as indices into `positions`, counter-clockwise seen from the front.
    pub triangles: &'a [[u32; 3]],
    /// Spheres.
    pub spheres: &'a [Sphere],
}

/// The kind of primitive a [`Hit`] refers to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PrimKind {
    /// A triangle of [`Geometry::triangles`].
    Triangle,
    /// A sphere of [`Geometry::spheres`].
    Sphere,
}

/// A closest hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit.
    pub t: f32,
    /// Triangle or sphere.
    pub kind: PrimKind,
    /// Index of the primitive in [`Geometry::triangles`] or [`Geometry::spheres`].
    pub prim_idx: u32,
    /// Triangle barycentrics `(u, v)`: the point is `(1−u−v) p₀ + u p₁ + v p₂`. Zero for spheres.
    pub uv: Vec2,
    /// Unit geometric normal: `(p₁−p₀) × (p₂−p₀)` normalised for triangles (not flipped towards
    /// the ray), outward for spheres.
    pub normal: Vec3,
}

/// Why a scene could not be built.
#[derive(Debug, thiserror::Error)]
pub enum AccelError {
    /// The geometry is malformed (index out of range, non-finite value, bad radius).
    #[error("invalid geometry: {0}")]
    Invalid(String),
    /// The backend is not compiled into this build.
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// The backend library reported an error.
    #[error("backend error: {0}")]
    Backend(String),
}

// Boxed: the obvhs scene is a few hundred bytes of inline BVH headers.
enum Imp {
    Obvhs(Box<obvhs_backend::ObvhsScene>),
    #[cfg(feature = "embree")]
    Embree(embree_backend::EmbreeScene),
}

/// An acceleration structure over a [`Geometry`], ready for queries from many threads.
pub struct Bvh {
    imp: Imp,
    backend: Backend,
    n_triangles: usize,
    n_spheres: usize,
}

/// Anything that answers "is this segment blocked?": the [`Bvh`] of this crate, the
/// brute-force [`reference::BruteForce`], and later the i-field's line-space queries.
///
/// Bakes and ground truths take `&dyn Occluder` (or a generic `O: Occluder`), so that a
/// new visibility structure plugs into every per-receiver bake without touching it.
pub trait Occluder: Sync {
    /// Whether anything is hit at `0 < t ≤ t_max` along `ray` (any hit, early exit).
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool;

    /// [`Occluder::occluded`] for each ray; `out[i]` answers `rays[i]`. The default loops
    /// over [`Occluder::occluded`]; implementations may batch or parallelise.
    fn occluded_batch(&self, rays: &[Ray], t_max: f32, out: &mut [bool]) {
        assert_eq!(
            rays.len(),
            out.len(),
            "occluded_batch: rays and out differ in length"
        );
        for (r, o) in rays.iter().zip(out) {
            *o = self.occluded(r, t_max);
        }
    }
}

impl Occluder for Bvh {
    #[inline]
    fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        Bvh::occluded(self, ray, t_max)
    }

    fn occluded_batch(&self, rays: &[Ray], t_max: f32, out: &mut [bool]) {
        Bvh::occluded_batch(self, rays, t_max, out);
    }
}

/// Rays per rayon task in the batched calls: large enough to amortise scheduling, small
/// enough to balance two to sixty-four threads on batches of ~10⁵ rays.
const BATCH_CHUNK: usize = 256;

impl Bvh {
    /// Builds the acceleration structure of `geometry` with `backend`.
    ///
    /// Errors: [`AccelError::Invalid`] for an index out of range, a non-finite position, a
    /// coordinate (or sphere extent) beyond [`prt_geom::MAX_ABS_COORDINATE`], or a sphere
    /// with a non-finite centre or a radius that is not positive and finite;
    /// [`AccelError::Unsupported`] for a backend not compiled in; [`AccelError::Backend`] when
    /// Embree fails.
    pub fn build(geometry: &Geometry<'_>, backend: Backend) -> Result<Bvh, AccelError> {
        validate(geometry)?;
        let imp = match backend {
            Backend::Obvhs => Imp::Obvhs(Box::new(obvhs_backend::ObvhsScene::build(geometry))),
            #[cfg(feature = "embree")]
            Backend::Embree => Imp::Embree(embree_backend::EmbreeScene::build(geometry)?),
            #[cfg(not(feature = "embree"))]
            Backend::Embree => {
                return Err(AccelError::Unsupported(
                    "the embree backend is not compiled in; rebuild with `--features embree` \
                     (needs libembree-dev)"
                        .into(),
                ));
            }
        };
        Ok(Bvh {
            imp,
            backend,
            n_triangles: geometry.triangles.len(),
            n_spheres: geometry.spheres.len(),
        })
    }

    /// The backend this scene was built with.
    pub fn backend(&self) -> Backend {
        self.backend
    }

    /// Number of triangles.
    pub fn n_triangles(&self) -> usize {
        self.n_triangles
    }

    /// Number of spheres.
    pub fn n_spheres(&self) -> usize {
        self.n_spheres
    }

    /// Whether anything is hit at `0 < t ≤ t_max` (any hit, early exit).
    #[inline]
    pub fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        match &self.imp {
            Imp::Obvhs(s) => s.occluded(ray, t_max),
            #[cfg(feature = "embree")]
            Imp::Embree(s) => s.occluded(ray, t_max),
        }
    }

    /// The closest hit at `0 < t ≤ t_max`, or `None`.
    #[inline]
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<Hit> {
        match &self.imp {
            Imp::Obvhs(s) => s.intersect(ray, t_max),
            #[cfg(feature = "embree")]
            Imp::Embree(s) => s.intersect(ray, t_max),
        }
    }

    /// [`Bvh::occluded`] for each ray, in parallel; `out[i]` answers `rays[i]`.
    ///
    /// Panics if `rays` and `out` differ in length.
    pub fn occluded_batch(&self, rays: &[Ray], t_max: f32, out: &mut [bool]) {
        assert_eq!(
            rays.len(),
            out.len(),
            "occluded_batch: rays and out differ in length"
        );
        rays.par_chunks(BATCH_CHUNK)
            .zip(out.par_chunks_mut(BATCH_CHUNK))
            .for_each(|(r, o)| match &self.imp {
                Imp::Obvhs(s) => s.occluded_chunk(r, t_max, o),
                #[cfg(feature = "embree")]
                Imp::Embree(s) => s.occluded_chunk(r, t_max, o),
            });
    }

    /// [`Bvh::intersect`] with `t_max = ∞` for each ray, in parallel; `out[i]` answers
    /// `rays[i]`.
    ///
    /// Panics if `rays` and `out` differ in length.
    pub fn intersect_batch(&self, rays: &[Ray], out: &mut [Option<Hit>]) {
        assert_eq!(
            rays.len(),
            out.len(),
            "intersect_batch: rays and out differ in length"
        );
        rays.par_chunks(BATCH_CHUNK)
            .zip(out.par_chunks_mut(BATCH_CHUNK))
            .for_each(|(r, o)| match &self.imp {
                Imp::Obvhs(s) => s.intersect_chunk(r, o),
                #[cfg(feature = "embree")]
                Imp::Embree(s) => {
                    for (ray, hit) in r.iter().zip(o) {
                        *hit = s.intersect(ray, f32::INFINITY);
                    }
                }
            });
    }
}

fn validate(g: &Geometry<'_>) -> Result<(), AccelError> {
    if let Some(i) = g.positions.iter().position(|p| !p.is_finite()) {
        return Err(AccelError::Invalid(format!(
            "position {i} is not finite: {}",
            g.positions[i]
        )));
    }
    if let Some(i) = prt_geom::first_out_of_range(g.positions) {
        return Err(AccelError::Invalid(format!(
            "position {i} has a coordinate of magnitude above {:e}: {} (box areas would \
             overflow single precision; rescale the geometry)",
            prt_geom::MAX_ABS_COORDINATE,
            g.positions[i]
        )));
    }
    let n = g.positions.len();
    if g.triangles.len() >= u32::MAX as usize || g.spheres.len() >= u32::MAX as usize {
        return Err(AccelError::Invalid("more than 2³² − 1 primitives".into()));
    }
    for (i, t) in g.triangles.iter().enumerate() {
        if t.iter().any(|&v| v as usize >= n) {
            return Err(AccelError::Invalid(format!(
                "triangle {i} has index out of range: {t:?} with {n} positions"
            )));
        }
    }
    for (i, s) in g.spheres.iter().enumerate() {
        let reach = s.center.abs().max_element() + s.radius;
        if s.center.is_finite() && s.radius.is_finite() && reach > prt_geom::MAX_ABS_COORDINATE {
            return Err(AccelError::Invalid(format!(
                "sphere {i} reaches a coordinate of magnitude {reach:e}, above {:e}",
                prt_geom::MAX_ABS_COORDINATE
            )));
        }
        if !(s.center.is_finite() && s.radius.is_finite() && s.radius > 0.0) {
            return Err(AccelError::Invalid(format!(
                "sphere {i} has centre {} and radius {}: need finite centre and radius > 0",
                s.center, s.radius
            )));
        }
    }
    Ok(())
}
