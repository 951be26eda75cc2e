//! One frame of SHEXP shading for many receivers: the SIMD, multi-threaded runtime.
//!
//! Receivers are processed in blocks of 8 (structure of arrays over `wide::f32x8`);
//! each block loops over every blocker sphere, culls and shrinks it per lane with the
//! same rules as [`crate::cull`], looks up the log-cap table, rotates the zonal log to
//! the sphere's direction with the 8-lane basis, and accumulates. Then each receiver
//! is exponentiated and shaded through the `LH` cube map. Blocks run in parallel with
//! rayon. Nothing is precomputed per pose: blockers and receivers may all move.

use crate::{
    cull::FADE_BLEND,
    lighting::LhCubeMap,
    receiver::{VisibilityMethod, ambient_occlusion},
};
use glam::Vec3;
use prt_geom::Sphere;
use prt_sh::{MAX_COEFFS, SQRT_4PI, ShLight, Shexp, eval_basis_lanes, n_coeffs};
use rayon::prelude::*;
use wide::{CmpGt, CmpLt, f32x8};

/// Texels per cube-map face edge of the `LH` map: bilinear error ≲ 0.3% at 4 bands.
pub const LH_FACE_SIZE: usize = 64;

/// Receivers per SIMD block.
pub const LANES: usize = 8;
/// Receivers per rayon task (a multiple of [`LANES`]).
const TASK: usize = 256;

/// What a frame is shaded with: tables, lighting and the `LH` cube map.
#[derive(Clone, Debug)]
pub struct FrameContext {
    /// Tensor, log-cap and OL tables.
    pub shexp: Shexp,
    /// Windowed SH lighting.
    pub lighting: ShLight,
    /// `LH(N)` by normal.
    pub lh: LhCubeMap,
}

impl FrameContext {
    /// Builds the tables for the lighting's band count and the `LH` cube map.
    pub fn new(lighting: ShLight) -> Self {
        let shexp = Shexp::new(lighting.n_bands());
        let lh = LhCubeMap::build(&shexp.tensor, &lighting, LH_FACE_SIZE);
        FrameContext {
            shexp,
            lighting,
            lh,
        }
    }
}

/// The shading method of a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ShadeMethod {
    /// SH visibility by one of the [`VisibilityMethod`]s, shaded through `LH(N)`.
    Visibility(VisibilityMethod),
    /// Unshadowed irradiance times sphere ambient occlusion.
    AmbientOcclusion,
}

impl ShadeMethod {
    /// Label for reports.
    pub fn label(&self) -> String {
        match self {
            ShadeMethod::Visibility(v) => v.label(),
            ShadeMethod::AmbientOcclusion => "ambient-occlusion".into(),
        }
    }
}

/// How [`shade`] shades: the method, and optional hierarchical culling (SHEXP methods only).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shading {
    /// Shading method.
    pub method: ShadeMethod,
    /// Hierarchical culling ([`crate::hierarchy`]): a sphere tree cut per receiver cluster.
    pub hierarchy: Option<crate::hierarchy::HierarchyConfig>,
}

impl From<ShadeMethod> for Shading {
    fn from(method: ShadeMethod) -> Self {
        Shading {
            method,
            hierarchy: None,
        }
    }
}

impl Shading {
    /// Why this combination cannot be shaded, if it cannot: hierarchical culling needs a
    /// SHEXP method.
    pub fn check(&self) -> Result<(), String> {
        match (self.hierarchy, self.method) {
            (Some(_), ShadeMethod::Visibility(VisibilityMethod::Shexp(_))) | (None, _) => Ok(()),
            (Some(_), m) => Err(format!(
                "hierarchical culling needs a SHEXP method, not {}",
                m.label()
            )),
        }
    }
}

