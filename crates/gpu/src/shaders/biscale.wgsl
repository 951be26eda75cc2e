// Bi-scale shading of eq. 4.5 (dissertation §4.2.3) per pixel: the ZH lobes of the RTT
// cell, rotated by the deformed tangent frame, dotted with the interpolated per-vertex
// shadowed lighting f = g ⋆ L. The WGSL twin of prt_biscale::frame::shade_pixel with
// ShadePath::Lobes (same interpolation, frame, texel wrap and view bin rules; the lobe
// axes are rotated by the frame as it is, det −1 included).
// Prepended by crates/gpu/src/biscale.rs: `const NB`, `const NC`, `sh_basis(d)`.

struct BiscaleParams {
    n_pixels: u32,
    n_lobes: u32,
    res_u: u32,
    res_v: u32,
    n_theta: u32,
    n_phi: u32,
    n_view: u32,
    _pad0: u32,
    eye: vec4<f32>,
    view_proj: mat4x4<f32>,
}

struct BiscaleVertex {
    p: vec4<f32>,
    n: vec4<f32>,
    t: vec4<f32>,
    uv: vec4<f32>,
}

struct BiscalePixel {
    tri: u32,
    b0: f32,
    b1: f32,
    b2: f32,
}

@group(0) @binding(0) var<uniform> params: BiscaleParams;
@group(0) @binding(1) var<storage, read> vertices: array<BiscaleVertex>;
@group(0) @binding(2) var<storage, read> tris: array<u32>;
@group(0) @binding(3) var<storage, read> fvals: array<f32>;
@group(0) @binding(4) var<storage, read> axes: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> zh: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read> pixels: array<BiscalePixel>;
@group(0) @binding(7) var<storage, read_write> radiance: array<vec4<f32>>;

// glam's any_orthonormal_vector (Duff et al. 2017).
fn any_orthonormal(n: vec3<f32>) -> vec3<f32> {
    let sign = select(-1.0, 1.0, n.z >= 0.0);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    return vec3<f32>(b, sign + n.y * n.y * a, -n.y);
}

// prt_biscale::frame::texel_of, one axis: nearest texel of a wrapped coordinate.
fn wrap_texel(x: f32, r: u32) -> u32 {
    let f = x - floor(x);
    return min(u32(max(f * f32(r), 0.0)), r - 1u);
}

