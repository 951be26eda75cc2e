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
/// For the structs other modules share with their shaders (`biscale`).
pub(crate) use layout;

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

/// One rest sphere of the posing pass (`struct RestSphere` in WGSL): 32 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuRestSphere {
    /// Centre in the frame its transform maps from (an object's rest frame).
    pub center: [f32; 3],
    /// Rest radius (> 0).
    pub radius: f32,
    /// Index of the transform that poses it.
    pub transform: u32,
    /// Padding to the struct's 16-byte size multiple.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
    /// Padding.
    pub _pad2: u32,
}
layout!(
    GpuRestSphere,
    "RestSphere",
    [center, radius, transform, _pad0, _pad1, _pad2]
);

/// A sphere pose (`struct SphereTransform` in WGSL): an affine map by columns, as
/// `glam::Affine3A`, and the radius scale in `translation[3]`. 64 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct SphereTransform {
    /// First column of the linear part (`w` unused).
    pub x_axis: [f32; 4],
    /// Second column.
    pub y_axis: [f32; 4],
    /// Third column.
    pub z_axis: [f32; 4],
    /// Translation, and the radius scale in `w`.
    pub translation: [f32; 4],
}
layout!(
    SphereTransform,
    "SphereTransform",
    [x_axis, y_axis, z_axis, translation]
);

impl SphereTransform {
    /// The identity pose.
    pub const IDENTITY: SphereTransform = SphereTransform {
        x_axis: [1.0, 0.0, 0.0, 0.0],
        y_axis: [0.0, 1.0, 0.0, 0.0],
        z_axis: [0.0, 0.0, 1.0, 0.0],
        translation: [0.0, 0.0, 0.0, 1.0],
    };

    /// Centres map by `affine` (`Affine3A::transform_point3`), radii scale by
    /// `radius_scale` (for a rigid motion with uniform scale `s`: `s`; the CPU scene uses
    /// `prt_deform::radius_scale`).
    pub fn new(affine: glam::Affine3A, radius_scale: f32) -> Self {
        let m = affine.matrix3;
        let t = affine.translation;
        SphereTransform {
            x_axis: [m.x_axis.x, m.x_axis.y, m.x_axis.z, 0.0],
            y_axis: [m.y_axis.x, m.y_axis.y, m.y_axis.z, 0.0],
            z_axis: [m.z_axis.x, m.z_axis.y, m.z_axis.z, 0.0],
            translation: [t.x, t.y, t.z, radius_scale],
        }
    }

    /// A translation (radius unchanged).
    pub fn from_translation(t: glam::Vec3) -> Self {
        Self::new(glam::Affine3A::from_translation(t), 1.0)
    }
}

/// The uniform block of the SHEXP passes (`struct Params` in WGSL): 96 bytes.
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
    /// Receivers per distance-culling block (0: no distance culling).
    pub cull_block: u32,
    /// `u32` words of sphere bits per block, `⌈n_spheres / 32⌉`.
    pub cull_words: u32,
    /// `prt_shexp::cull::DistanceCull::min_weight`.
    pub min_weight: f32,
    /// Transforms of the posing pass.
    pub n_transforms: u32,
    /// Offset of the per-band constants: `zonal_rotation_scale(l)` (8), `√(π/(2l+1))` (8), `√π`.
    pub const_offset: u32,
    /// 1: per-blocker SH products instead of the log sum (the baseline).
    pub products: u32,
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
        cull_block,
        cull_words,
        min_weight,
        n_transforms,
        const_offset,
        products,
        _pad0,
    ]
);

/// The uniform block of the classic PRT pass (`struct TransferParams` in WGSL): 16 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct TransferParams {
    /// Vertices of this chunk.
    pub n_vertices: u32,
    /// Coefficients per transfer vector, `n²`.
    pub n_coeffs: u32,
    /// Padding to a 16-byte multiple.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
}
layout!(
    TransferParams,
    "TransferParams",
    [n_vertices, n_coeffs, _pad0, _pad1]
);

/// The uniform block of the glossy pass (`struct GlossyParams` in WGSL): 32 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GlossyParams {
    /// The eye, world space.
    pub eye: [f32; 3],
    /// Receivers of this chunk.
    pub n_receivers: u32,
    /// Texels per face edge of the glossy cube map.
    pub face_size: u32,
    /// Padding to a 16-byte multiple.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
    /// Padding.
    pub _pad2: u32,
}
layout!(
    GlossyParams,
    "GlossyParams",
    [eye, n_receivers, face_size, _pad0, _pad1, _pad2]
);

/// The uniform block of the G-buffer passes (`struct GBufferParams` in WGSL): 80 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GBufferParams {
    /// World to clip space, by columns.
    pub view_proj: [[f32; 4]; 4],
    /// Width in pixels.
    pub width: u32,
    /// First pixel of the chunk being gathered.
    pub first: u32,
    /// Pixels in the chunk.
    pub count: u32,
    /// Padding to a 16-byte multiple.
    pub _pad0: u32,
}
layout!(
    GBufferParams,
    "GBufferParams",
    [view_proj, width, first, count, _pad0]
);
