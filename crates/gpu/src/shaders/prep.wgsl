// Sphere posing and distance culling, before the accumulation (the structs come from
// types.wgsl). `pose` writes the posed spheres from the rest spheres and this frame's
// transforms; `cull` writes, per block of `cull_block` receivers and per 32 spheres, the
// bits of the spheres some receiver of the block keeps: the block pre-pass of
// prt_shexp::cull::block_spheres with the same fast reject and the same `cap_weight`
// (its 8-lane form, operation for operation).

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read_write> spheres: array<Sphere>;
@group(0) @binding(2) var<storage, read> receivers: array<Receiver>;
@group(0) @binding(3) var<storage, read> rest: array<RestSphere>;
@group(0) @binding(4) var<storage, read_write> cull_bits: array<u32>;
@group(0) @binding(5) var<storage, read> transforms: array<SphereTransform>;

@compute @workgroup_size(64)
fn pose(@builtin(global_invocation_id) gid: vec3<u32>) {
    let s = gid.x;
    if (s >= params.n_spheres) {
        return;
    }
    let r = rest[s];
    if (r.transform >= params.n_transforms) {
        // No transform: a sphere every pass drops (radius 0).
        spheres[s] = Sphere(r.center, 0.0);
        return;
    }
    let m = transforms[r.transform];
    // glam's Affine3A::transform_point3: x_axis·x + y_axis·y + z_axis·z + translation.
    let c = m.x_axis.xyz * r.center.x + m.y_axis.xyz * r.center.y + m.z_axis.xyz * r.center.z
        + m.translation.xyz;
    spheres[s] = Sphere(c, r.radius * m.translation.w);
}

// prt_shexp::cull::cap_weight (8-lane form).
fn cap_weight(p: vec3<f32>, n: vec3<f32>, c: vec3<f32>, rad: f32) -> f32 {
    let r2 = rad * rad;
    let v = c - p;
    let h = v.x * n.x + v.y * n.y + v.z * n.z;
    let d2 = v.x * v.x + v.y * v.y + v.z * v.z;
    if (h + rad <= 0.0) {
        return 0.0;
    }
    if (d2 <= r2) {
        return 1.0;
    }
    let sin2 = min(r2 / d2, 1.0);
    let cos_a = sqrt(max(1.0 - sin2, 0.0));
    let cos_t = min(max(h / sqrt(d2), -1.0), 1.0);
    let sin_t = sqrt(max(1.0 - cos_t * cos_t, 0.0));
    var c_max = max(cos_t * cos_a + sin_t * sqrt(sin2), 0.0);
    if (cos_t >= cos_a) {
        c_max = 1.0;
    }
    return min(sin2, 2.0 * (1.0 - cos_a) * c_max);
}

// One invocation per (block, word): x = block, y = word of 32 spheres.
@compute @workgroup_size(64)
fn cull(@builtin(global_invocation_id) gid: vec3<u32>) {
    let block = gid.x;
    let word = gid.y;
    let bs = params.cull_block;
    let n_blocks = (params.n_receivers + bs - 1u) / bs;
    if (block >= n_blocks || word >= params.cull_words) {
        return;
    }
    let first = block * bs;
    let last = min(first + bs, params.n_receivers);
    let thr = params.min_weight;
    var bits = 0u;
    for (var k = 0u; k < 32u; k++) {
        let si = word * 32u + k;
        if (si >= params.n_spheres) {
            break;
        }
        let s = spheres[si];
        let rad = s.radius;
        // Invalid spheres are dropped (NaN compares false).
        if (!(rad > 0.0) || !(abs(s.center.x) <= 3.4028235e38 && abs(s.center.y) <= 3.4028235e38
            && abs(s.center.z) <= 3.4028235e38)) {
            continue;
        }
        // As the CPU, per group of 8 receivers: the fast reject over the group, then
        // `cap_weight` on every receiver of the group.
        var kept = false;
        for (var g = first; g < last && !kept; g += 8u) {
            let g_end = min(g + 8u, last);
            var maybe = false;
            for (var i = g; i < g_end; i++) {
                let v = s.center - receivers[i].position;
                let n = receivers[i].normal;
                let d2 = v.x * v.x + v.y * v.y + v.z * v.z;
                let h = v.x * n.x + v.y * n.y + v.z * n.z;
                // w ≤ r²/d², and w = 0 below the plane.
                if (rad * rad >= thr * d2 && h + rad > 0.0) {
                    maybe = true;
                }
            }
            if (!maybe) {
                continue;
            }
            for (var i = g; i < g_end; i++) {
                if (cap_weight(receivers[i].position, receivers[i].normal, s.center, rad) >= thr) {
                    kept = true;
                }
            }
        }
        if (kept) {
            bits = bits | (1u << k);
        }
    }
    cull_bits[block * params.cull_words + word] = bits;
}
