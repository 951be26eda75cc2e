//! Bounding sphere sets of closed triangle meshes: the blocker proxies of SH exponentiation
//! (Ren et al. 2006, step 1 of `shared/design/methods/shexp.md`).
//!
//! Entry points:
//! - [`fit_variational`]: N spheres that cover the solid while minimising the summed volume
//!   outside it, by the Lloyd-style loop of Wang, Zhou, Snyder, Liu, Bao, Peng, Guo 2006,
//!   "Variational sphere set approximation for solid objects" (The Visual Computer 22:612–621):
//!   greedy assignment of points to sphere centres, a per-sphere refit that minimises outside
//!   volume subject to covering the sphere's points, and teleportation (remove the most
//!   overlapped sphere, split the worst) when the loop stalls.
//! - [`fit_octree`]: the classic baseline, circumscribed spheres of occupied octree cells
//!   (Hubbard 1996), refined level by level to at most N spheres.
//! - [`SphereTree::build`]: a 4-ary tree over a set's spheres for hierarchical culling, with
//!   [`SphereTree::cut`] (descend while a node subtends more than θ_max; shexp.md step 7).
//! - [`evaluate`]: the error E = Vol((∪S) \ O) / Vol(O) on a voxel grid, the summed
//!   per-sphere outside volume Σ Vol(S_s \ O) / Vol(O), and coverage fractions.
//! - [`SphereSet`]: plain data, with [`SphereSet::to_arrays`] / [`SphereSet::from_arrays`]
//!   (`[x, y, z, r]` per sphere) for storage: `prt-io` writes sets as bake archives (and
//!   exports JSON); this crate serialises nothing.
//!
//! The solid is represented by the centres of the inside cells of a voxel grid (filled by ray
//! parity, so the mesh must be closed: run a manifold repair such as hjwdzh/Manifold first
//! otherwise) plus stratified uniform surface samples. Outside volume of a sphere is its
//! volume minus the solid volume it contains, estimated on that grid ([`solid::Solid`]); the
//! paper instead integrates over the triangles, which is exact but costs time ∝ faces.
//!
//! Everything is deterministic given the seed, at any thread count (rayon parallelism is over
//! independent items; reductions run in a fixed order).
//!
//! What this crate does not do: IO or serialisation (see `prt_io::archive`), medial-axis methods, or sphere
//! sets for open meshes.

mod cover;
mod metric;
mod nelder_mead;
mod octree;
pub mod solid;
mod tree;
mod variational;

use glam::Vec3;
pub use prt_geom::Sphere;

pub use metric::{EvalConfig, FitQuality, evaluate};
pub use octree::{OctreeConfig, fit_octree};
pub use tree::{ARITY, Node, SphereTree, bounding_sphere, subtended_angle};
pub use variational::{VariationalConfig, fit_variational};

/// Most spheres a file or a fit may hold: far above any blocker proxy (the dissertation uses
/// tens to a few hundred), low enough that a corrupt file cannot exhaust memory.
pub const MAX_SPHERES: usize = 1 << 20;

/// A set of spheres approximating one object.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SphereSet {
    /// The spheres, each with `radius > 0`.
    pub spheres: Vec<Sphere>,
}

fn sphere_to_array(s: &Sphere) -> [f32; 4] {
    [s.center.x, s.center.y, s.center.z, s.radius]
}

impl SphereSet {
    /// Number of spheres.
    pub fn len(&self) -> usize {
        self.spheres.len()
    }

    /// `[x, y, z, r]` per sphere.
    pub fn to_arrays(&self) -> Vec<[f32; 4]> {
        self.spheres.iter().map(sphere_to_array).collect()
    }

    /// The set of `[x, y, z, r]` spheres, validated ([`SphereSet::validate`]).
    pub fn from_arrays(spheres: &[[f32; 4]]) -> Result<Self, FitError> {
        let set = SphereSet {
            spheres: spheres
                .iter()
                .map(|&[x, y, z, r]| Sphere::new(Vec3::new(x, y, z), r))
                .collect(),
        };
        set.validate()?;
        Ok(set)
    }

    /// Whether the set has no spheres.
    pub fn is_empty(&self) -> bool {
        self.spheres.is_empty()
    }

    /// Whether `p` lies in at least one sphere (closed balls).
    pub fn contains(&self, p: Vec3) -> bool {
        self.spheres
            .iter()
            .any(|s| (p - s.center).length_squared() <= s.radius * s.radius)
    }

    /// The axis-aligned bounding box of the union, or `None` when empty.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let lo = self
            .spheres
            .iter()
            .map(|s| s.center - s.radius)
            .reduce(Vec3::min)?;
        let hi = self
            .spheres
            .iter()
            .map(|s| s.center + s.radius)
            .reduce(Vec3::max)?;
        Some((lo, hi))
    }

    /// Checks that every centre and radius is finite, every radius is `> 0` and the count is
    /// at most [`MAX_SPHERES`]; the message names the first offending sphere.
    pub fn validate(&self) -> Result<(), FitError> {
        if self.spheres.len() > MAX_SPHERES {
            return Err(FitError::Invalid(format!(
                "{} spheres exceed the limit of {MAX_SPHERES}",
                self.spheres.len()
            )));
        }
        for (i, s) in self.spheres.iter().enumerate() {
            if !s.center.is_finite() || !s.radius.is_finite() || s.radius <= 0.0 {
                return Err(FitError::Invalid(format!(
                    "sphere {i} has centre {:?} and radius {}: need finite values and radius > 0",
                    s.center, s.radius
                )));
            }
        }
        Ok(())
    }
}

/// Why a fit or a sphere-set file was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FitError {
    /// The input mesh or parameters cannot give a sphere set (empty mesh, zero volume,
    /// zero spheres requested, an open mesh) or stored spheres are not a valid set.
    #[error("invalid sphere-set input: {0}")]
    Invalid(String),
}
