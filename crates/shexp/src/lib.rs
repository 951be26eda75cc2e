//! SHEXP: real-time soft shadows from low-frequency environment lighting in dynamic
//! scenes (Ren, Wang, Snyder, Zhou, Liu, Sun, Sloan, Bao, Peng, Guo, SIGGRAPH 2006;
//! dissertation chapter 3).
//!
//! Blockers are sets of spheres. Each receiver culls and shrinks the spheres against
//! its tangent plane ([`cull`]), sums their SH *log* visibilities (a 1D table lookup
//! and a zonal rotation each), and one SH exponentiation turns the sum into the
//! product visibility `g`. Shading is `ρ · LH(N) · g` with `LH(N) = H(N) * L` from a
//! cube map ([`lighting`]).
//!
//! # Entry points
//!
//! - [`ShexpScene`] ([`scene`]): SHEXP on a `prt_scene::AnimatedScene`. Bind sphere sets
//!   ([`ShexpScene::bind_spheres`]) and optional self-visibility bakes
//!   ([`ShexpScene::bind_self_visibility`]) to its objects, then [`ShexpScene::shade`] poses
//!   the scene at time `t` (through `prt-deform`) and shades every vertex
//!   ([`ShadeOptions`]: method, bands, hierarchy, self-visibility), returning the posed
//!   meshes and per-object vertex radiance; [`ShexpScene::accuracy`] returns rows against
//!   ray-cast ground truth. This is what the CLI, the viewer and the GPU runtime drive.
//! - [`shade`] is the one low-level kernel entry point: many receivers against a sphere
//!   list ([`Shading`]: a [`ShadeMethod`], optional hierarchical culling), with optional
//!   baked self-visibility logs; 8-lane SIMD over receivers, rayon over blocks. Methods:
//!   SHEXP with any [`prt_sh::ExpMethod`], per-blocker SH products, unshadowed, sphere
//!   ambient occlusion. [`FrameContext::new`] builds its tables and the `LH` cube map for a
//!   windowed [`prt_sh::ShLight`].
//! - [`overlap`] weighs each sphere's log by the solid angle it shares with the other
//!   caps, a remedy for overlap darkening (ours; [`FrameContext::overlap`]).
//! - [`receiver`] is the one-receiver scalar reference the SIMD kernel is tested
//!   against; [`truth`] is ray-cast ground truth against the spheres and the meshes;
//!   [`hierarchy`] the sphere-tree cut per receiver cluster with per-band ratio vectors;
//!   [`selfvis`] bakes a rigid object's exact self-visibility as per-vertex SH logs.
//!
//! # What lives elsewhere
//!
//! Sphere-set fitting lives in `prt-sphereset`, mesh deformation in `prt-deform`.

pub mod bench_scene;
pub mod cull;
pub mod demo;
pub mod frame;
pub mod glossy;
pub mod hierarchy;
pub mod lighting;
pub mod order;
pub mod overlap;
pub mod receiver;
pub mod scene;
pub mod selfvis;
mod simd;
pub mod truth;

pub use frame::{FrameContext, Isa, ShadeMethod, Shading, shade};
pub use lighting::{GlossyCubeMap, LhCubeMap};
pub use order::receiver_order;
pub use prt_sh::ShLight;
pub use receiver::VisibilityMethod;
pub use scene::{
    AccuracyRow, METHOD_NAMES, ShadeOptions, ShadedFrame, ShexpError, ShexpScene, TruthSettings,
    accuracy_methods, method_by_name,
};
pub use simd::measure_peak_gflops;
