// Structs shared by every SHEXP module (prepended by crate::wgsl); their Rust twins are
// in crate::layout, and tests/layout.rs compares sizes and offsets through naga.

struct Params {
    n_receivers: u32,
    n_spheres: u32,
    method: u32,
    terms: u32,
    threshold: f32,
    squarings: u32,
    max_squarings: u32,
    fade_blend: f32,
    sqrt_4pi: f32,
    log_samples: u32,
    to_index: f32,
    ol_norm_max: f32,
    ol_len: u32,
    lh_face: u32,
    log_offset: u32,
    ol_offset: u32,
    lh_offset: u32,
    // Receivers per culling block (0: no distance culling).
    cull_block: u32,
    // u32 words of sphere bits per block: ceil(n_spheres / 32).
    cull_words: u32,
    // prt_shexp::cull::DistanceCull::min_weight.
    min_weight: f32,
    // Transforms of the posing pass.
    n_transforms: u32,
    // Offset of the per-band constants (zonal rotation scale, cap ZH factors).
    const_offset: u32,
    // 1: per-blocker products instead of the log sum (the baseline).
    products: u32,
    _pad0: u32,
}

struct Sphere {
    center: vec3<f32>,
    radius: f32,
}

struct Receiver {
    position: vec3<f32>,
    _pad0: f32,
    normal: vec3<f32>,
    _pad1: f32,
}

// A rest sphere and the index of the transform that poses it.
struct RestSphere {
    center: vec3<f32>,
    radius: f32,
    transform: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

// An affine transform by columns (glam::Affine3A), the radius scale in translation.w.
struct SphereTransform {
    x_axis: vec4<f32>,
    y_axis: vec4<f32>,
    z_axis: vec4<f32>,
    translation: vec4<f32>,
}


// Shader-internal (no host twin): the bilinear taps of a cube map (`cube_taps`), texel
// indices face-major then row-major, and their weights.
struct CubeTaps {
    texel: vec4<u32>,
    weight: vec4<f32>,
}