/// The one low-level shading entry point: exit radiance for albedo 1 at each receiver
/// (`out.len() == positions.len()`, unit normals) against `spheres`, with an optional extra
/// SH log per receiver (`base_logs`, `n²` each, SHEXP methods only: a rigid object's baked
/// self-visibility, [`crate::selfvis`]) added to the spheres' sum before exponentiation.
/// Returns the mean number of blockers a receiver processed with hierarchical culling
/// (`spheres.len()` without it).
///
/// # Panics
/// If the lengths disagree, or `shading` fails [`Shading::check`], or `base_logs` is given
/// with hierarchical culling (not supported).
pub fn shade(
    ctx: &FrameContext,
    shading: &Shading,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    base_logs: Option<&[f32]>,
    out: &mut [[f32; 3]],
) -> f64 {
    if let Err(e) = shading.check() {
        panic!("{e}");
    }
    match (shading.hierarchy, shading.method) {
        (Some(config), ShadeMethod::Visibility(VisibilityMethod::Shexp(exp))) => {
            assert!(
                base_logs.is_none(),
                "base logs are not supported with hierarchical culling"
            );
            crate::hierarchy::shade_frame_hierarchical(
                ctx, exp, positions, normals, spheres, &config, out,
            )
        }
        _ => {
            shade_frame_with_logs(
                ctx,
                shading.method,
                positions,
                normals,
                spheres,
                base_logs,
                out,
            );
            spheres.len() as f64
        }
    }
}

/// Exit radiance for albedo 1 at each receiver, with an extra SH log per receiver
/// (`base_logs`, `n²` each) added to
/// the spheres' sum before exponentiation: a rigid object's baked self-visibility
/// ([`crate::selfvis`]). Only SHEXP methods use it; other methods ignore it.
pub(crate) fn shade_frame_with_logs(
    ctx: &FrameContext,
    method: ShadeMethod,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    base_logs: Option<&[f32]>,
    out: &mut [[f32; 3]],
) {
    assert_eq!(positions.len(), normals.len());
    assert_eq!(positions.len(), out.len());
    let nc = n_coeffs(ctx.shexp.n_bands());
    if let Some(b) = base_logs {
        assert_eq!(b.len(), positions.len() * nc, "one log vector per receiver");
    }
    out.par_chunks_mut(TASK)
        .enumerate()
        .for_each(|(task, out)| {
            let base = task * TASK;
            let p = &positions[base..base + out.len()];
            let n = &normals[base..base + out.len()];
            match method {
                ShadeMethod::Visibility(VisibilityMethod::Shexp(exp)) => {
                    let mut f = vec![0.0f32; LANES * nc];
                    let mut g = [0.0f32; MAX_COEFFS];
                    for (b, out) in out.chunks_mut(LANES).enumerate() {
                        let k = out.len();
                        accumulate_log_block(
                            &ctx.shexp,
                            &p[b * LANES..b * LANES + k],
                            &n[b * LANES..b * LANES + k],
                            spheres,
                            &mut f,
                        );
                        if let Some(logs) = base_logs {
                            let first = (base + b * LANES) * nc;
                            for (a, l) in f[..k * nc].iter_mut().zip(&logs[first..first + k * nc]) {
                                *a += l;
                            }
                        }
                        for lane in 0..k {
                            ctx.shexp
                                .exp(exp, &f[lane * nc..(lane + 1) * nc], &mut g[..nc]);
                            out[lane] = ctx.lh.shade(n[b * LANES + lane], &g[..nc]);
                        }
                    }
                }
                ShadeMethod::Visibility(VisibilityMethod::Products) => {
                    let mut g = vec![0.0f32; LANES * nc];
                    for (b, out) in out.chunks_mut(LANES).enumerate() {
                        let k = out.len();
                        let range = b * LANES..b * LANES + k;
                        product_visibility_block(
                            &ctx.shexp,
                            &p[range.clone()],
                            &n[range],
                            spheres,
                            &mut g,
                        );
                        for lane in 0..k {
                            out[lane] = ctx
                                .lh
                                .shade(n[b * LANES + lane], &g[lane * nc..(lane + 1) * nc]);
                        }
                    }
                }
                ShadeMethod::Visibility(VisibilityMethod::Unshadowed) => {
                    let mut g = [0.0f32; MAX_COEFFS];
                    g[0] = SQRT_4PI as f32;
                    for (i, o) in out.iter_mut().enumerate() {
                        *o = ctx.lh.shade(n[i], &g[..nc]);
                    }
                }
                ShadeMethod::AmbientOcclusion => {
                    let mut g = [0.0f32; MAX_COEFFS];
                    g[0] = SQRT_4PI as f32;
                    for (i, o) in out.iter_mut().enumerate() {
                        let ao = ambient_occlusion(p[i], n[i], spheres);
                        *o = ctx.lh.shade(n[i], &g[..nc]).map(|c| c * ao);
                    }
                }
            }
        });
}

