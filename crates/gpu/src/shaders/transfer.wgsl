// Classic PRT relighting (Sloan, Kautz and Snyder 2002, eq. 4 / dissertation eq. 2.6):
// per vertex and colour channel, the dot product of the vertex's transfer vector T_p with
// the SH light L (already rotated and scaled on the host), in the order of
// prt_transfer::relight's sum (k = 0, 1, …).

struct TransferParams {
    n_vertices: u32,
    n_coeffs: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> tp: TransferParams;
// n_vertices × n_coeffs, vertex-major (prt_transfer::TransferBake::vectors).
@group(0) @binding(1) var<storage, read> vectors: array<f32>;
// 3 × n_coeffs, channel-major.
@group(0) @binding(2) var<storage, read> light: array<f32>;
@group(0) @binding(3) var<storage, read_write> radiance: array<vec4<f32>>;

@compute @workgroup_size(64)
fn relight(@builtin(global_invocation_id) gid: vec3<u32>) {
    let v = gid.x;
    if (v >= tp.n_vertices) {
        return;
    }
    let nc = tp.n_coeffs;
    var rgb = vec3<f32>(0.0, 0.0, 0.0);
    for (var c = 0u; c < 3u; c++) {
        var s = 0.0;
        for (var k = 0u; k < nc; k++) {
            s = s + vectors[v * nc + k] * light[c * nc + k];
        }
        rgb[c] = s;
    }
    radiance[v] = vec4<f32>(rgb, 0.0);
}
