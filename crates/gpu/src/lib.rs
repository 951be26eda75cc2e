//! The wgpu (WebGPU) runtime of `prt`: a headless device, `#[repr(C)]` layouts shared
//! with the WGSL shaders, and SHEXP as compute passes (dissertation chapter 3; Ren et al.,
//! "Real-time soft shadows in dynamic scenes using spherical harmonic exponentiation",
//! SIGGRAPH 2006).
//!
//! # Entry points
//!
//! - [`GpuContext::new_headless`]: a device on the first adapter wgpu finds (Vulkan,
//!   Metal, DX12 or GL; Mesa's lavapipe on machines without a GPU), or
//!   [`GpuError::NoAdapter`]. [`GpuContext::from_device`] wraps a device made by a window
//!   library (the viewer). [`device::context_or_skip`] is the tests' visible skip
//!   (`PRT_REQUIRE_GPU=1` turns it into a failure).
//! - [`GpuShexp`]: the tables of a [`prt_shexp::FrameContext`] uploaded as they are (the
//!   log-cap rows, the OL table, the `LH(N)` cube map, Γ) and the SHEXP passes for 2 to 8
//!   bands: sphere posing from rest spheres and one transform per moving part
//!   ([`GpuShexp::shade_posed`]), distance culling per block of receivers, accumulation of
//!   the per-sphere SH logs with the CPU's shrink and fade (or the per-blocker product
//!   baseline), exponentiation by OL, HYB, PS*-2 or PS*, and shading: diffuse `LH(N) · g`
//!   or glossy through the CPU's reflection-indexed lobe cube map (eq. 3.49). Run per
//!   frame by [`GpuShexp::shade`] in chunks under the adapter's storage-binding limit.
//! - [`gbuffer`]: per-pixel SHEXP, the receivers being the pixels of a G-buffer
//!   ([`GpuShexp::shade_gbuffer`]).
//! - [`transfer`]: classic PRT relighting ([`GpuTransfer`]), the second pipeline.
//! - [`biscale`]: bi-scale shading of eq. 4.5 per pixel ([`GpuBiscale`]), over a host raster or its own.
//! - [`allfreq`]: all-frequency relighting, Algorithm 4 and the 64-D shading per vertex
//!   ([`GpuAllFreq`]), from the lists of `prt_allfreq::FlatAlgorithm4`.
//! - [`layout`]: the structs shared with WGSL; `tests/layout.rs` checks their sizes and
//!   offsets against the shaders parsed by naga.
//! - [`wgsl`]: shader assembly. The SH basis, product and squaring functions are
//!   generated (`src/generated/*.wgsl`) by `cargo run -p prt-xtask -- codegen` from the
//!   same generators and tensor as `prt-sh`'s Rust kernels, and `--check` covers them.
//!
//! # What it does not do
//!
//! No windowing, no files, no backend-specific features (only `TIMESTAMP_QUERY`, used when
//! the adapter offers it). Not on the GPU: hierarchical (bounding-sphere) culling and the
//! self-visibility logs of `prt_shexp` (frames that ask for them stay on the CPU), the
//! exact eigen exponentiation, and the light rotation of classic PRT (host side: a few
//! hundred multiplies).

pub mod allfreq;
pub mod biscale;
pub mod device;
pub mod gbuffer;
pub mod layout;
pub mod shexp;
pub mod transfer;
pub mod wgsl;

pub use allfreq::{AllFreqLists, GpuAllFreq};
pub use biscale::{BiscaleFrame, GpuBiscale, GpuLobes, GpuPixel, RasterFrame};
pub use device::{GpuContext, REQUIRE_GPU_ENV, context_or_skip};
pub use gbuffer::{GBuffer, GBufferMesh};
pub use layout::{
    GBufferParams, GlossyParams, GpuReceiver, GpuRestSphere, GpuSphere, ShexpParams,
    SphereTransform, TransferParams, WgslLayout,
};
pub use shexp::{FrameOptions, GpuFrame, GpuShexp, StageTimings, Timing, TimingClock};
pub use transfer::GpuTransfer;

/// What can go wrong on the GPU side, by cause.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter: no GPU driver and no software Vulkan (lavapipe).
    #[error(
        "no GPU adapter found ({0}); on Debian/Ubuntu `apt-get install mesa-vulkan-drivers libvulkan1` provides lavapipe"
    )]
    NoAdapter(String),
    /// The adapter refused to create a device.
    #[error("cannot create a GPU device: {0}")]
    Device(String),
    /// The adapter rejected a shader or pipeline.
    #[error("GPU shader or pipeline rejected: {0}")]
    Shader(String),
    /// A request this runtime does not implement.
    #[error("unsupported on the GPU: {0}")]
    Unsupported(String),
    /// Bad arguments.
    #[error("invalid GPU input: {0}")]
    Invalid(String),
    /// A size beyond an adapter limit.
    #[error("GPU limit exceeded: {0}")]
    Limit(String),
    /// Waiting for or mapping a result buffer failed.
    #[error("GPU readback failed: {0}")]
    Readback(String),
}
