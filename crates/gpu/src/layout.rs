//! `#[repr(C)]` structs shared with the WGSL shaders, with explicit padding.
//!
//! WGSL's host-shareable layout rules (WGSL §14.4): `vec3<f32>` has size 12 and alignment
//! 16, a struct's alignment is its largest member's, its size a multiple of that. Every
//! struct here spells the padding out as named fields, and the test
//! `tests/layout.rs` parses the shaders with naga and compares each struct's size and
//! member offsets with [`WgslLayout::members`].

use bytemuck::{Pod, Zeroable};

/// Size and member offsets of a Rust struct, for the naga layout test.
pub trait WgslLayout {
    /// The struct's name in WGSL.
    const WGSL_NAME: &'static str;
    /// `(member name, byte offset)` in declaration order.
    fn members() -> Vec<(&'static str, usize)>;
    /// Size in bytes.
    fn size() -> usize;
}

macro_rules! layout {
    ($t:ident, $name:literal, [$($f:ident),* $(,)?]) => {
        impl WgslLayout for $t {
            const WGSL_NAME: &'static str = $name;
            fn members() -> Vec<(&'static str, usize)> {
                vec![$((stringify!($f), std::mem::offset_of!($t, $f))),*]
            }
            fn size() -> usize {
                std::mem::size_of::<$t>()
            }
        }
    };
}

/// One blocker sphere (`struct Sphere` in WGSL): 16 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuSphere {
    /// World-space centre.
    pub center: [f32; 3],
    /// Radius (> 0; invalid spheres are dropped on upload, as the CPU kernel skips them).
    pub radius: f32,
}
layout!(GpuSphere, "Sphere", [center, radius]);

/// One receiver (`struct Receiver` in WGSL): position and unit normal, 32 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuReceiver {
    /// World-space position.
    pub position: [f32; 3],
    /// Padding to the 16-byte alignment of `vec3<f32>`.
    pub _pad0: f32,
    /// Unit normal.
    pub normal: [f32; 3],
    /// Padding to the struct's 16-byte size multiple.
    pub _pad1: f32,
}
layout!(GpuReceiver, "Receiver", [position, _pad0, normal, _pad1]);

/// The uniform block of the SHEXP passes (`struct Params` in WGSL): 72 bytes.
///
/// Every constant the shaders need arrives here from the CPU side (`√4π`, the fade band,
/// the table sizes and offsets), so no constant is typed twice.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct ShexpParams {
    /// Receivers of this chunk.
    pub n_receivers: u32,
    /// Blocker spheres.
    pub n_spheres: u32,
    /// Exponentiation: 0 OL, 1 HYB, 2 PS*-2, 3 PS* (fixed squarings), 4 PS* adaptive.
    pub method: u32,
    /// Series terms `K` (PS methods).
    pub terms: u32,
    /// `T` of HYB, PS*-2 and adaptive PS*.
    pub threshold: f32,
    /// Fixed squarings (PS*).
    pub squarings: u32,
    /// `prt_sh::exp::MAX_SQUARINGS`.
    pub max_squarings: u32,
    /// `prt_shexp::cull::FADE_BLEND`.
    pub fade_blend: f32,
    /// `prt_sh::SQRT_4PI` as f32.
    pub sqrt_4pi: f32,
    /// Rows of the log-cap table.
    pub log_samples: u32,
    /// `(log_samples − 1) / (π/2)`: α to a fractional row.
    pub to_index: f32,
    /// `OlTable::norm_max`.
    pub ol_norm_max: f32,
    /// Entries of the OL table.
    pub ol_len: u32,
    /// Texels per `LH` cube-map face edge.
    pub lh_face: u32,
    /// Offset (in f32s) of the log-cap rows in the tables buffer.
    pub log_offset: u32,
    /// Offset of the OL `(a, b)` pairs.
    pub ol_offset: u32,
    /// Offset of the `LH` texels.
    pub lh_offset: u32,
    /// Padding to a 16-byte multiple.
    pub _pad0: u32,
}
layout!(
    ShexpParams,
    "Params",
    [
        n_receivers,
        n_spheres,
        method,
        terms,
        threshold,
        squarings,
        max_squarings,
        fade_blend,
        sqrt_4pi,
        log_samples,
        to_index,
        ol_norm_max,
        ol_len,
        lh_face,
        log_offset,
        ol_offset,
        lh_offset,
        _pad0,
    ]
);
