//! One frame of SHEXP shading for many receivers: the SIMD, multi-threaded runtime.
//!
//! Receivers are processed in blocks of 8 (structure of arrays over `wide::f32x8`);
//! each block loops over every blocker sphere, culls and shrinks it per lane with the
//! same rules as [`crate::cull`], looks up the log-cap table, rotates the zonal log to
//! the sphere's direction with the 8-lane basis, and accumulates. Then each receiver
//! is exponentiated and shaded through the `LH` cube map. Blocks run in parallel with
//! rayon. Nothing is precomputed per pose: blockers and receivers may all move.
//!
//! The `LH` map (4.7 MB at 4 bands) does not fit the cache: a block computes its lanes'
//! bilinear taps first and prefetches their texels a few cache lines per sphere during the
//! log sum; on AVX-512 the 16 lanes are then shaded at once (each lane's texels blended as
//! vectors and transposed to lanes in registers), with the scalar path's operations in its
//! order, so the radiance is the same bits on every path.

pub use crate::simd::Isa;
use crate::simd::{BlockKernel, Lane, LaneMask, MAX_LANES};
use crate::{
    cull::FADE_BLEND,
    lighting::LhCubeMap,
    receiver::{VisibilityMethod, ambient_occlusion},
};
use glam::Vec3;
use prt_geom::Sphere;
use prt_sh::{ExpMethod, MAX_COEFFS, SQRT_4PI, ShLight, Shexp, eval_basis_lanes, n_coeffs};
use rayon::prelude::*;

/// Texels per cube-map face edge of the `LH` map: bilinear error ≲ 0.3% at 4 bands.
pub const LH_FACE_SIZE: usize = 64;

/// Receivers per SIMD block of the public block functions ([`accumulate_log_block`],
/// [`product_visibility_block`]); frames run blocks of [`Isa::lanes`] receivers.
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
    /// Distance culling of blockers per receiver block ([`crate::cull::block_spheres`]);
    /// `None` (the default) processes every sphere above the tangent plane.
    pub cull: Option<crate::cull::DistanceCull>,
    /// The overlap remedy ([`crate::overlap`]): per receiver, caps that mostly coincide
    /// are merged before the log sum (SHEXP methods only; ours). `None` (the default)
    /// sums every seen cap, as the dissertation does.
    pub overlap: Option<crate::overlap::OverlapMerge>,
    /// The instruction set frames run on ([`Isa::detect`] by default; an ISA this CPU
    /// lacks falls back to the widest one below it).
    pub isa: Isa,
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
            cull: None,
            overlap: None,
            isa: Isa::detect(),
        }
    }

    /// The same context running frames on `isa` (or the widest available ISA below it).
    pub fn with_isa(mut self, isa: Isa) -> Self {
        self.isa = isa;
        self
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
    let isa = ctx.isa;
    out.par_chunks_mut(TASK)
        .enumerate()
        .for_each(|(task, out)| {
            let base = task * TASK;
            let range = base..base + out.len();
            let logs = base_logs.map(|l| &l[range.start * nc..range.end * nc]);
            crate::simd::run_task(
                isa,
                ctx,
                method,
                &positions[range.clone()],
                &normals[range],
                spheres,
                logs,
                out,
            );
        });
}