/// Sums the log visibilities of all spheres for up to 8 receivers at once, writing
/// `n²` coefficients per receiver into `f` (receiver-major). Lanes past
/// `positions.len()` are padding and are not written.
///
/// Same culling, shrink and fade as [`crate::cull::effective_sphere`]; a test checks
/// the two agree.
pub fn accumulate_log_block(
    shexp: &Shexp,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    f: &mut [f32],
) {
    accumulate_log_block_weighted(shexp, positions, normals, spheres, None, f)
}

/// [`accumulate_log_block`] with per-band weights per sphere (`band_weights[s · n + l]`
/// scales band `l` of sphere `s`'s log): the ratio vectors of hierarchical culling.
pub fn accumulate_log_block_weighted(
    shexp: &Shexp,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    band_weights: Option<&[f32]>,
    f: &mut [f32],
) {
    if let Some(w) = band_weights {
        assert_eq!(
            w.len(),
            spheres.len() * shexp.n_bands(),
            "one weight per sphere and band"
        );
    }
    if positions.is_empty() {
        return;
    }
    match shexp.n_bands() {
        2 => block::<2, 4>(shexp, positions, normals, spheres, band_weights, f),
        3 => block::<3, 9>(shexp, positions, normals, spheres, band_weights, f),
        4 => block::<4, 16>(shexp, positions, normals, spheres, band_weights, f),
        5 => block::<5, 25>(shexp, positions, normals, spheres, band_weights, f),
        6 => block::<6, 36>(shexp, positions, normals, spheres, band_weights, f),
        7 => block::<7, 49>(shexp, positions, normals, spheres, band_weights, f),
        8 => block::<8, 64>(shexp, positions, normals, spheres, band_weights, f),
        n => panic!("SHEXP frames need 2 to 8 bands, got {n}"),
    }
}

/// The per-blocker product baseline for up to 8 receivers at once: each lane multiplies
/// its receiver's visibility by every sphere it keeps (a culled lane multiplies by the
/// unit function, exactly), with the same culling as the SHEXP kernel and the generated
/// product on SIMD lanes. Writes `n²` coefficients per receiver into `g`.
pub fn product_visibility_block(
    shexp: &Shexp,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    g: &mut [f32],
) {
    if positions.is_empty() {
        return;
    }
    match shexp.n_bands() {
        2 => product_block::<2, 4>(shexp, positions, normals, spheres, g),
        3 => product_block::<3, 9>(shexp, positions, normals, spheres, g),
        4 => product_block::<4, 16>(shexp, positions, normals, spheres, g),
        5 => product_block::<5, 25>(shexp, positions, normals, spheres, g),
        6 => product_block::<6, 36>(shexp, positions, normals, spheres, g),
        7 => product_block::<7, 49>(shexp, positions, normals, spheres, g),
        8 => product_block::<8, 64>(shexp, positions, normals, spheres, g),
        n => panic!("SHEXP frames need 2 to 8 bands, got {n}"),
    }
}

