//! All-frequency bi-scale radiance transfer with lossless biclustering: method 4 of Zhong
//! Ren's dissertation (§4.3, eqs. 4.8–4.17, Algorithms 3 and 4; published as "Radiance
//! Transfer Biclustering for Real-Time All-Frequency Biscale Rendering", IEEE TVCG 2011).
//! The reconstruction and what is inferred are in `design/methods/biscale.md` §3.
//!
//! # Pipeline
//!
//! | step | entry point | equation |
//! |---|---|---|
//! | lighting `L` in a 6×N×N cube-map basis (N = 32: 6,144 texels), with rotation | [`CubeLighting::from_latlong`], [`CubeBasis`] | — |
//! | bake: per vertex a frame and one visibility bit per 2×2 sub-direction of every texel | [`bake_transfer`] → [`AllFreqBake`] | — |
//! | transfer matrix `M` (`64n × 6N²`, entries `level · c_k`) | [`transfer_matrix`] → [`TransferMatrix`] | 4.9 |
//! | lossless biclustering `M = Σ B_i + D` | [`bicluster`] → [`BiclusteredTransfer`], [`reconstruct`] | 4.11–4.16, Alg. 3 |
//! | relighting `L_p = M_p L` | [`relight_biclustered`] (Alg. 4), [`relight_matrix`], [`CsrBaseline`], [`relight_reference`] | 4.12, 4.13, 4.15 |
//! | relighting for speed: bin-major, `u16` keys | [`RelightPlan`], [`shade_bin_major`] | 4.12, 4.13 |
//! | relighting with run-length column sets and f64 prefix sums (ours) | [`RunPlan`] (Alg. 4), [`RunCsr`] (plain rows), [`PrefixTable`] | 4.12, 4.13, 4.15 |
//! | shading `R = b · L_p` with the 64 local light directions | [`responses`], [`btf_responses`], [`shade`] | 4.8, 4.10 |
//! | baselines: Haar wavelets (Ng et al. 2003), clustered PCA (Sloan et al. 2003) | [`HaarTransfer`], [`Cpca`] | — |
//! | accuracy against the path tracer and SH-PRT | [`compare_lambert`] | — |
//!
//! # Choices (inferred where the dissertation is silent; each says why)
//!
//! - **Local layout** (inferred): 8 rings of equal width in `cos θ` × 8 sectors in `φ`,
//!   bin `j = 8·i_θ + i_φ` ([`local`] module docs), the light sampling of
//!   `prt_biscale`'s BTFs (`DirSampling::EqualArea { 8, 8 }`), so a BTF is used as it is.
//!   Equal areas keep every bin equally fine; narrow `cos θ` rings keep the bin-mean
//!   cosine close to each direction's own (the round-3 concentric layout gave 2.25 %
//!   instead of 0.62 % Lambertian error under the "sunset" map).
//! - **Frames**: `prt_geom::Frame::from_normal` of the vertex normal (Duff et al. 2017),
//!   continuous except across `n.z = 0`; neighbouring vertices then bin alike, which is what
//!   makes rows identical.
//! - **Entries** (inferred, biscale.md §3(a)): 2×2 sub-directions per texel, each cast as a
//!   shadow ray and binned; `(M_p)_{jk} = level · Δω_k/4`, `level ∈ {1,2,3,4}`, with the
//!   exact texel solid angle `Δω_k`. Sub-directions are equally spaced in face
//!   coordinates, so counting each as `Δω_k/4` is exact only to the texel's solid-angle
//!   variation (< 1 % at N = 32). This gives the "0, ¼, ½, ¾, 1" levels the dissertation lists.
//! - **Storage of the bake** (ours): the bits and the frame rather than the sparse matrix
//!   (3 KiB vs ≈ 10 KB per vertex, fixed width so shards merge as plain rows);
//!   [`transfer_matrix`] rebuilds `M` exactly.
//! - **Response** (ours, for Lambert/Phong without a BTF): the bin mean of BRDF × cosine
//!   ([`local::response`]); for a BTF it would be the BTF's 64 values at the texel.
//! - **Biclustering** (inferred seeds and move set, [`bicluster`] module docs): seeds are a
//!   row's entries in a block of neighbouring texels, coarse blocks first, and every row
//!   equal to a seed on its block joins it; the rows of all 64 local bins are searched
//!   together ([`BiclusterSearch::Tiles`]), because rows of different bins agree on whole
//!   blocks wherever two vertices' bins cover the same texels. The same search within each
//!   bin ([`BiclusterSearch::BinTiles`]) and the design note's reading (whole-row seeds,
//!   greedy row additions through an inverted `(column, level)` index, within each bin,
//!   [`BiclusterSearch::Rows`]) are kept for comparison: W on four real meshes is 11–23 %
//!   of 2 nnz(M) across bins, 16–43 % within bins, 20–48 % with whole rows. Equality is
//!   tested on the integer levels, which is bit equality of the values.
//! - **Relighting layout** (ours, [`SpatialPlan`]): rows visited by where their entries lie
//!   on the cube, in groups that copy the partial products they use into a `u16`-indexed
//!   table; the bin-major [`RelightPlan`] and [`RunPlan`] serve decompositions within bins.
//! - **Eq. 4.17** (summation by parts over sorted values) is not used: with levels as small
//!   integers a bicluster's dot product is already one multiply-add per column.
//!
//! # What this crate does not do
//!
//! No file IO (archives and BTF files are read and written by the CLI through `prt-io`), no
//! interreflection (direct light only, as the dissertation's all-frequency path), no
//! per-pixel BTF lookup in a rasteriser (the 64-D BTF dot product is per vertex). The GPU
//! path is `prt_gpu::GpuAllFreq`, on the lists of [`FlatAlgorithm4`].
//!
//! Papers: Ren, dissertation §4.3; Ng, Ramamoorthi, Hanrahan 2003 (all-frequency shadows
//! with a cube-map pixel basis); Sloan, Kautz, Snyder 2002 (PRT).

pub mod bake;
pub mod basis;
pub mod bench;
pub mod bicluster;
pub mod compare;
pub mod cpca;
pub mod haar;
pub mod local;
pub mod material;
pub mod relight;
pub mod runs;
pub mod spatial_plan;

pub use bake::{
    AllFreqBake, AllFreqConfig, TransferMatrix, bake_transfer, transfer_matrix, vertex_frame,
    words_per_vertex,
};
pub use basis::{CubeBasis, CubeLighting, DEFAULT_FACE_SIZE, MAX_FACE_SIZE};
pub use bicluster::{
    BiclusterConfig, BiclusterSearch, BiclusterStats, BiclusteredTransfer, MAX_NNZ_ACROSS_BINS,
    TILE_LEVELS, TileLevel, bicluster, reconstruct,
};
pub use compare::{CompareConfig, CompareReport, MethodError, compare_lambert};
pub use cpca::{Cpca, CpcaConfig};
pub use haar::HaarTransfer;
pub use local::{N_LOCAL, local_bin};
pub use material::{BTF_LIGHTS, btf_responses, check_btf, vertex_texels};
pub use relight::{
    CsrBaseline, FlatAlgorithm4, RelightPlan, RelightScratch, Responses, Rgb, relight_biclustered,
    relight_matrix, relight_reference, responses, shade, shade_bin_major,
};
pub use runs::{PrefixTable, RunCsr, RunKernel, RunPlan, RunScratch};
pub use spatial_plan::{SpatialPlan, SpatialScratch};