/// One rayon task of [`shade_frame_with_logs`] on lane type `L`: blocks of `L::N`
/// receivers. Inlined into the `#[target_feature]` entry points of [`crate::simd`].
#[inline(always)]
pub(crate) fn shade_task<L: Lane>(
    ctx: &FrameContext,
    method: ShadeMethod,
    p: &[Vec3],
    n: &[Vec3],
    spheres: &[Sphere],
    base_logs: Option<&[f32]>,
    out: &mut [[f32; 3]],
) {
    let nc = n_coeffs(ctx.shexp.n_bands());
    match method {
        ShadeMethod::Visibility(VisibilityMethod::Shexp(_))
        | ShadeMethod::Visibility(VisibilityMethod::Products) => match ctx.shexp.n_bands() {
            2 => lane_task::<L, 2, 4>(ctx, method, p, n, spheres, base_logs, out),
            3 => lane_task::<L, 3, 9>(ctx, method, p, n, spheres, base_logs, out),
            4 => lane_task::<L, 4, 16>(ctx, method, p, n, spheres, base_logs, out),
            5 => lane_task::<L, 5, 25>(ctx, method, p, n, spheres, base_logs, out),
            6 => lane_task::<L, 6, 36>(ctx, method, p, n, spheres, base_logs, out),
            7 => lane_task::<L, 7, 49>(ctx, method, p, n, spheres, base_logs, out),
            8 => lane_task::<L, 8, 64>(ctx, method, p, n, spheres, base_logs, out),
            b => panic!("SHEXP frames need 2 to 8 bands, got {b}"),
        },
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
}

/// SHEXP or products for one task at `N` bands: per block of `L::N` receivers, the
/// visibility on lanes, then exponentiation (SHEXP) and shading.
#[inline(always)]
fn lane_task<L: Lane, const N: usize, const NC: usize>(
    ctx: &FrameContext,
    method: ShadeMethod,
    p: &[Vec3],
    n: &[Vec3],
    spheres: &[Sphere],
    base_logs: Option<&[f32]>,
    out: &mut [[f32; 3]],
) {
    let mut kept = Vec::new();
    let mut merged = crate::overlap::BlockCaps::default();
    let mut scratch = crate::overlap::Scratch::default();
    let mut block_scratch = BlockScratch::<L, N>::new();
    // Written before read per block (`texel_lines` returns how many it wrote).
    let mut lines = [std::ptr::null::<f32>(); 4 * 4 * MAX_LANES];
    let mut taps: [crate::lighting::Taps; MAX_LANES] = [([0; 4], [0.0; 4]); MAX_LANES];
    for (b, out) in out.chunks_mut(L::N).enumerate() {
        let k = out.len();
        let range = b * L::N..b * L::N + k;
        let (pb, nb) = (&p[range.clone()], &n[range]);
        let spheres = crate::cull::block_spheres(ctx.cull.as_ref(), pb, nb, spheres, &mut kept);
        // The `LH` taps of every lane (padding lanes repeat the last receiver).
        ctx.lh.taps_block::<L>(nb, &mut taps);
        let n_lines = texel_lines(ctx.lh.data(), &taps[..k], 3 * NC, &mut lines);
        let g = match method {
            ShadeMethod::Visibility(VisibilityMethod::Shexp(exp)) => {
                let caps = ctx.overlap.map(|merge| {
                    crate::overlap::block_caps(
                        merge,
                        pb,
                        nb,
                        spheres,
                        L::N,
                        &mut scratch,
                        &mut merged,
                    );
                    &merged
                });
                let mut acc = block::<L, N, NC>(
                    &ctx.shexp,
                    pb,
                    nb,
                    spheres,
                    None,
                    caps,
                    &lines[..n_lines],
                    &mut block_scratch,
                );
                if let Some(logs) = base_logs {
                    let logs = &logs[b * L::N * NC..(b * L::N + k) * NC];
                    let mut t = [0.0f32; MAX_LANES];
                    for (i, a) in acc.iter_mut().enumerate() {
                        a.store(&mut t);
                        for lane in 0..k {
                            t[lane] += logs[lane * NC + i];
                        }
                        *a = L::load(&t);
                    }
                }
                exp_lanes::<L, N, NC>(&ctx.shexp, exp, &acc, k)
            }
            _ => product_block::<L, N, NC>(&ctx.shexp, pb, nb, spheres),
        };
        if !L::shade_taps::<NC>(ctx.lh.data(), &taps, &g, out) {
            let g = transpose::<L, NC>(&g);
            for lane in 0..k {
                out[lane] = ctx.lh.shade_at::<NC>(&taps[lane], &g[lane]);
            }
        }
    }
}

/// Cache lines prefetched per sphere of a block's log sum ([`texel_lines`]).
const PREFETCH_PER_SPHERE: usize = 6;

/// The cache lines of the `LH` texels at `taps` (`len` floats each in `data`), written to
/// `out`; a tap equal to one of the previous lane's is skipped. Returns how many. The log
/// sum of the block prefetches them a few per sphere, so that the shading after it finds
/// them in the cache (the map does not fit) without a burst of misses.
#[inline(always)]
fn texel_lines(
    data: &[f32],
    taps: &[crate::lighting::Taps],
    len: usize,
    out: &mut [*const f32],
) -> usize {
    let mut n = 0;
    let mut prev = [usize::MAX; 4];
    for (starts, _) in taps {
        for &at in starts {
            if prev.contains(&at) || at + len > data.len() {
                continue;
            }
            let first = data[at..].as_ptr();
            let lines = ((first as usize + len * 4 - 1) / 64) - (first as usize / 64) + 1;
            for l in 0..lines {
                if n < out.len() {
                    // The line's first float inside the texel (the texel's first for l = 0).
                    let skip = (64 * l).saturating_sub(first as usize % 64) / 4;
                    out[n] = first.wrapping_add(skip.min(len - 1));
                    n += 1;
                }
            }
        }
        prev = *starts;
    }
    n
}

/// Lanes to receiver-major coefficient vectors (all `L::N` lanes).
#[inline(always)]
fn transpose<L: Lane, const NC: usize>(v: &[L; NC]) -> [[f32; NC]; MAX_LANES] {
    let mut t = [[0.0f32; MAX_LANES]; NC];
    for (i, a) in v.iter().enumerate() {
        a.store(&mut t[i]);
    }
    let mut out = [[0.0f32; NC]; MAX_LANES];
    for (i, row) in t.iter().enumerate() {
        for (lane, o) in out.iter_mut().enumerate() {
            o[i] = row[lane];
        }
    }
    out
}

/// `exp*` of `L::N` log vectors at once. OL and HYB (up to 6 bands) run on lanes with the
/// arithmetic of [`prt_sh::exp_ol`] / [`prt_sh::exp_hyb`] per lane, the squarings masked
/// per lane (a lane stops when it has done its own `k`); every other method runs
/// [`Shexp::exp`] per lane. Lanes at and past `k` are padding.
#[inline(always)]
pub(crate) fn exp_lanes<L: Lane, const N: usize, const NC: usize>(
    shexp: &Shexp,
    method: ExpMethod,
    f: &[L; NC],
    k: usize,
) -> [L; NC] {
    match method {
        ExpMethod::Ol => {
            let (dc, norm) = dc_and_norm(f);
            ol_lanes(shexp, f, norm, &dc)
        }
        // HYB (OL of f̂/2^k, then k squarings) and PS*-2 (1 + f̂/2^k, then k squarings) with
        // k per lane: the scalar `exp_hyb` / `exp_ps2` operations in the same order, so the
        // same bits (`lane_exponentiation_matches_the_scalar_one_bitwise` in crate::simd).
        ExpMethod::Hyb { threshold } | ExpMethod::Ps2 { threshold } if N <= 6 => {
            let (dc, norm) = dc_and_norm(f);
            let mut nn = [0.0f32; MAX_LANES];
            norm.store(&mut nn);
            let (mut scale, mut kf) = ([0.0f32; MAX_LANES], [0.0f32; MAX_LANES]);
            let mut k_max = 0;
            for lane in 0..L::N {
                let kl = prt_sh::hyb_squarings(nn[lane], threshold);
                // 2^−k exactly (what 0.5.powi(k) computes), without the libcall.
                scale[lane] = f32::from_bits((127 - kl) << 23);
                kf[lane] = kl as f32;
                if lane < k {
                    k_max = k_max.max(kl);
                }
            }
            let scale = L::load(&scale);
            let mut x = [L::splat(0.0); NC];
            for i in 1..NC {
                x[i] = f[i] * scale;
            }
            let mut g = if matches!(method, ExpMethod::Hyb { .. }) {
                let (_, norm_x) = dc_and_norm(&x);
                let ones = [1.0f32; MAX_LANES];
                ol_lanes(shexp, &x, norm_x, &ones)
            } else {
                x[0] = L::splat(SQRT_4PI as f32);
                x
            };
            let kv = L::load(&kf);
            let mut t = [L::splat(0.0); NC];
            for s in 0..k_max {
                shexp.tensor.square_lanes_n::<L, N>(&g, &mut t);
                let go_on = L::splat(s as f32).lt(kv);
                for i in 0..NC {
                    g[i] = L::select(go_on, t[i], g[i]);
                }
            }
            let dcv = L::load(&dc);
            for c in &mut g {
                *c = *c * dcv;
            }
            g
        }
        _ => {
            let fl = transpose::<L, NC>(f);
            let mut gl = [[0.0f32; NC]; MAX_LANES];
            for lane in 0..k {
                shexp.exp(method, &fl[lane], &mut gl[lane]);
            }
            let mut g = [L::splat(0.0); NC];
            for (i, gi) in g.iter_mut().enumerate() {
                let mut col = [0.0f32; MAX_LANES];
                for (c, row) in col.iter_mut().zip(&gl) {
                    *c = row[i];
                }
                *gi = L::load(&col);
            }
            g
        }
    }
}

/// Per-lane DC factor `e^{f₀/√4π}`, and `‖f̂‖` summed in the order of
/// [`prt_sh::exp::norm_without_dc`].
#[inline(always)]
fn dc_and_norm<L: Lane, const NC: usize>(f: &[L; NC]) -> ([f32; MAX_LANES], L) {
    let mut s = L::splat(0.0);
    for x in &f[1..] {
        s = s + *x * *x;
    }
    let mut dc = [0.0f32; MAX_LANES];
    f[0].store(&mut dc);
    for d in &mut dc[..L::N] {
        *d = (*d / SQRT_4PI as f32).exp();
    }
    (dc, s.sqrt())
}

/// OL on lanes: `a(‖x‖)·dc·√4π` and `b(‖x‖)·dc·x_i` per lane (the arithmetic of
/// [`prt_sh::exp_ol`]; the table interpolation of [`prt_sh::OlTable::lookup`] on lanes).
#[inline(always)]
fn ol_lanes<L: Lane, const NC: usize>(
    shexp: &Shexp,
    x: &[L; NC],
    norm: L,
    dc: &[f32; MAX_LANES],
) -> [L; NC] {
    let table = &shexp.ol_table;
    let (ta, tb) = table.rows();
    let (av, bv) = if table.norm_max() > 0.0 && ta.len() >= 2 {
        // OlTable::lookup per lane: x = clamp(‖f̂‖ / norm_max, 0, 1)·(n − 1), rows
        // ⌊x⌋ (at most n − 2) and the next, the same unfused interpolation.
        let n = ta.len();
        let xi = (norm / L::splat(table.norm_max()))
            .max(L::splat(0.0))
            .min(L::splat(1.0))
            * L::splat((n - 1) as f32);
        let all = (1u32 << L::N) - 1;
        let [al] = L::table_lerp::<1>(ta, xi, n - 2, all);
        let [bl] = L::table_lerp::<1>(tb, xi, n - 2, all);
        let dcv = L::load(dc);
        (al * dcv * L::splat(SQRT_4PI as f32), bl * dcv)
    } else {
        let mut nn = [0.0f32; MAX_LANES];
        norm.store(&mut nn);
        let (mut a, mut b) = ([0.0f32; MAX_LANES], [0.0f32; MAX_LANES]);
        for lane in 0..L::N {
            let (al, bl) = table.lookup(nn[lane]);
            a[lane] = al * dc[lane] * SQRT_4PI as f32;
            b[lane] = bl * dc[lane];
        }
        (L::load(&a), L::load(&b))
    };
    let mut out = [L::splat(0.0); NC];
    out[0] = av;
    for i in 1..NC {
        out[i] = bv * x[i];
    }
    out
}

/// The block kernels with a run-time band count for up to `L::N` receivers (padding lanes
/// are not written): the public block functions' body, inlined into [`crate::simd`]'s
/// `#[target_feature]` entry points.
#[inline(always)]
pub(crate) fn block_dyn<L: Lane>(
    kernel: BlockKernel<'_>,
    shexp: &Shexp,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    out: &mut [f32],
) {
    macro_rules! bands {
        ($($n:literal => $nc:literal),*) => {
            match shexp.n_bands() {
                $($n => {
                    let acc = match kernel {
                        BlockKernel::Logs(w) => block::<L, $n, $nc>(shexp, positions, normals, spheres, w, None, &[], &mut BlockScratch::new()),
                        BlockKernel::Products => product_block::<L, $n, $nc>(shexp, positions, normals, spheres),
                    };
                    let t = transpose::<L, $nc>(&acc);
                    for (lane, row) in t.iter().enumerate().take(positions.len()) {
                        out[lane * $nc..(lane + 1) * $nc].copy_from_slice(row);
                    }
                })*
                n => panic!("SHEXP frames need 2 to 8 bands, got {n}"),
            }
        };
    }
    bands!(2 => 4, 3 => 9, 4 => 16, 5 => 25, 6 => 36, 7 => 49, 8 => 64);
}

/// Sums the log visibilities of all spheres for up to 8 receivers at once, writing
/// `n²` coefficients per receiver into `f` (receiver-major). Lanes past
/// `positions.len()` are padding and are not written. Runs on [`Isa::detect`].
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
    accumulate_log_block_isa(
        Isa::detect(),
        shexp,
        positions,
        normals,
        spheres,
        band_weights,
        f,
    )
}

