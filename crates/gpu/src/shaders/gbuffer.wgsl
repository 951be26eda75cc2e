// Per-pixel SHEXP receivers: a G-buffer raster pass writes each pixel's world position
// and unit normal (alpha 1 where a triangle covers it, 0 elsewhere), then `gather` turns
// pixels [first, first + count) into the Receiver array of the SHEXP passes, on the GPU.

struct GBufferParams {
    view_proj: mat4x4<f32>,
    width: u32,
    first: u32,
    count: u32,
    _pad0: u32,
}

@group(0) @binding(0) var<uniform> gb: GBufferParams;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
}

@vertex
fn vs_gbuffer(@location(0) p: vec3<f32>, @location(1) n: vec3<f32>) -> VsOut {
    var o: VsOut;
    o.clip = gb.view_proj * vec4<f32>(p, 1.0);
    o.world = p;
    o.normal = n;
    return o;
}

struct FsOut {
    @location(0) position: vec4<f32>,
    @location(1) normal: vec4<f32>,
}

@fragment
fn fs_gbuffer(i: VsOut) -> FsOut {
    var o: FsOut;
    o.position = vec4<f32>(i.world, 1.0);
    let l = length(i.normal);
    var n = vec3<f32>(0.0, 1.0, 0.0);
    if (l > 0.0) {
        n = i.normal / l;
    }
    o.normal = vec4<f32>(n, 1.0);
    return o;
}

@group(0) @binding(1) var positions: texture_2d<f32>;
@group(0) @binding(2) var normals: texture_2d<f32>;
@group(0) @binding(3) var<storage, read_write> receivers: array<Receiver>;

// Background pixels (alpha 0) become a receiver far below the scene facing down: every
// sphere is below its tangent plane and culled at the first test.
@compute @workgroup_size(64)
fn gather(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if (k >= gb.count) {
        return;
    }
    let pixel = gb.first + k;
    let xy = vec2<i32>(i32(pixel % gb.width), i32(pixel / gb.width));
    let p = textureLoad(positions, xy, 0);
    let n = textureLoad(normals, xy, 0);
    var r: Receiver;
    if (p.w > 0.5) {
        r.position = p.xyz;
        r.normal = n.xyz;
    } else {
        r.position = vec3<f32>(0.0, -1e30, 0.0);
        r.normal = vec3<f32>(0.0, -1.0, 0.0);
    }
    receivers[k] = r;
}