// Eq. 4.5 at barycentrics `b` of triangle `tri`.
fn shade_at(tri: u32, b: vec3<f32>) -> vec3<f32> {
    let vi = vec3<u32>(tris[3u * tri], tris[3u * tri + 1u], tris[3u * tri + 2u]);
    let a0 = vertices[vi.x];
    let a1 = vertices[vi.y];
    let a2 = vertices[vi.z];
    // prt_biscale::frame::surface_point.
    let p = a0.p.xyz * b.x + a1.p.xyz * b.y + a2.p.xyz * b.z;
    var n = a0.n.xyz * b.x + a1.n.xyz * b.y + a2.n.xyz * b.z;
    let nl = length(n);
    if (nl > 0.0) {
        n = n / nl;
    } else {
        n = vec3<f32>(0.0, 0.0, 1.0);
    }
    var t = a0.t.xyz * b.x + a1.t.xyz * b.y + a2.t.xyz * b.z;
    t = t - n * dot(n, t);
    let tl = length(t);
    if (tl > 0.0) {
        t = t / tl;
    } else {
        t = any_orthonormal(n);
    }
    let w = select(1.0, -1.0, a0.t.w < 0.0);
    let bt = cross(n, t) * w;
    let uv = a0.uv.xy * b.x + a1.uv.xy * b.y + a2.uv.xy * b.z;
    let texel = wrap_texel(uv.y, params.res_v) * params.res_u + wrap_texel(uv.x, params.res_u);
    // prt_biscale::frame::view_bin (EqualArea): the local view direction, clamped just above
    // the horizon.
    var wo = params.eye.xyz - p;
    let wl = length(wo);
    if (wl > 0.0) {
        wo = wo / wl;
    } else {
        wo = n;
    }
    var l = vec3<f32>(dot(wo, t), dot(wo, bt), dot(wo, n));
    if (l.z < 1e-3) {
        l.z = 1e-3;
    }
    l = l / length(l);
    let z = l.z / length(l);
    let it = min(u32(max((1.0 - z) * f32(params.n_theta), 0.0)), params.n_theta - 1u);
    var phi = atan2(l.y, l.x);
    if (phi < 0.0) {
        phi = phi + 6.2831855;
    }
    let ip = min(u32(max(phi / 6.2831855 * f32(params.n_phi), 0.0)), params.n_phi - 1u);
    let cell = texel * params.n_view + it * params.n_phi + ip;
    // Interpolated f, the three channels side by side.
    var f: array<vec3<f32>, NC>;
    let s0 = vi.x * 3u * NC;
    let s1 = vi.y * 3u * NC;
    let s2 = vi.z * 3u * NC;
    for (var k = 0u; k < NC; k = k + 1u) {
        for (var c = 0u; c < 3u; c = c + 1u) {
            let o = c * NC + k;
            f[k][c] = fvals[s0 + o] * b.x + fvals[s1 + o] * b.y + fvals[s2 + o] * b.z;
        }
    }
    // Eq. 4.5: Σ_i Σ_l G_il · (y_l(Q s_i) · f_l), per channel.
    var out = vec3<f32>(0.0);
    for (var j = 0u; j < params.n_lobes; j = j + 1u) {
        let a = axes[cell * params.n_lobes + j].xyz;
        var y = sh_basis(t * a.x + bt * a.y + n * a.z);
        for (var band = 0u; band < NB; band = band + 1u) {
            var s = vec3<f32>(0.0);
            for (var k = band * band; k < (band + 1u) * (band + 1u); k = k + 1u) {
                s = s + y[k] * f[k];
            }
            out = out + zh[(cell * params.n_lobes + j) * NB + band].xyz * s;
        }
    }
    return out;
}

@compute @workgroup_size(64)
fn shade_lobes(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= params.n_pixels) {
        return;
    }
    let px = pixels[i];
    if (px.tri == 0xffffffffu) {
        radiance[i] = vec4<f32>(0.0);
        return;
    }
    radiance[i] = vec4<f32>(shade_at(px.tri, vec3<f32>(px.b0, px.b1, px.b2)), 1.0);
}

// The raster path: the deformed mesh drawn by vertex pulling (no culling, depth test),
// each fragment shaded by `shade_at` at its perspective-correct barycentrics.
struct RasterOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) bary: vec3<f32>,
    @location(1) @interpolate(flat) tri: u32,
}

@vertex
fn vs_biscale(@builtin(vertex_index) k: u32) -> RasterOut {
    var o: RasterOut;
    let tri = k / 3u;
    let corner = k % 3u;
    let v = vertices[tris[k]];
    o.clip = params.view_proj * vec4<f32>(v.p.xyz, 1.0);
    o.bary = vec3<f32>(select(0.0, 1.0, corner == 0u), select(0.0, 1.0, corner == 1u),
        select(0.0, 1.0, corner == 2u));
    o.tri = tri;
    return o;
}

struct FragOut {
    @location(0) radiance: vec4<f32>,
    @location(1) pixel: vec4<u32>,
}

@fragment
fn fs_biscale(i: RasterOut) -> FragOut {
    var o: FragOut;
    o.radiance = vec4<f32>(shade_at(i.tri, i.bary), 1.0);
    o.pixel = vec4<u32>(i.tri, bitcast<u32>(i.bary.x), bitcast<u32>(i.bary.y),
        bitcast<u32>(i.bary.z));
    return o;
}