fn product_block<const N: usize, const NC: usize>(
    shexp: &Shexp,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    g: &mut [f32],
) {
    let k = positions.len();
    let rec = LaneReceivers::new(positions, normals);
    let zero = f32x8::splat(0.0);
    let one = f32x8::splat(1.0);
    let mut acc = [zero; NC];
    acc[0] = f32x8::splat(SQRT_4PI as f32);
    let mut y = [zero; NC];
    let mut v = [zero; NC];
    let mut tmp = [zero; NC];
    let sqrt_pi = std::f32::consts::PI.sqrt();
    for s in spheres {
        let Some(([dx, dy, dz], sin_a, keep)) = lane_cap(&rec, s) else {
            continue;
        };
        // Culled lanes get α = 0, whose visibility is the unit function.
        let c = keep.blend((one - sin_a * sin_a).max(zero).sqrt(), one);
        // Cap visibility ZH by the Legendre recurrence (experiment::cap_visibility_zh_f32),
        // premultiplied by the zonal rotation factor.
        let mut zh = [zero; N];
        let (mut p_prev, mut p) = (one, c);
        zh[0] = f32x8::splat(sqrt_pi * prt_sh::rotate::zonal_rotation_scale(0)) * (one + c);
        for l in 1..N {
            let p_next = (f32x8::splat((2 * l + 1) as f32) * c * p
                - f32x8::splat(l as f32) * p_prev)
                * f32x8::splat(1.0 / (l + 1) as f32);
            let k_l = -(std::f32::consts::PI / (2 * l + 1) as f32).sqrt()
                * prt_sh::rotate::zonal_rotation_scale(l);
            zh[l] = f32x8::splat(k_l) * (p_prev - p_next);
            p_prev = p;
            p = p_next;
        }
        eval_basis_lanes(N, dx, dy, dz, &mut y);
        for l in 0..N {
            for i in l * l..(l + 1) * (l + 1) {
                v[i] = zh[l] * y[i];
            }
        }
        shexp.tensor.product_lanes(&acc, &v, &mut tmp);
        acc = tmp;
    }
    for (i, a) in acc.iter().enumerate() {
        let a = a.to_array();
        for lane in 0..k {
            g[lane * NC + i] = a[lane];
        }
    }
}

/// Lane `k` of each component of `v` (padding lanes repeat the last receiver).
fn gather3(v: &[Vec3]) -> [f32x8; 3] {
    let at = |i: usize| v[i.min(v.len() - 1)];
    [0, 1, 2].map(|c| f32x8::from(std::array::from_fn::<f32, LANES, _>(|i| at(i)[c])))
}

/// Receivers of one SIMD block, as lanes.
struct LaneReceivers {
    p: [f32x8; 3],
    n: [f32x8; 3],
}

impl LaneReceivers {
    fn new(positions: &[Vec3], normals: &[Vec3]) -> Self {
        debug_assert!((1..=LANES).contains(&positions.len()));
        LaneReceivers {
            p: gather3(positions),
            n: gather3(normals),
        }
    }
}

