// SHEXP on the GPU: log accumulation, exponentiation and diffuse shading, one receiver
// per invocation. The prelude (crate::wgsl::shexp_source) prepends `NB`, `NC`, the
// generated basis / product / squaring functions for this band count and the wrappers
// `sh_basis`, `sh_square`, `sh_product`. Every constant comes from the CPU tables
// through `params` and `tables`; the arithmetic mirrors prt_shexp::frame and prt_sh::exp
// (same order of operations where it matters).

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> spheres: array<Sphere>;
@group(0) @binding(2) var<storage, read> receivers: array<Receiver>;
// Log-cap rows (premultiplied by the ZH rotation factor), OL (a, b) pairs, LH texels.
@group(0) @binding(3) var<storage, read> tables: array<f32>;
// Per block of params.cull_block receivers, one bit per sphere it keeps (prep.wgsl `cull`).
@group(0) @binding(4) var<storage, read> cull_bits: array<u32>;
@group(0) @binding(5) var<storage, read_write> logs: array<f32>;
@group(0) @binding(6) var<storage, read_write> vis: array<f32>;
@group(0) @binding(7) var<storage, read_write> radiance: array<vec4<f32>>;

const METHOD_OL: u32 = 0u;
const METHOD_HYB: u32 = 1u;
const METHOD_PS2: u32 = 2u;
const METHOD_PS_STAR: u32 = 3u;
const METHOD_PS_ADAPTIVE: u32 = 4u;

// ---------------------------------------------------------------- accumulation

// asin for x in [0, 1] to about 2.5e-7 relative (Cephes asinf). The built-in asin may be
// as coarse as atan's 4096 ulp on Vulkan (lavapipe measured 1e-3 in the logs with it).
fn asin_accurate(a: f32) -> f32 {
    var x = a;
    var z = x * x;
    let big = a > 0.5;
    if (big) {
        z = 0.5 * (1.0 - a);
        x = sqrt(z);
    }
    var p = ((((4.2163199048e-2 * z + 2.4181311049e-2) * z + 4.5470025998e-2) * z
        + 7.4953002686e-2) * z + 1.6666752422e-1) * z * x + x;
    if (big) {
        p = 1.5707963267948966 - 2.0 * p;
    }
    return p;
}

// Spheres per tile: one per invocation of a workgroup.
const TILE: u32 = 64u;

// Tiled accumulation (pipeline constant; the flat loop reads every sphere from the
// storage buffer, the tiled one stages 64 spheres at a time in workgroup memory, each
// invocation loading one).
override TILED: bool = true;

var<workgroup> tile: array<Sphere, TILE>;