/// [`accumulate_log_block_weighted`] on a chosen ISA (or the widest available one below
/// it), for up to `isa.lanes()` receivers: the agreement tests compare the ISAs with it.
pub fn accumulate_log_block_isa(
    isa: Isa,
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
    let isa = block_isa(isa, positions.len());
    crate::simd::run_block(
        isa,
        BlockKernel::Logs(band_weights),
        shexp,
        positions,
        normals,
        spheres,
        f,
    );
}

/// The ISA a block of `k` receivers runs on: `isa` or below, narrowed to 8 lanes for `k ≤ 8`.
fn block_isa(isa: Isa, k: usize) -> Isa {
    let isa = isa.or_fallback();
    assert!(
        k <= isa.lanes().max(LANES),
        "a block holds at most {} receivers, got {k}",
        isa.lanes()
    );
    if k <= LANES && isa == Isa::Avx512 {
        Isa::Avx2.or_fallback()
    } else {
        isa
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
    product_visibility_block_isa(Isa::detect(), shexp, positions, normals, spheres, g)
}

/// [`product_visibility_block`] on a chosen ISA (or the widest available below it), for up
/// to `isa.lanes()` receivers.
pub fn product_visibility_block_isa(
    isa: Isa,
    shexp: &Shexp,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    g: &mut [f32],
) {
    if positions.is_empty() {
        return;
    }
    let isa = block_isa(isa, positions.len());
    crate::simd::run_block(
        isa,
        BlockKernel::Products,
        shexp,
        positions,
        normals,
        spheres,
        g,
    );
}

#[inline(always)]
fn product_block<L: Lane, const N: usize, const NC: usize>(
    shexp: &Shexp,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
) -> [L; NC] {
    let rec = LaneReceivers::<L>::new(positions, normals);
    let zero = L::splat(0.0);
    let one = L::splat(1.0);
    let mut acc = [zero; NC];
    acc[0] = L::splat(SQRT_4PI as f32);
    let mut y = [zero; NC];
    let mut v = [zero; NC];
    let mut tmp = [zero; NC];
    let sqrt_pi = std::f32::consts::PI.sqrt();
    for s in spheres {
        let Some(([dx, dy, dz], sin_a, keep)) = lane_cap(&rec, s) else {
            continue;
        };
        // Culled lanes get α = 0, whose visibility is the unit function.
        let c = L::select(keep, (one - sin_a * sin_a).max(zero).sqrt(), one);
        // Cap visibility ZH by the Legendre recurrence (experiment::cap_visibility_zh_f32),
        // premultiplied by the zonal rotation factor.
        let mut zh = [zero; N];
        let (mut p_prev, mut p) = (one, c);
        zh[0] = L::splat(sqrt_pi * prt_sh::rotate::zonal_rotation_scale(0)) * (one + c);
        for l in 1..N {
            let p_next = (L::splat((2 * l + 1) as f32) * c * p - L::splat(l as f32) * p_prev)
                * L::splat(1.0 / (l + 1) as f32);
            let k_l = -(std::f32::consts::PI / (2 * l + 1) as f32).sqrt()
                * prt_sh::rotate::zonal_rotation_scale(l);
            zh[l] = L::splat(k_l) * (p_prev - p_next);
            p_prev = p;
            p = p_next;
        }
        eval_basis_lanes(N, dx, dy, dz, &mut y);
        for l in 0..N {
            for i in l * l..(l + 1) * (l + 1) {
                v[i] = zh[l] * y[i];
            }
        }
        shexp.tensor.product_lanes_n::<L, N>(&acc, &v, &mut tmp);
        acc = tmp;
    }
    acc
}

/// Lane `k` of each component of `v` (padding lanes repeat the last receiver).
#[inline(always)]
pub(crate) fn gather3<L: Lane>(v: &[Vec3]) -> [L; 3] {
    let mut t = [[0.0f32; MAX_LANES]; 3];
    for i in 0..L::N {
        let p = v[i.min(v.len() - 1)];
        t[0][i] = p.x;
        t[1][i] = p.y;
        t[2][i] = p.z;
    }
    [L::load(&t[0]), L::load(&t[1]), L::load(&t[2])]
}

/// Receivers of one SIMD block, as lanes.
struct LaneReceivers<L> {
    p: [L; 3],
    n: [L; 3],
}

impl<L: Lane> LaneReceivers<L> {
    #[inline(always)]
    fn new(positions: &[Vec3], normals: &[Vec3]) -> Self {
        debug_assert!((1..=L::N).contains(&positions.len()));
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
fn lane_cap<L: Lane>(rec: &LaneReceivers<L>, s: &Sphere) -> Option<([L; 3], L, L::Mask)> {
    let r = s.radius;
    if r.is_nan() || r <= 0.0 || !s.center.is_finite() {
        return None;
    }
    let zero = L::splat(0.0);
    let one = L::splat(1.0);
    let half = L::splat(0.5);
    let [px, py, pz] = rec.p;
    let [nx, ny, nz] = rec.n;
    let rv = L::splat(r);
    let (vx, vy, vz) = (
        L::splat(s.center.x) - px,
        L::splat(s.center.y) - py,
        L::splat(s.center.z) - pz,
    );
    let h = vx * nx + vy * ny + vz * nz;
    let above = (h + rv).gt(zero);
    if above.none() {
        return None;
    }
    // Shrink straddling spheres (h < r) to the part above the plane, and fade them
    // near the plane circle, blended out over 0 ≤ h ≤ FADE_BLEND·r. Spheres wholly
    // above every lane's plane (the common case) skip all of it.
    let straddle = h.lt(rv);
    let (shift, radius) = if straddle.none() {
        (zero, rv)
    } else {
        let shift = L::select(straddle, half * (rv - h), zero);
        let mut radius = L::select(straddle, half * (rv + h), rv);
        let fade_zone = h.lt(L::splat(FADE_BLEND * r));
        if fade_zone.any() {
            let (qx, qy, qz) = (vx - h * nx, vy - h * ny, vz - h * nz); // q₁ − p
            let dist = (qx * qx + qy * qy + qz * qz).sqrt();
            let rho = (rv * rv - h * h).max(zero).sqrt();
            let fade_dist = L::select(rho.gt(zero), ((dist - rho) / rho).max(zero).min(one), one);
            let blend = (h * L::splat(1.0 / (FADE_BLEND * r))).max(zero).min(one);
            radius = radius * (fade_dist + (one - fade_dist) * blend);
        }
        (shift, radius)
    };
    // Direction and distance to the effective centre c + shift·N.
    let (wx, wy, wz) = (vx + shift * nx, vy + shift * ny, vz + shift * nz);
    let d = (wx * wx + wy * wy + wz * wz).sqrt();
    let keep = above & radius.gt(zero);
    if keep.none() {
        return None;
    }
    let at_centre = d.gt(zero);
    let inv_d = L::select(at_centre, one / d, zero);
    let dir = [
        L::select(at_centre, wx * inv_d, nx),
        L::select(at_centre, wy * inv_d, ny),
        L::select(at_centre, wz * inv_d, nz),
    ];
    let sin_a = L::select(at_centre, (radius * inv_d).min(one), one);
    Some((dir, sin_a, keep))
}

/// Spheres per group of [`block`]'s three passes (a few KB of caps and logs on the stack).
const FISSION: usize = 16;

/// [`block`]'s per-group arrays (about 8 KB on AVX-512), made once per task and reused by
/// every block (zeroing them per block of 16 receivers was a `memset` of 5 % of the time
/// spent outside the sphere loop, under 1 % of a grid frame). The kept caps are plain
/// arrays (direction, sin α, lanes) read by counted loops: iterating `Option`s through
/// `flatten` and `zip` gave the accumulation loop several exits, and the compiler stored
/// all `NC` sums after every sphere.
pub(crate) struct BlockScratch<L: Lane, const N: usize> {
    dirs: [[L; 3]; FISSION],
    sins: [L; FISSION],
    keeps: [L::Mask; FISSION],
    index: [usize; FISSION],
    zls: [[L; N]; FISSION],
}

impl<L: Lane, const N: usize> BlockScratch<L, N> {
    #[inline(always)]
    pub(crate) fn new() -> Self {
        let zero = L::splat(0.0);
        BlockScratch {
            dirs: [[zero; 3]; FISSION],
            sins: [zero; FISSION],
            keeps: [zero.gt(zero); FISSION],
            index: [0; FISSION],
            zls: [[zero; N]; FISSION],
        }
    }
}

#[inline(always)]
fn block<L: Lane, const N: usize, const NC: usize>(
    shexp: &Shexp,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    band_weights: Option<&[f32]>,
    merged: Option<&crate::overlap::BlockCaps>,
    prefetch: &[*const f32],
    scratch: &mut BlockScratch<L, N>,
) -> [L; NC] {
    let mut pf = prefetch.iter();
    let rec = LaneReceivers::<L>::new(positions, normals);
    let zero = L::splat(0.0);
    let one = L::splat(1.0);
    let mut acc = [zero; NC];
    let table = shexp.log_table.rotated_rows();
    let n_samples = shexp.log_table.n_samples();
    let to_index = L::splat((n_samples - 1) as f32 / std::f32::consts::FRAC_PI_2);
    let max_index = L::splat((n_samples - 1) as f32);
    let mut y = [zero; NC];
    // Loop fission: the spheres go through three passes per group of `FISSION`, cap
    // geometry, then the zonal logs, then basis and accumulation. Each pass's iterations
    // are independent and short, so out-of-order execution overlaps several spheres'
    // latency chains (two square roots and a division, then the five-step segment search
    // and Horner's rule), which one fused iteration of about 200 instructions could not:
    // the fused loop was latency-bound. Same arithmetic, same accumulation order.
    // Per group, only the first `kept` entries of the scratch are written and read.
    let BlockScratch {
        dirs,
        sins,
        keeps,
        index,
        zls,
    } = scratch;
    for (group, chunk) in spheres.chunks(FISSION).enumerate() {
        let mut kept = 0;
        for (j, s) in chunk.iter().enumerate() {
            let si = group * FISSION + j;
            let cap = match merged {
                // The overlap remedy's caps, merged per lane (`crate::overlap::block_caps`).
                Some(m) => {
                    let at = si * L::N..(si + 1) * L::N;
                    let sin_a = L::load(&m.sin_a[at.clone()]);
                    let keep = sin_a.gt(zero);
                    (keep.any()).then(|| {
                        let d = [
                            L::load(&m.dx[at.clone()]),
                            L::load(&m.dy[at.clone()]),
                            L::load(&m.dz[at]),
                        ];
                        (d, sin_a, keep)
                    })
                }
                None => lane_cap(&rec, s),
            };
            if let Some((d, sin_a, keep)) = cap {
                dirs[kept] = d;
                sins[kept] = sin_a;
                keeps[kept] = keep;
                index[kept] = si;
                kept += 1;
            }
        }
        let kept = kept.min(FISSION);
        // The zonal log per lane, culled lanes zero: on AVX-512 from the piecewise
        // polynomials in x = 1 − cos α by register permutes; elsewhere by a gather from the
        // α table, linear in α (see prt_sh::LogCapPoly for why, and the error of each).
        // (No closure here: closures do not inherit the caller's target features.)
        for ((zl, &sin_a), &keep) in zls[..kept].iter_mut().zip(sins.iter()).zip(keeps.iter()) {
            let poly = match shexp.log_poly.as_ref() {
                Some(poly) => {
                    let x = one - (one - sin_a * sin_a).max(zero).sqrt();
                    L::log_cap_poly::<N>(poly, x, keep)
                }
                None => None,
            };
            *zl = match poly {
                Some(z) => z,
                None => {
                    let x = (sin_a.asin() * to_index).max(zero).min(max_index);
                    L::table_lerp::<N>(table, x, n_samples - 2, keep.bits())
                }
            };
        }
        for j in 0..kept {
            let ([dx, dy, dz], zl, si) = (dirs[j], &zls[j], index[j]);
            for &line in pf.by_ref().take(PREFETCH_PER_SPHERE) {
                crate::simd::prefetch_line(line);
            }
            eval_basis_lanes(N, dx, dy, dz, &mut y);
            for l in 0..N {
                let mut w = zl[l];
                if let Some(bw) = band_weights {
                    w = w * L::splat(bw[si * N + l]);
                }
                for i in l * l..(l + 1) * (l + 1) {
                    acc[i] = w.mul_add(y[i], acc[i]);
                }
            }
        }
    }
    acc
}