/// One sphere as each lane's receiver sees it after culling, shrink and fade (the rules
/// of [`crate::cull::effective_sphere`]): unit direction, `sin α`, and which lanes keep
/// it. `None` when no lane does.
#[inline(always)]
fn lane_cap(rec: &LaneReceivers, s: &Sphere) -> Option<([f32x8; 3], f32x8, f32x8)> {
    let r = s.radius;
    if r.is_nan() || r <= 0.0 || !s.center.is_finite() {
        return None;
    }
    let zero = f32x8::splat(0.0);
    let one = f32x8::splat(1.0);
    let half = f32x8::splat(0.5);
    let [px, py, pz] = rec.p;
    let [nx, ny, nz] = rec.n;
    let rv = f32x8::splat(r);
    let (vx, vy, vz) = (
        f32x8::splat(s.center.x) - px,
        f32x8::splat(s.center.y) - py,
        f32x8::splat(s.center.z) - pz,
    );
    let h = vx * nx + vy * ny + vz * nz;
    let above = (h + rv).cmp_gt(zero);
    if above.none() {
        return None;
    }
    // Shrink straddling spheres (h < r) to the part above the plane, and fade them
    // near the plane circle, blended out over 0 ≤ h ≤ FADE_BLEND·r. Spheres wholly
    // above every lane's plane (the common case) skip all of it.
    let straddle = h.cmp_lt(rv);
    let (shift, radius) = if straddle.none() {
        (zero, rv)
    } else {
        let shift = straddle.blend(half * (rv - h), zero);
        let mut radius = straddle.blend(half * (rv + h), rv);
        let fade_zone = h.cmp_lt(f32x8::splat(FADE_BLEND * r));
        if fade_zone.any() {
            let (qx, qy, qz) = (vx - h * nx, vy - h * ny, vz - h * nz); // q₁ − p
            let dist = (qx * qx + qy * qy + qz * qz).sqrt();
            let rho = (rv * rv - h * h).max(zero).sqrt();
            let fade_dist = rho
                .cmp_gt(zero)
                .blend(((dist - rho) / rho).max(zero).min(one), one);
            let blend = (h * f32x8::splat(1.0 / (FADE_BLEND * r)))
                .max(zero)
                .min(one);
            radius *= fade_dist + (one - fade_dist) * blend;
        }
        (shift, radius)
    };
    // Direction and distance to the effective centre c + shift·N.
    let (wx, wy, wz) = (vx + shift * nx, vy + shift * ny, vz + shift * nz);
    let d = (wx * wx + wy * wy + wz * wz).sqrt();
    let keep = above & radius.cmp_gt(zero);
    if keep.none() {
        return None;
    }
    let at_centre = d.cmp_gt(zero);
    let inv_d = at_centre.blend(one / d, zero);
    let dir = [
        at_centre.blend(wx * inv_d, nx),
        at_centre.blend(wy * inv_d, ny),
        at_centre.blend(wz * inv_d, nz),
    ];
    let sin_a = at_centre.blend((radius * inv_d).min(one), one);
    Some((dir, sin_a, keep))
}

fn block<const N: usize, const NC: usize>(
    shexp: &Shexp,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    band_weights: Option<&[f32]>,
    f: &mut [f32],
) {
    let k = positions.len();
    let rec = LaneReceivers::new(positions, normals);
    let zero = f32x8::splat(0.0);
    let mut acc = [zero; NC];
    let table = shexp.log_table.rotated_rows();
    let n_samples = shexp.log_table.n_samples();
    let to_index = f32x8::splat((n_samples - 1) as f32 / std::f32::consts::FRAC_PI_2);
    let max_index = f32x8::splat((n_samples - 1) as f32);
    let mut y = [zero; NC];
    for (si, s) in spheres.iter().enumerate() {
        let Some(([dx, dy, dz], sin_a, keep)) = lane_cap(&rec, s) else {
            continue;
        };
        let alpha = sin_a.asin();
        // Table lookup per lane (a gather), linear in α; culled lanes get zero weight.
        let x = (alpha * to_index).max(zero).min(max_index);
        let xa = x.to_array();
        let keep_bits = keep.move_mask();
        let mut zl = [[0.0f32; LANES]; N];
        for lane in 0..LANES {
            if keep_bits & (1 << lane) == 0 {
                continue;
            }
            let j = (xa[lane] as usize).min(n_samples - 2);
            let t = xa[lane] - j as f32;
            let r0 = &table[j * N..(j + 1) * N];
            let r1 = &table[(j + 1) * N..(j + 2) * N];
            for l in 0..N {
                zl[l][lane] = r0[l] + (r1[l] - r0[l]) * t;
            }
        }
        eval_basis_lanes(N, dx, dy, dz, &mut y);
        for l in 0..N {
            let mut w = f32x8::from(zl[l]);
            if let Some(bw) = band_weights {
                w *= f32x8::splat(bw[si * N + l]);
            }
            for i in l * l..(l + 1) * (l + 1) {
                acc[i] += w * y[i];
            }
        }
    }
    for (i, a) in acc.iter().enumerate() {
        let a = a.to_array();
        for lane in 0..k {
            f[lane * NC + i] = a[lane];
        }
    }
}