@compute @workgroup_size(64)
fn accumulate(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let r = gid.x;
    // Invocations past the end still load their tile share (uniform barriers), then stop.
    let in_range = r < params.n_receivers;
    let rr = min(r, params.n_receivers - 1u);
    let p = receivers[rr].position;
    let n = receivers[rr].normal;
    var acc: array<f32, NC>;
    let products = params.products == 1u;
    if (products) {
        acc[0] = params.sqrt_4pi;
    }
    let max_index = f32(params.log_samples - 1u);
    let use_cull = params.cull_block > 0u;
    var bits_at = 0u;
    if (use_cull) {
        bits_at = (rr / params.cull_block) * params.cull_words;
    }
    let step = select(params.n_spheres, TILE, TILED);
    for (var base = 0u; base < params.n_spheres; base += step) {
        let count = min(step, params.n_spheres - base);
        if (TILED) {
            workgroupBarrier();
            if (lid < count) {
                tile[lid] = spheres[base + lid];
            }
            workgroupBarrier();
        }
        for (var k = 0u; k < count; k++) {
            let si = base + k;
            if (use_cull && ((cull_bits[bits_at + si / 32u] >> (si % 32u)) & 1u) == 0u) {
                continue;
            }
            var sph: Sphere;
            if (TILED) {
                sph = tile[k];
            } else {
                sph = spheres[si];
            }
            let rad = sph.radius;
            let v = sph.center - p;
            let h = v.x * n.x + v.y * n.y + v.z * n.z;
            // Below the tangent plane: culled (prt_shexp::cull::effective_sphere).
            if (!(h + rad > 0.0)) {
                continue;
            }
            var shift = 0.0;
            var radius = rad;
            if (h < rad) {
                // Straddling: shrink to the part above the plane, fade near the plane circle.
                shift = 0.5 * (rad - h);
                radius = 0.5 * (rad + h);
                if (h < params.fade_blend * rad) {
                    let q = v - h * n;
                    let dist = sqrt(q.x * q.x + q.y * q.y + q.z * q.z);
                    let rho = sqrt(max(rad * rad - h * h, 0.0));
                    var fade_dist = 1.0;
                    if (rho > 0.0) {
                        fade_dist = min(max((dist - rho) / rho, 0.0), 1.0);
                    }
                    let blend = min(max(h * (1.0 / (params.fade_blend * rad)), 0.0), 1.0);
                    radius = radius * (fade_dist + (1.0 - fade_dist) * blend);
                }
            }
            if (!(radius > 0.0)) {
                continue;
            }
            let w = v + shift * n;
            let d = sqrt(w.x * w.x + w.y * w.y + w.z * w.z);
            var dir = n;
            var sin_a = 1.0;
            if (d > 0.0) {
                let inv_d = 1.0 / d;
                dir = w * inv_d;
                sin_a = min(radius * inv_d, 1.0);
            }
            if (products) {
                // prt_sh::experiment::multiply_by_cap: the cap's closed-form visibility ZH
                // (Bonnet's recurrence), rotated to `dir`, one SH product.
                let c = sqrt(max(1.0 - sin_a * sin_a, 0.0));
                var yb = sh_basis(dir);
                var g: array<f32, NC>;
                var p_prev = 1.0;
                var p_l = c;
                let zh0 = tables[params.const_offset + 16u] * (1.0 + c);
                g[0] = tables[params.const_offset] * zh0 * yb[0];
                for (var l = 1u; l < NB; l++) {
                    let p_next = (f32(2u * l + 1u) * c * p_l - f32(l) * p_prev) / f32(l + 1u);
                    let zl = -tables[params.const_offset + 8u + l] * (p_prev - p_next);
                    let sl = tables[params.const_offset + l] * zl;
                    for (var i = l * l; i < (l + 1u) * (l + 1u); i++) {
                        g[i] = sl * yb[i];
                    }
                    p_prev = p_l;
                    p_l = p_next;
                }
                acc = sh_product(acc, g);
                continue;
            }
            let alpha = asin_accurate(sin_a);
            let x = min(max(alpha * params.to_index, 0.0), max_index);
            let j = min(u32(x), params.log_samples - 2u);
            let t = x - f32(j);
            var y = sh_basis(dir);
            let row0 = params.log_offset + j * NB;
            for (var l = 0u; l < NB; l++) {
                let z0 = tables[row0 + l];
                let z1 = tables[row0 + NB + l];
                let zl = z0 + (z1 - z0) * t;
                for (var i = l * l; i < (l + 1u) * (l + 1u); i++) {
                    acc[i] = fma(zl, y[i], acc[i]);
                }
            }
        }
    }
    if (!in_range) {
        return;
    }
    for (var i = 0u; i < NC; i++) {
        logs[r * NC + i] = acc[i];
    }
    if (products) {
        // The product is the visibility itself: no exponentiation pass runs.
        for (var i = 0u; i < NC; i++) {
            vis[r * NC + i] = acc[i];
        }
    }
}

// ---------------------------------------------------------------- exponentiation

fn norm_without_dc(f: array<f32, NC>) -> f32 {
    var ff = f;
    var s = 0.0;
    for (var i = 1u; i < NC; i++) {
        s = s + ff[i] * ff[i];
    }
    return sqrt(s);
}

// prt_sh::hyb_squarings: k = max(0, ceil(log2(norm / T))), at most MAX_SQUARINGS.
fn hyb_squarings(norm: f32, threshold: f32) -> u32 {
    if (!(threshold > 0.0) || norm <= threshold || !(norm <= 3.4028235e38)) {
        return 0u;
    }
    return min(u32(max(ceil(log2(norm / threshold)), 0.0)), params.max_squarings);
}

