// All-frequency relighting, Algorithm 4 (dissertation §4.3, eqs. 4.12, 4.13, 4.15) and the
// per-vertex 64-D shading (eq. 4.10), in three passes over one table of vec4 (rgb, 0):
//   table[0 .. n_keys]            level · c_k L_k of every key 4k + level − 1 (host-written)
//   table[n_keys + i]             P_i, the partial product of multi-column bicluster i
// 1. partials: P_i = Σ table[key] over the bicluster's keys;
// 2. rows: L_r = Σ table[id] over row r's ids (its biclusters' P_i or single-column keys,
//    then its residual keys);
// 3. shade: radiance_p = Σ_j L_{64p + j} · response_j (shared, or per vertex).
// Indices are 2D-dispatched: i = gid.x + gid.y · (num_workgroups.x · 64).

// (n_keys, n_partials, n_rows, n_vertices)
@group(0) @binding(0) var<uniform> counts: vec4<u32>;
// (per_vertex_responses, 0, 0, 0)
@group(0) @binding(1) var<uniform> flags: vec4<u32>;
@group(0) @binding(2) var<storage, read> cluster_ptr: array<u32>;
@group(0) @binding(3) var<storage, read> cluster_keys: array<u32>;
@group(0) @binding(4) var<storage, read> row_ptr: array<u32>;
@group(0) @binding(5) var<storage, read> row_ids: array<u32>;
@group(0) @binding(6) var<storage, read_write> table: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> rows: array<vec4<f32>>;
// 64 per vertex, or 64 shared.
@group(0) @binding(8) var<storage, read> responses: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read_write> radiance: array<vec4<f32>>;

fn flat_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * (nwg.x * 64u);
}

@compute @workgroup_size(64)
fn partials(@builtin(global_invocation_id) gid: vec3<u32>,
            @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if (i >= counts.y) {
        return;
    }
    var s = vec4<f32>(0.0);
    for (var e = cluster_ptr[i]; e < cluster_ptr[i + 1u]; e++) {
        s = s + table[cluster_keys[e]];
    }
    table[counts.x + i] = s;
}

@compute @workgroup_size(64)
fn relight(@builtin(global_invocation_id) gid: vec3<u32>,
           @builtin(num_workgroups) nwg: vec3<u32>) {
    let r = flat_index(gid, nwg);
    if (r >= counts.z) {
        return;
    }
    var s = vec4<f32>(0.0);
    for (var e = row_ptr[r]; e < row_ptr[r + 1u]; e++) {
        s = s + table[row_ids[e]];
    }
    rows[r] = s;
}

@compute @workgroup_size(64)
fn shade(@builtin(global_invocation_id) gid: vec3<u32>,
         @builtin(num_workgroups) nwg: vec3<u32>) {
    let p = flat_index(gid, nwg);
    if (p >= counts.w) {
        return;
    }
    let base = select(0u, p * 64u, flags.x != 0u);
    var s = vec3<f32>(0.0);
    for (var j = 0u; j < 64u; j++) {
        s = s + rows[p * 64u + j].xyz * responses[base + j].xyz;
    }
    radiance[p] = vec4<f32>(s, 0.0);
}
