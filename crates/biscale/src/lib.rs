//! Bi-scale radiance transfer for deformable objects (dissertation §4.2, "SHEXP + LDPRT";
//! Sloan, Liu, Shum, Snyder 2003; Sloan, Luna, Snyder 2005).
//!
//! The pipeline, in module order:
//!
//! | step | module | entry points |
//! |---|---|---|
//! | BTF synthesis over a tileable height field (masking, self-shadowing) | [`btf`] | [`btf::synthesize`], [`btf::Btf`], [`btf::DirSampling`], [`btf::Pattern`], [`btf::MicroBrdf`] |
//! | radiance transfer texture (eq. 4.1's B) | [`rtt`] | [`rtt::project_rtt`], [`rtt::Rtt`] |
//! | ZH lobe fitting (eqs. 4.2, 4.7) | [`lobes`] | [`lobes::fit_lobes`], [`lobes::LobeRtt`], [`lobes::fit_zh_fixed_axes`] |
//! | per-pixel shading (eqs. 4.3–4.6) | [`shade`] | [`shade::shade_lobes`], [`shade::shade_rtt_rotated`], [`shade::shade_normal_mapped`] |
//! | the frame: per-vertex SHEXP `g`, `f = g ⋆ L` (eq. 4.4), per-pixel deformed frames, BTF-direct reference | [`frame`] | [`frame::shexp_visibility`], [`frame::shadowed_lighting`], [`frame::shade_pixel`], [`frame::reference_pixel`], [`frame::raytraced_visibility`] |
//! | the fast CPU frame: per-vertex pass on SIMD lanes in receiver order, a rasteriser with reused buffers, eq. 4.5 on 8-pixel SIMD packets (bit for bit the general path) | [`render`] | [`render::vertex_lighting`], [`render::rasterize`], [`render::shade_lobes_into`], [`render::shade_into`] |
//! | deforming receivers: 51×51 waving cloth, skinned meshes with cylindrical tiled UVs | [`scenes`] | [`scenes::BiscaleScene`], [`scenes::cloth_mesh`], [`scenes::cylindrical_uvs`] |
//! | the frame driver shared by `prt biscale`, `prt bench biscale` and the viewer: pose → light → raster → shade, the error table's truth images, the built-in materials, the viewer's switches (macro shadows, material layout, lobe count) | [`pipeline`] | [`pipeline::Pipeline`], [`pipeline::builtin_materials`], [`pipeline::MaterialLayout`] |
//!
//! # Choices where the reconstruction (design/methods/biscale.md) marks inference
//!
//! - **BTF value**: cosine included (`L_o = Σ_j w_j b_j L_in(d_j)`), so the RTT is a plain
//!   projection and a flat Lambertian patch gives `a cos θ_l / π`. Texels are addressed on
//!   the reference plane halfway between the lowest and highest height (parallax about the
//!   mid plane, as rectified measured BTFs are).
//! - **Direction layout**: equal-solid-angle bins in (cos θ, φ), index `i_theta * n_phi + i_phi`
//!   (see [`btf::DirSampling`]), because equal weights make the RTT quadrature and the
//!   all-frequency binning of local directions both trivial; 8 × 8 lights by default, 4 × 4
//!   views. The Bonn set (81 directions) is available for measured data.
//! - **Height field**: a grid triangulated per cell, traced by marching (quarter-cell steps)
//!   and bisection; periodic, so tiles have no seams. The same triangles as a mesh are the
//!   independent reference (tests cast rays through `prt-accel`).
//! - **Micro BRDFs**: Lambertian, modified (reciprocal) Phong, Ashikhmin–Shirley 2000 with a
//!   Schlick Fresnel; the anisotropy tangent is the macro +x projected into each facet.
//!   No interreflection (single scattering only).
//! - **Lobes per view bin**: eq. 4.2 drops the view argument; a BTF is view dependent, so
//!   lobes are fitted per (texel, view bin) and shading takes the nearest view bin.
//! - **ZH scale**: the lobe's `g_l` absorbs `√(4π/(2l+1))` (eq. 4.2 read literally).
//! - **Axis search**: a derivative-free pattern search instead of BFGS (no dependency, robust
//!   on the sphere), closed-form band-wise ZH for fixed axes; colour channels share axes.
//!
//! # What this crate does not do
//!
//! No file IO (`prt-io` stores BTFs and RTTs as bake archives and reads UBO2003), no GPU
//! code (the GPU path of eq. 4.5 is `prt_gpu::GpuBiscale`, fed by this crate's per-vertex
//! pass), no interreflection inside the height field. The rasteriser of [`render`] serves
//! the frame loop only (one sample per pixel, no culling, `prt_render::rasterize`'s
//! arithmetic); the `prt biscale` command of `prt-cli` writes the frames, error and timing
//! tables that [`pipeline::Pipeline`] computes.
//!
//! Tangent frames may be mirrored (det −1, tangent `w < 0`, as on the cloth): the lobe and
//! normal-map paths rotate local vectors by the frame as it is; the full-RTT path rotates by
//! the frame with its bitangent flipped and then mirrors the SH vector (`m < 0` negated).

pub mod btf;
pub mod frame;
pub mod lobes;
pub mod pipeline;
pub mod render;
pub mod rtt;
pub mod scenes;
pub mod shade;