// prt_sh::OlTable::lookup.
fn ol_lookup(norm: f32) -> vec2<f32> {
    if (!(params.ol_norm_max > 0.0)) {
        return vec2<f32>(1.0, 1.0);
    }
    let n = params.ol_len;
    let x = clamp(norm / params.ol_norm_max, 0.0, 1.0) * f32(n - 1u);
    let j = min(u32(x), n - 2u);
    let t = x - f32(j);
    let at = params.ol_offset + 2u * j;
    let a0 = tables[at];
    let b0 = tables[at + 1u];
    let a1 = tables[at + 2u];
    let b1 = tables[at + 3u];
    return vec2<f32>(a0 + (a1 - a0) * t, b0 + (b1 - b0) * t);
}

// prt_sh::exp_ol: a(|f̂|) u + b(|f̂|) f̂, times the exact DC factor.
fn exp_ol(f: array<f32, NC>) -> array<f32, NC> {
    var ff = f;
    let dc = exp(ff[0] / params.sqrt_4pi);
    let ab = ol_lookup(norm_without_dc(ff));
    let bd = ab.y * dc;
    var out: array<f32, NC>;
    out[0] = ab.x * dc * params.sqrt_4pi;
    for (var i = 1u; i < NC; i++) {
        out[i] = bd * ff[i];
    }
    return out;
}

// 2^-k exactly (k ≤ 30), from the exponent bits (exp2 need not be exact).
fn pow2_neg(k: u32) -> f32 {
    return bitcast<f32>((127u - k) << 23u);
}

fn square_times(f: array<f32, NC>, k: u32) -> array<f32, NC> {
    var g = f;
    for (var s = 0u; s < k; s++) {
        g = sh_square(g);
    }
    return g;
}

fn scaled(f: array<f32, NC>, dc: f32) -> array<f32, NC> {
    var g = f;
    for (var i = 0u; i < NC; i++) {
        g[i] = g[i] * dc;
    }
    return g;
}

// prt_sh::exp_hyb.
fn exp_hyb(f: array<f32, NC>) -> array<f32, NC> {
    var ff = f;
    let k = hyb_squarings(norm_without_dc(ff), params.threshold);
    let dc = exp(ff[0] / params.sqrt_4pi);
    let scale = pow2_neg(k);
    var x: array<f32, NC>;
    for (var i = 1u; i < NC; i++) {
        x[i] = ff[i] * scale;
    }
    return scaled(square_times(exp_ol(x), k), dc);
}

// prt_sh::exp_ps2: u + f̂/2^k, then k squarings.
fn exp_ps2(f: array<f32, NC>) -> array<f32, NC> {
    var ff = f;
    let k = hyb_squarings(norm_without_dc(ff), params.threshold);
    let dc = exp(ff[0] / params.sqrt_4pi);
    let scale = pow2_neg(k);
    var x: array<f32, NC>;
    x[0] = params.sqrt_4pi;
    for (var i = 1u; i < NC; i++) {
        x[i] = ff[i] * scale;
    }
    return scaled(square_times(x, k), dc);
}

// prt_sh::exp_ps_star: a `terms`-term product series on f̂/2^s (Horner), s squarings.
fn exp_ps_star(f: array<f32, NC>, s: u32) -> array<f32, NC> {
    var ff = f;
    let dc = exp(ff[0] / params.sqrt_4pi);
    let s_eff = min(s, params.max_squarings);
    let scale = pow2_neg(s_eff);
    var x: array<f32, NC>;
    for (var i = 1u; i < NC; i++) {
        x[i] = ff[i] * scale;
    }
    var p: array<f32, NC>;
    p[0] = params.sqrt_4pi;
    for (var k = max(params.terms, 1u) - 1u; k >= 1u; k--) {
        var t = sh_product(x, p);
        let inv = 1.0 / f32(k);
        for (var i = 0u; i < NC; i++) {
            p[i] = t[i] * inv;
        }
        p[0] = p[0] + params.sqrt_4pi;
    }
    return scaled(square_times(p, s_eff), dc);
}

