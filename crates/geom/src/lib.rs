//! Geometry math for the `prt` toolkit: rays, orthonormal frames, sampling warps with their
//! densities and inverses, a seeded deterministic RNG, low-discrepancy points, and ray–sphere /
//! ray–triangle intersection primitives.
//!
//! Entry points:
//! - [`Ray`], with [`Ray::at`].
//! - [`Frame::from_normal`] (Duff et al. 2017, "Building an Orthonormal Basis, Revisited"),
//!   [`Frame::to_local`] / [`Frame::to_world`].
//! - [`sampling`]: `sample_*`, `*_pdf` and `invert_*` for the uniform sphere, uniform hemisphere,
//!   cosine hemisphere (Malley's method), uniform cone, concentric disk (Shirley & Chiu 1997) and
//!   uniform triangle. Hemispheres are around +Z of a local frame; map them with a [`Frame`].
//! - [`Rng`]: PCG32 (O'Neill 2014). [`Rng::for_item`] derives an independent stream from a seed
//!   and an item index, so a bake is bit-reproducible at any thread count.
//! - [`lowdisc`]: Hammersley points and the R2 sequence (Roberts 2018).
//! - [`intersect_sphere`] (Haines et al. 2019, Ray Tracing Gems ch. 7) and
//!   [`intersect_triangle`] (Möller & Trumbore 1997), plus [`TriangleEdges`], the precomputed
//!   form that the BVH backends call in their inner loop.
//!
//! What this crate does not do: IO, threads, acceleration structures (see `prt-accel`), or any
//! `Result`: preconditions are stated in the docs and checked with `debug_assert!`.
//! All runtime values are `f32`; directions are unit `glam::Vec3` in a right-handed, +Y-up world.

mod frame;
pub mod lowdisc;
mod ray;
mod rng;
pub mod sampling;
mod shapes;

pub use frame::Frame;
pub use glam;
pub use ray::Ray;
pub use rng::Rng;
pub use shapes::{
    Sphere, SphereHit, TriangleEdges, TriangleHit, intersect_sphere, intersect_triangle,
};

/// Largest coordinate magnitude that geometry may have anywhere in the toolkit (meshes are
/// refused beyond it by the loaders of `prt-io` and by `prt_accel::Bvh::build`).
///
/// The ray–triangle test (Möller–Trumbore) multiplies three coordinate differences
/// (`t = e₂·(s × e₁) / det`): with coordinates up to 10¹² such a product stays below about
/// 5·10³⁷, under `f32::MAX` ≈ 3.4·10³⁸; at 9·10¹⁷ rays from inside a tetrahedron were
/// measured to miss it, and at 10²⁰ the BVH builder (obvhs) indexes out of bounds.
pub const MAX_ABS_COORDINATE: f32 = 1e12;

/// The first position with a coordinate that is not finite or whose magnitude exceeds
/// [`MAX_ABS_COORDINATE`], if any.
pub fn first_out_of_range(positions: &[glam::Vec3]) -> Option<usize> {
    positions
        .iter()
        .position(|p| !p.is_finite() || p.abs().max_element() > MAX_ABS_COORDINATE)
}
