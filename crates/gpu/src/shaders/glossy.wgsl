// Glossy lookups (dissertation §3.6.3, eq. 3.49): per receiver, the reflection of the eye
// direction about the normal, the glossy cube map `B_r * L` at it (bilinear within a face,
// as prt_shexp's ShCubeTable), and its dot product with the receiver's SH visibility.
// The prelude (crate::wgsl::glossy_source) prepends NB, NC, the shared structs and
// `cube_face_st` from shexp.wgsl.

struct GlossyParams {
    eye: vec3<f32>,
    n_receivers: u32,
    face_size: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> gp: GlossyParams;
@group(0) @binding(1) var<storage, read> receivers: array<Receiver>;
@group(0) @binding(2) var<storage, read> vis: array<f32>;
// 6 × face² texels of 3 × NC floats (channel-major), prt_shexp::GlossyCubeMap's layout.
@group(0) @binding(3) var<storage, read> gmap: array<f32>;
@group(0) @binding(4) var<storage, read_write> glossy: array<vec4<f32>>;

// prt_shexp::lighting::reflect: 2 (N·V) N − V, normalised (N when degenerate).
fn reflect_dir(n: vec3<f32>, v: vec3<f32>) -> vec3<f32> {
    let r = 2.0 * dot(n, v) * n - v;
    let l = length(r);
    if (!(l > 0.0) || !(l <= 3.4028235e38)) {
        return n;
    }
    return r / l;
}

@compute @workgroup_size(64)
fn shade_glossy(@builtin(global_invocation_id) gid: vec3<u32>) {
    let r = gid.x;
    if (r >= gp.n_receivers) {
        return;
    }
    let p = receivers[r].position;
    let n = receivers[r].normal;
    // (eye − p) normalised, N when the eye sits on the receiver (glam's normalize_or).
    let e = gp.eye - p;
    let el = length(e);
    var v = n;
    if (el > 0.0 && el <= 3.4028235e38) {
        v = e / el;
    }
    let taps = cube_taps(reflect_dir(n, v), gp.face_size);
    let wa = taps.weight.x;
    let wb = taps.weight.y;
    let wc = taps.weight.z;
    let wd = taps.weight.w;
    let stride = 3u * NC;
    let ta = taps.texel.x * stride;
    let tb = taps.texel.y * stride;
    let tc = taps.texel.z * stride;
    let td = taps.texel.w * stride;
    var rgb = vec3<f32>(0.0, 0.0, 0.0);
    for (var c = 0u; c < 3u; c++) {
        var sum = 0.0;
        for (var k = 0u; k < NC; k++) {
            let at = c * NC + k;
            let b = wa * gmap[ta + at] + wb * gmap[tb + at] + wc * gmap[tc + at] + wd * gmap[td + at];
            sum = sum + b * vis[r * NC + k];
        }
        rgb[c] = sum;
    }
    glossy[r] = vec4<f32>(rgb, 0.0);
}
