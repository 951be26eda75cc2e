//! Intersection fields (Ren, Hua, Chen, Bao, "Intersection fields for interactive global
//! illumination", The Visual Computer 21(8–10), 2005): a discretised 4D line space in which
//! every line stores the sorted list of triangles it crosses, so that a ray query becomes a
//! table lookup instead of a traversal.
//!
//! Entry points: [`bake`](fn@bake) (mesh + [`IFieldConfig`] → [`IFieldBake`], plain data, shardable by
//! slices and merged by [`merge_shards`]); [`IntersectionField::new`] indexes a bake for
//! queries: [`IntersectionField::first_hit`], [`IntersectionField::visible`],
//! [`IntersectionField::all_hits`] and the [`prt_accel::Occluder`] trait. [`reference`](mod@reference) holds
//! the brute-force line lists the bake is tested against; [`cornell`] the Cornell box of
//! Mitsuba 3. Files are `prt-io`'s and the CLI's business; this crate does no IO.
//!
//! # Choices where the method is only known from slides (\[I\] in the design notes)
//!
//! | question | choice | why |
//! |---|---|---|
//! | parameterisation | two-plane slabs, 3 families (x, y, z), planes 1 % outside the box, rectangles enlarged by the plane distance ([`space`]) | the slides' `(a,b),(c,d)` with equal grids on both sides; enlargement is what makes three families cover every line through the box |
//! | grid | one even cell size for every plane; `res` samples along the largest plane side, default [`default_res`] (32) | one resolution knob, like the published 76×127 following the scene's aspect |
//! | coordinates | integer quanta, 2²⁴ per largest extent | makes the crossing test exact, hence watertight and identical in the bake and the reference |
//! | fill rule | exact edge functions with simulation-of-simplicity tie-breaking ([`exact`]) | a line through a shared edge or vertex is counted exactly once, with no epsilon |
//! | A-buffer | all fragments of a slice sorted by (line, T, triangle) | deterministic order, ties by triangle index |
//! | page | one row `m` of the second plane within one slice (the lines `k = 0..n_u`) | the slides' "page record (i,j,k)"; RLE runs along `k` |
//! | records | the ordered triangle ids only; `T` recomputed from the triangle | planar triangles give T exactly; the runs then share whole sequences |
//! | raw size | `u32` per page + `u32` per line + 8 bytes (id, f32 T) per crossing | the uncompressed table the paper's 113 MB most likely counts |
//! | query | nearest line by rounding, or the 16 corner lines of the cell; exact Möller–Trumbore on the candidates and a walk across mesh edges from a missed candidate ([`Refine`]) | the stored lists are exact for the grid lines; refinement makes a ray's answer exact whenever its triangle is a candidate |
//! | default query | [`Refine::Cells`]: the conservative list of the ray's cell (every triangle any line of the bundle around its nearest line may cross, [`cells`]), tested exactly, 4 at a time; a dense cell (over [`MAX_CELL_CANDIDATES`]) is answered by exact ray casting | exact, with no mesh walk; the ray-casting fallback only in dense cells (none on the Cornell box, 7 % of the rays in the bunny room at res 32); built from the triangles at load, its memory reported beside raw and compressed |
//! | indirect term | photon deposits into a photon map of texels (4 per triangle edge, the lightmap's lattice), then a final gather of 64 cosine rays per vertex through the field reading it ([`gi`]); with no gather, deposits onto the hit triangle's vertices by barycentric weight | vertex deposits alone estimate a triangle-wide average, 56 % off the per-vertex truth on the Cornell box split 4×; the gather reads the photons one bounce later, where that smoothing matters less, and texels smooth less than vertices (indirect 10.5 → 8.8 % on that box, 9.5 → 5.8 % in the bunny room) |
//! | lightmap (option) | per triangle, a chart of the `(S+1)(S+2)/2` points of its barycentric lattice, solved like the vertices with the photons deposited into the texels, interpolated linearly ([`lightmap`]) | the slides deposit into texels; per-triangle charts need no UV unwrap of arbitrary glTF meshes (charts do not share edge texels, so noise can differ across an edge) |
//! | shards | contiguous slice ranges, arrays concatenated in slice order | merging is concatenation, so shards merge byte for byte |
//!
//! What this crate does not do (yet): free deformation of an object (local fields move
//! rigidly), and T-quantised storage.

pub mod bake;
pub mod cells;
pub mod cornell;
pub mod dynamic;
pub mod exact;
pub mod local;
pub mod query;
pub mod reference;
pub mod scan;
pub mod space;
pub mod store;

pub use bake::{BakeError, IFieldConfig, bake, default_res, quantised_triangles, space_for};
pub use cells::{CellStats, MAX_CELL_CANDIDATES};
pub use dynamic::{DynamicField, DynamicStats};
pub use local::LocalField;
pub use query::{FieldHit, IntersectionField, QueryStage, Refine, Route};
pub use scan::Crossing;
pub use space::{LineCoord, LineSpace, Located, Slab};
pub use store::{IFieldBake, MemoryReport, MergeError, StoreError, merge_shards};
pub mod gi;
pub mod lightmap;
pub mod room;