@compute @workgroup_size(64)
fn exponentiate(@builtin(global_invocation_id) gid: vec3<u32>) {
    let r = gid.x;
    if (r >= params.n_receivers) {
        return;
    }
    var f: array<f32, NC>;
    for (var i = 0u; i < NC; i++) {
        f[i] = logs[r * NC + i];
    }
    var g: array<f32, NC>;
    switch params.method {
        case METHOD_OL: {
            g = exp_ol(f);
        }
        case METHOD_HYB: {
            g = exp_hyb(f);
        }
        case METHOD_PS2: {
            g = exp_ps2(f);
        }
        case METHOD_PS_STAR: {
            g = exp_ps_star(f, params.squarings);
        }
        case METHOD_PS_ADAPTIVE, default: {
            g = exp_ps_star(f, max(hyb_squarings(norm_without_dc(f), params.threshold), 1u));
        }
    }
    for (var i = 0u; i < NC; i++) {
        vis[r * NC + i] = g[i];
    }
}

// ---------------------------------------------------------------- shading

// prt_scene::cube_face_st: face index and (s, t) in [0, 1]² (OpenGL table 8.19).
fn cube_face_st(d: vec3<f32>) -> vec3<f32> {
    let ad = abs(d);
    var face = 0u;
    var sc = 0.0;
    var tc = 0.0;
    var ma = 0.0;
    if (ad.x >= ad.y && ad.x >= ad.z) {
        ma = ad.x;
        if (d.x >= 0.0) {
            face = 0u;
            sc = -d.z;
            tc = -d.y;
        } else {
            face = 1u;
            sc = d.z;
            tc = -d.y;
        }
    } else if (ad.y >= ad.z) {
        ma = ad.y;
        if (d.y >= 0.0) {
            face = 2u;
            sc = d.x;
            tc = d.z;
        } else {
            face = 3u;
            sc = d.x;
            tc = -d.z;
        }
    } else {
        ma = ad.z;
        if (d.z >= 0.0) {
            face = 4u;
            sc = d.x;
            tc = -d.y;
        } else {
            face = 5u;
            sc = -d.x;
            tc = -d.y;
        }
    }
    let s = clamp(0.5 * (sc / ma + 1.0), 0.0, 1.0);
    let t = clamp(0.5 * (tc / ma + 1.0), 0.0, 1.0);
    return vec3<f32>(f32(face), s, t);
}

// prt_scene::ShCubeTable::taps: the four bilinear taps of a cube map with `fs`-texel
// faces (texel centres at (i + 0.5) / fs, clamped at face edges) in direction `d`.
fn cube_taps(d: vec3<f32>, fs: u32) -> CubeTaps {
    let fst = cube_face_st(d);
    let face = u32(fst.x);
    let x = clamp(fst.y * f32(fs) - 0.5, 0.0, f32(fs - 1u));
    let y = clamp(fst.z * f32(fs) - 0.5, 0.0, f32(fs - 1u));
    let i0 = u32(x);
    let j0 = u32(y);
    let i1 = min(i0 + 1u, fs - 1u);
    let j1 = min(j0 + 1u, fs - 1u);
    let fx = x - f32(i0);
    let fy = y - f32(j0);
    let row0 = (face * fs + j0) * fs;
    let row1 = (face * fs + j1) * fs;
    return CubeTaps(
        vec4<u32>(row0 + i0, row0 + i1, row1 + i0, row1 + i1),
        vec4<f32>((1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy),
    );
}

@compute @workgroup_size(64)
fn shade_diffuse(@builtin(global_invocation_id) gid: vec3<u32>) {
    let r = gid.x;
    if (r >= params.n_receivers) {
        return;
    }
    let taps = cube_taps(receivers[r].normal, params.lh_face);
    let wa = taps.weight.x;
    let wb = taps.weight.y;
    let wc = taps.weight.z;
    let wd = taps.weight.w;
    let stride = 3u * NC;
    let ta = params.lh_offset + taps.texel.x * stride;
    let tb = params.lh_offset + taps.texel.y * stride;
    let tc = params.lh_offset + taps.texel.z * stride;
    let td = params.lh_offset + taps.texel.w * stride;
    var rgb = vec3<f32>(0.0, 0.0, 0.0);
    for (var c = 0u; c < 3u; c++) {
        var sum = 0.0;
        for (var k = 0u; k < NC; k++) {
            let at = c * NC + k;
            let lh = wa * tables[ta + at] + wb * tables[tb + at] + wc * tables[tc + at]
                + wd * tables[td + at];
            sum = sum + lh * vis[r * NC + k];
        }
        rgb[c] = sum;
    }
    radiance[r] = vec4<f32>(rgb, 0.0);
}
