//! Run-time instruction-set dispatch of the SHEXP kernels, and the lane types they run on.
//!
//! The kernels of [`crate::frame`] are generic over a lane type ([`Lane`]): `wide::f32x8`
//! (SSE2 on the x86-64 baseline: the fallback, and the only path off x86-64),
//! [`Avx2`] (`__m256`, 8 lanes, fused multiply-add) and [`Avx512`] (`__m512`, 16 lanes,
//! fused multiply-add). The binary is built for the baseline (no global `target-cpu`);
//! [`Isa::detect`] asks the CPU with `is_x86_feature_detected!` once, and the entry
//! points here call the generic kernel inside a `#[target_feature]` function, so that the
//! whole task (log accumulation, exponentiation, shading, and the product baseline) is
//! compiled for that ISA and the intrinsics inline.
//!
//! # Safety
//!
//! This is the one module of the crate with `unsafe`. Its invariant: a value of [`Avx2`]
//! or [`Avx512`] is only ever created inside a function entered from [`run_task`] /
//! [`run_block`] after [`Isa::available`] returned true for that ISA (the types are
//! private to the crate, and the only code instantiating kernels with them is the
//! `#[target_feature]` functions below). Every `unsafe` block relies on it, or on a
//! stated slice length for loads and stores.
//!
//! The ISAs differ in one approximation: the zonal log of a sphere's visibility comes from
//! the 1,024-row α table ([`prt_sh::LogCapTable`], a gather per band on AVX2, per-lane
//! loads on SSE) or, on AVX-512, from its piecewise-polynomial form
//! ([`prt_sh::LogCapPoly`]: 32 segments whose coefficients fit in two registers, looked up
//! with `vpermt2ps`), because the gathers cost about half of a frame there. Both are
//! within 5e-4 of the exact f64 log (the polynomials within 1e-4), so AVX-512 frames
//! differ from SSE and AVX2 frames by that much, not by rounding only; the tests below
//! state both tolerances.
//!
//! `PRT_ISA=sse|avx2|avx512` caps the ISA [`Isa::detect`] picks (for testing the
//! fallback on a machine that has more).
#![allow(unsafe_code)]

use std::ops::{BitAnd, Div};
use std::sync::OnceLock;

/// Most lanes of any [`Lane`] type (the AVX-512 one): buffer size for per-lane scalars.
pub(crate) const MAX_LANES: usize = 16;

/// An instruction set the SHEXP kernels can run on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Isa {
    /// `wide::f32x8` on the x86-64 baseline (two SSE2 registers per 8 lanes); the
    /// fallback on every CPU.
    Sse,
    /// AVX2 + FMA, 8 lanes per `__m256`.
    Avx2,
    /// AVX-512F (+ AVX2, FMA), 16 lanes per `__m512`.
    Avx512,
}

impl Isa {
    /// Every ISA, narrowest first.
    pub const ALL: [Isa; 3] = [Isa::Sse, Isa::Avx2, Isa::Avx512];

    /// Whether this CPU can run this ISA.
    pub fn available(self) -> bool {
        match self {
            Isa::Sse => true,
            Isa::Avx2 => has_avx2(),
            Isa::Avx512 => has_avx512(),
        }
    }

    /// The widest available ISA, capped by the environment variable `PRT_ISA` if set
    /// (cached after the first call).
    pub fn detect() -> Isa {
        static BEST: OnceLock<Isa> = OnceLock::new();
        *BEST.get_or_init(|| {
            let cap = std::env::var("PRT_ISA")
                .ok()
                .and_then(|s| Isa::parse(&s))
                .unwrap_or(Isa::Avx512);
            Isa::ALL
                .into_iter()
                .rev()
                .find(|isa| *isa <= cap && isa.available())
                .unwrap_or(Isa::Sse)
        })
    }

    /// `self` if available, else the widest available ISA below it.
    pub fn or_fallback(self) -> Isa {
        Isa::ALL
            .into_iter()
            .rev()
            .find(|isa| *isa <= self && isa.available())
            .unwrap_or(Isa::Sse)
    }

    /// Lowercase name: `sse`, `avx2`, `avx512`.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Sse => "sse",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// Parses [`name`](Self::name) (case-insensitive).
    pub fn parse(s: &str) -> Option<Isa> {
        Isa::ALL
            .into_iter()
            .find(|isa| isa.name().eq_ignore_ascii_case(s.trim()))
    }

    /// f32 lanes per kernel step (receivers per SIMD block).
    pub fn lanes(self) -> usize {
        match self {
            Isa::Sse | Isa::Avx2 => 8,
            Isa::Avx512 => 16,
        }
    }
}

fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

fn has_avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        has_avx2() && std::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// A lane mask of a [`Lane`] type.
pub(crate) trait LaneMask: Copy + BitAnd<Output = Self> {
    /// Bit `i` set where lane `i` is true.
    fn bits(self) -> u32;
    /// Whether any lane is true.
    #[inline(always)]
    fn any(self) -> bool {
        self.bits() != 0
    }
    /// Whether no lane is true.
    #[inline(always)]
    fn none(self) -> bool {
        self.bits() == 0
    }
}

/// The operations the frame kernels need beyond [`prt_sh::lanes::ShLane`].
pub(crate) trait Lane: prt_sh::lanes::ShLane + Div<Output = Self> {
    /// Lanes.
    const N: usize;
    /// Comparison result.
    type Mask: LaneMask;
    /// Lanes from `v[..N]`.
    fn load(v: &[f32]) -> Self;
    /// Writes the lanes to `out[..N]`.
    fn store(self, out: &mut [f32]);
    /// `self · b + c`: fused (one rounding) on AVX2 and AVX-512, multiply then add on SSE.
    fn mul_add(self, b: Self, c: Self) -> Self;
    fn sqrt(self) -> Self;
    fn max(self, o: Self) -> Self;
    fn min(self, o: Self) -> Self;
    fn gt(self, o: Self) -> Self::Mask;
    fn lt(self, o: Self) -> Self::Mask;
    fn ge(self, o: Self) -> Self::Mask;
    /// `m ? a : b` per lane.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// `asin` for arguments in [−1, 1] (Agner Fog's polynomial, as `wide` uses).
    fn asin(self) -> Self;

    /// The rotated log-cap ZH of `B` bands at `x = 1 − cos α` per lane from the piecewise
    /// polynomials `poly` ([`prt_sh::LogCapPoly`]; lanes outside `keep` get 0): `Some` on
    /// lane types whose register permutes look up 32 floats in one instruction (AVX-512),
    /// `None` elsewhere, where callers interpolate the α table instead (gathers cost
    /// more than the permutes, but AVX2 has only 8-float permutes).
    #[inline(always)]
    fn log_cap_poly<const B: usize>(
        _poly: &prt_sh::LogCapPoly,
        _x: Self,
        _keep: Self::Mask,
    ) -> Option<[Self; B]> {
        None
    }

    /// Diffuse shading of one block at precomputed `LH` cube-map taps (`data`: the map's
    /// texels, [`crate::lighting::LhCubeMap::data`]; `taps`: one per lane, padding lanes
    /// repeating a real one; `g`: the visibility on lanes): writes `out[lane][ch] =
    /// Σ_k v_ch[k]·g[k]`, `v_ch = wa·ta + wb·tb + wc·tc + wd·td` at the lane's taps, for
    /// `lane < out.len()`, with the arithmetic of `LhCubeMap::shade_n` per lane (the same
    /// operations in the same order, so the same bits). Returns `false` where the lane type
    /// has no such path (the caller then shades lane by lane); `true` on AVX-512, which
    /// blends each lane's texels as vectors and transposes them to lanes in registers.
    #[inline(always)]
    fn shade_taps<const NC: usize>(
        _data: &[f32],
        _taps: &[crate::lighting::Taps; MAX_LANES],
        _g: &[Self; NC],
        _out: &mut [[f32; 3]],
    ) -> bool {
        false
    }

    /// Linear interpolation in a table of rows of `B` floats (`table.len() ≥ (j_max + 2)·B`)
    /// at fractional row `x ≥ 0` per lane: `j = min(⌊x⌋, j_max)`, `t = x − j`,
    /// `out[l] = r₀[l] + (r₁[l] − r₀[l])·t` with `r₀, r₁` rows `j, j + 1`. Lanes outside
    /// `keep` get 0. A gather per band on AVX2 / AVX-512; per lane otherwise (same
    /// arithmetic either way).
    #[inline(always)]
    fn table_lerp<const B: usize>(table: &[f32], x: Self, j_max: usize, keep: u32) -> [Self; B] {
        let mut xa = [0.0f32; MAX_LANES];
        x.store(&mut xa);
        let mut zl = [[0.0f32; MAX_LANES]; B];
        for lane in 0..Self::N {
            if keep & (1 << lane) == 0 {
                continue;
            }
            let j = (xa[lane] as usize).min(j_max);
            let t = xa[lane] - j as f32;
            let r0 = &table[j * B..(j + 1) * B];
            let r1 = &table[(j + 1) * B..(j + 2) * B];
            for l in 0..B {
                zl[l][lane] = r0[l] + (r1[l] - r0[l]) * t;
            }
        }
        let mut out = [Self::splat(0.0); B];
        for (o, z) in out.iter_mut().zip(&zl) {
            *o = Self::load(z);
        }
        out
    }
}

/// Asks the cache to load the line holding `at` (a hint: no effect on results, and a
/// prefetch never faults, whatever the address).
#[inline(always)]
pub(crate) fn prefetch_line(at: *const f32) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch reads nothing the program sees and never faults.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(at as *const i8)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = at;
}

// ---------------------------------------------------------------- SSE (`wide`)

impl LaneMask for wide::f32x8 {
    #[inline(always)]
    fn bits(self) -> u32 {
        self.move_mask() as u32
    }
}

impl Lane for wide::f32x8 {
    const N: usize = 8;
    type Mask = wide::f32x8;
    #[inline(always)]
    fn load(v: &[f32]) -> Self {
        let a: [f32; 8] = v[..8].try_into().expect("8 lanes");
        wide::f32x8::from(a)
    }
    #[inline(always)]
    fn store(self, out: &mut [f32]) {
        out[..8].copy_from_slice(&self.to_array());
    }
    #[inline(always)]
    fn mul_add(self, b: Self, c: Self) -> Self {
        self * b + c
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        wide::f32x8::sqrt(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        wide::f32x8::max(self, o)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        wide::f32x8::min(self, o)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Self {
        use wide::CmpGt;
        self.cmp_gt(o)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Self {
        use wide::CmpLt;
        self.cmp_lt(o)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> Self {
        use wide::CmpGe;
        self.cmp_ge(o)
    }
    #[inline(always)]
    fn select(m: Self, a: Self, b: Self) -> Self {
        m.blend(a, b)
    }
    #[inline(always)]
    fn asin(self) -> Self {
        wide::f32x8::asin(self)
    }
}

/// `asin` on any lane type: Agner Fog's `asin_f` (vectorclass `vectormath_trig.h`), the
/// algorithm `wide::f32x8::asin` uses, with [`Lane::mul_add`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(clippy::excessive_precision)] // the coefficients as `wide` writes them (same f32 values)
fn asin_generic<L: Lane>(x: L) -> L {
    let s = L::splat;
    let zero = s(0.0);
    let neg = x.lt(zero);
    let xa = L::select(neg, zero - x, x);
    let big = xa.ge(s(0.5));
    let x1 = s(0.5) * (s(1.0) - xa);
    let x2 = xa * xa;
    let x3 = L::select(big, x1, x2);
    let xb = x1.sqrt();
    let x4 = L::select(big, xb, xa);
    // polynomial_4!(x3, P0 … P4) as in `wide`.
    let (p0, p1, p2, p3, p4) = (
        s(1.666_675_2e-1),
        s(7.495_300_3e-2),
        s(4.547_002_6e-2),
        s(2.418_131_1e-2),
        s(4.216_32e-2),
    );
    let y2 = x3 * x3;
    let y4 = y2 * y2;
    let z = p3.mul_add(x3, p2).mul_add(y2, p1.mul_add(x3, p0)) + p4 * y4;
    let z = z.mul_add(x3 * x4, x4);
    let z1 = z + z;
    let z3 = s(std::f32::consts::FRAC_PI_2) - z1;
    let r = L::select(big, z3, z);
    L::select(neg, zero - r, r)
}

// ---------------------------------------------------------------- AVX2 + FMA

#[cfg(target_arch = "x86_64")]
pub(crate) use x86::{Avx2, Avx512};

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{Lane, LaneMask, MAX_LANES, asin_generic};
    use std::arch::x86_64::*;
    use std::ops::{Add, BitAnd, BitOr, Div, Mul, Sub};

    /// 8 f32 lanes in one `__m256` (AVX2 + FMA). See the module's safety invariant.
    #[derive(Clone, Copy)]
    #[repr(transparent)]
    pub(crate) struct Avx2(__m256);

    /// Mask of [`Avx2`]: all-ones or all-zeros lanes.
    #[derive(Clone, Copy)]
    #[repr(transparent)]
    pub(crate) struct Avx2Mask(__m256);

    macro_rules! avx2_binop {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for Avx2 {
                type Output = Avx2;
                #[inline(always)]
                fn $f(self, o: Avx2) -> Avx2 {
                    // SAFETY: an `Avx2` exists only where AVX2 and FMA were detected.
                    Avx2(unsafe { $intr(self.0, o.0) })
                }
            }
        };
    }
    avx2_binop!(Add, add, _mm256_add_ps);
    avx2_binop!(Sub, sub, _mm256_sub_ps);
    avx2_binop!(Mul, mul, _mm256_mul_ps);
    avx2_binop!(Div, div, _mm256_div_ps);

    impl BitAnd for Avx2Mask {
        type Output = Avx2Mask;
        #[inline(always)]
        fn bitand(self, o: Avx2Mask) -> Avx2Mask {
            // SAFETY: masks come only from `Avx2` comparisons (AVX2 detected).
            Avx2Mask(unsafe { _mm256_and_ps(self.0, o.0) })
        }
    }
    impl BitOr for Avx2Mask {
        type Output = Avx2Mask;
        #[inline(always)]
        fn bitor(self, o: Avx2Mask) -> Avx2Mask {
            // SAFETY: as for `BitAnd`.
            Avx2Mask(unsafe { _mm256_or_ps(self.0, o.0) })
        }
    }
    impl LaneMask for Avx2Mask {
        #[inline(always)]
        fn bits(self) -> u32 {
            // SAFETY: as for `BitAnd`.
            (unsafe { _mm256_movemask_ps(self.0) }) as u32
        }
    }

    impl prt_sh::lanes::ShLane for Avx2 {
        #[inline(always)]
        fn splat(v: f32) -> Self {
            // SAFETY: called only by kernels entered after AVX2 was detected.
            Avx2(unsafe { _mm256_set1_ps(v) })
        }
    }

    impl Lane for Avx2 {
        const N: usize = 8;
        type Mask = Avx2Mask;
        #[inline(always)]
        fn load(v: &[f32]) -> Self {
            let v = &v[..8];
            // SAFETY: `v` holds 8 floats (sliced above); AVX2 detected (module invariant).
            Avx2(unsafe { _mm256_loadu_ps(v.as_ptr()) })
        }
        #[inline(always)]
        fn store(self, out: &mut [f32]) {
            let out = &mut out[..8];
            // SAFETY: `out` holds 8 floats (sliced above); AVX2 detected.
            unsafe { _mm256_storeu_ps(out.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn mul_add(self, b: Self, c: Self) -> Self {
            // SAFETY: FMA was detected with AVX2 (module invariant).
            Avx2(unsafe { _mm256_fmadd_ps(self.0, b.0, c.0) })
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            // SAFETY: AVX2 detected.
            Avx2(unsafe { _mm256_sqrt_ps(self.0) })
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            // SAFETY: AVX2 detected.
            Avx2(unsafe { _mm256_max_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            // SAFETY: AVX2 detected.
            Avx2(unsafe { _mm256_min_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn gt(self, o: Self) -> Avx2Mask {
            // SAFETY: AVX2 detected.
            Avx2Mask(unsafe { _mm256_cmp_ps::<_CMP_GT_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn lt(self, o: Self) -> Avx2Mask {
            // SAFETY: AVX2 detected.
            Avx2Mask(unsafe { _mm256_cmp_ps::<_CMP_LT_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn ge(self, o: Self) -> Avx2Mask {
            // SAFETY: AVX2 detected.
            Avx2Mask(unsafe { _mm256_cmp_ps::<_CMP_GE_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn select(m: Avx2Mask, a: Self, b: Self) -> Self {
            // SAFETY: AVX2 detected. blendv takes the second operand where the mask is set.
            Avx2(unsafe { _mm256_blendv_ps(b.0, a.0, m.0) })
        }
        #[inline(always)]
        fn asin(self) -> Self {
            asin_generic(self)
        }
        #[inline(always)]
        fn table_lerp<const B: usize>(
            table: &[f32],
            x: Self,
            j_max: usize,
            keep: u32,
        ) -> [Self; B] {
            assert!(table.len() >= (j_max + 2) * B && (j_max + 2) * B <= i32::MAX as usize);
            // SAFETY: AVX2 detected. The gathers read `table[(j + d)·B + l]` with
            // `0 ≤ j ≤ j_max` (clamped as integers, so NaN or negative x cannot escape),
            // `d ≤ 1`, `l < B`: below `(j_max + 2)·B ≤ table.len()` (asserted above).
            unsafe {
                let j = _mm256_cvttps_epi32(x.0);
                let j = _mm256_max_epi32(
                    _mm256_min_epi32(j, _mm256_set1_epi32(j_max as i32)),
                    _mm256_setzero_si256(),
                );
                let t = _mm256_sub_ps(x.0, _mm256_cvtepi32_ps(j));
                let base = _mm256_mullo_epi32(j, _mm256_set1_epi32(B as i32));
                let mask = _mm256_castsi256_ps(_mm256_cmpgt_epi32(
                    _mm256_and_si256(
                        _mm256_set1_epi32(keep as i32),
                        _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128),
                    ),
                    _mm256_setzero_si256(),
                ));
                let zero = _mm256_setzero_ps();
                let mut out = [Avx2(zero); B];
                for (l, o) in out.iter_mut().enumerate() {
                    let i0 = _mm256_add_epi32(base, _mm256_set1_epi32(l as i32));
                    let i1 = _mm256_add_epi32(i0, _mm256_set1_epi32(B as i32));
                    let r0 = _mm256_mask_i32gather_ps::<4>(zero, table.as_ptr(), i0, mask);
                    let r1 = _mm256_mask_i32gather_ps::<4>(zero, table.as_ptr(), i1, mask);
                    *o = Avx2(_mm256_add_ps(r0, _mm256_mul_ps(_mm256_sub_ps(r1, r0), t)));
                }
                out
            }
        }
    }

    // ------------------------------------------------------------ AVX-512F

    /// The transpose of a 16 × 16 matrix of floats held as 16 row registers: column `j`
    /// of the result holds element `j` of every row (64 shuffles; data movement only).
    ///
    /// # Safety
    /// AVX-512F must be available (the module invariant).
    #[inline(always)]
    unsafe fn transpose16(r: [__m512; 16]) -> [__m512; 16] {
        // SAFETY: AVX-512F available (the caller's contract); register shuffles only.
        unsafe {
            // Within each 128-bit lane: pairs of rows interleaved by 32 bits, then quads
            // by 64 bits, so that b[4i + j] holds, in 128-bit lane L, element 4L + j of
            // rows 4i .. 4i + 4.
            let mut a = [_mm512_setzero_ps(); 16];
            for i in 0..8 {
                a[2 * i] = _mm512_unpacklo_ps(r[2 * i], r[2 * i + 1]);
                a[2 * i + 1] = _mm512_unpackhi_ps(r[2 * i], r[2 * i + 1]);
            }
            let mut b = [_mm512_setzero_ps(); 16];
            for i in 0..4 {
                let a0 = _mm512_castps_pd(a[4 * i]);
                let a1 = _mm512_castps_pd(a[4 * i + 1]);
                let a2 = _mm512_castps_pd(a[4 * i + 2]);
                let a3 = _mm512_castps_pd(a[4 * i + 3]);
                b[4 * i] = _mm512_castpd_ps(_mm512_unpacklo_pd(a0, a2));
                b[4 * i + 1] = _mm512_castpd_ps(_mm512_unpackhi_pd(a0, a2));
                b[4 * i + 2] = _mm512_castpd_ps(_mm512_unpacklo_pd(a1, a3));
                b[4 * i + 3] = _mm512_castpd_ps(_mm512_unpackhi_pd(a1, a3));
            }
            // Then the 128-bit lanes: column 4L + j is lane L of b[j], b[4 + j], b[8 + j],
            // b[12 + j].
            let mut out = [_mm512_setzero_ps(); 16];
            for j in 0..4 {
                let c0 = _mm512_shuffle_f32x4::<0x88>(b[j], b[4 + j]); // L0 L2 | L0 L2
                let c1 = _mm512_shuffle_f32x4::<0xDD>(b[j], b[4 + j]); // L1 L3 | L1 L3
                let d0 = _mm512_shuffle_f32x4::<0x88>(b[8 + j], b[12 + j]);
                let d1 = _mm512_shuffle_f32x4::<0xDD>(b[8 + j], b[12 + j]);
                out[j] = _mm512_shuffle_f32x4::<0x88>(c0, d0);
                out[8 + j] = _mm512_shuffle_f32x4::<0xDD>(c0, d0);
                out[4 + j] = _mm512_shuffle_f32x4::<0x88>(c1, d1);
                out[12 + j] = _mm512_shuffle_f32x4::<0xDD>(c1, d1);
            }
            out
        }
    }

    /// 16 f32 lanes in one `__m512` (AVX-512F). See the module's safety invariant.
    #[derive(Clone, Copy)]
    #[repr(transparent)]
    pub(crate) struct Avx512(__m512);

    /// Mask of [`Avx512`]: one bit per lane.
    #[derive(Clone, Copy)]
    #[repr(transparent)]
    pub(crate) struct Avx512Mask(__mmask16);

    macro_rules! avx512_binop {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for Avx512 {
                type Output = Avx512;
                #[inline(always)]
                fn $f(self, o: Avx512) -> Avx512 {
                    // SAFETY: an `Avx512` exists only where AVX-512F was detected.
                    Avx512(unsafe { $intr(self.0, o.0) })
                }
            }
        };
    }
    avx512_binop!(Add, add, _mm512_add_ps);
    avx512_binop!(Sub, sub, _mm512_sub_ps);
    avx512_binop!(Mul, mul, _mm512_mul_ps);
    avx512_binop!(Div, div, _mm512_div_ps);

    impl BitAnd for Avx512Mask {
        type Output = Avx512Mask;
        #[inline(always)]
        fn bitand(self, o: Avx512Mask) -> Avx512Mask {
            Avx512Mask(self.0 & o.0)
        }
    }
    impl BitOr for Avx512Mask {
        type Output = Avx512Mask;
        #[inline(always)]
        fn bitor(self, o: Avx512Mask) -> Avx512Mask {
            Avx512Mask(self.0 | o.0)
        }
    }
    impl LaneMask for Avx512Mask {
        #[inline(always)]
        fn bits(self) -> u32 {
            self.0 as u32
        }
    }

    impl prt_sh::lanes::ShLane for Avx512 {
        #[inline(always)]
        fn splat(v: f32) -> Self {
            // SAFETY: called only by kernels entered after AVX-512F was detected.
            Avx512(unsafe { _mm512_set1_ps(v) })
        }
    }

    impl Lane for Avx512 {
        const N: usize = 16;
        type Mask = Avx512Mask;
        #[inline(always)]
        fn log_cap_poly<const B: usize>(
            poly: &prt_sh::LogCapPoly,
            x: Self,
            keep: Avx512Mask,
        ) -> Option<[Self; B]> {
            use prt_sh::logcap_poly::{DEGREE, SEGMENTS};
            const _: () = assert!(SEGMENTS == 32, "two 16-float registers per table");
            let starts = poly.starts();
            assert!(starts.len() == SEGMENTS && B <= poly.n_bands());
            // SAFETY: AVX-512F detected (module invariant). Every load reads 16 floats at
            // offsets 0 and 16 of a slice of SEGMENTS = 32 floats (`starts` asserted above,
            // `coefficients` returns SEGMENTS floats); permute indices are in 0..32 by
            // construction (a sum of distinct steps 16 + 8 + 4 + 2 + 1 at most).
            unsafe {
                let xv =
                    _mm512_min_ps(_mm512_max_ps(x.0, _mm512_setzero_ps()), _mm512_set1_ps(1.0));
                let mut out = [Avx512(_mm512_setzero_ps()); B];
                // Every kept lane in the first segment (small caps: α below about 24° at 4
                // bands, most of a frame's blockers): the search would return 0 in every
                // lane and the permutes would broadcast segment 0's coefficients, so
                // broadcast them directly (the same values, so the same bits), which
                // frees the shuffle port for the multiply-adds.
                let first = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(xv, _mm512_set1_ps(starts[1]));
                if first | !keep.0 == 0xffff {
                    let d = _mm512_sub_ps(xv, _mm512_set1_ps(starts[0]));
                    for (l, o) in out.iter_mut().enumerate() {
                        let mut v = _mm512_set1_ps(poly.coefficients(l, DEGREE)[0]);
                        for k in (0..DEGREE).rev() {
                            let ck = _mm512_set1_ps(poly.coefficients(l, k)[0]);
                            v = _mm512_fmadd_ps(v, d, ck);
                        }
                        *o = Avx512(_mm512_maskz_mov_ps(keep.0, v));
                    }
                    return Some(out);
                }
                let s_lo = _mm512_loadu_ps(starts.as_ptr());
                let s_hi = _mm512_loadu_ps(starts.as_ptr().add(16));
                // Branch-free binary search: the segment whose start is the last ≤ x
                // (prt_sh::LogCapPoly::locate).
                let mut idx = _mm512_setzero_si512();
                for step in [16, 8, 4, 2, 1] {
                    let cand = _mm512_add_epi32(idx, _mm512_set1_epi32(step));
                    let b = _mm512_permutex2var_ps(s_lo, cand, s_hi);
                    let ge = _mm512_cmp_ps_mask::<_CMP_GE_OQ>(xv, b);
                    idx = _mm512_mask_mov_epi32(idx, ge, cand);
                }
                let d = _mm512_sub_ps(xv, _mm512_permutex2var_ps(s_lo, idx, s_hi));
                for (l, o) in out.iter_mut().enumerate() {
                    // Horner with fused multiply-adds, as LogCapPoly::eval (no closure: a
                    // closure would not inherit the target features, and the intrinsics
                    // would not inline).
                    let c = poly.coefficients(l, DEGREE);
                    let mut v = _mm512_permutex2var_ps(
                        _mm512_loadu_ps(c.as_ptr()),
                        idx,
                        _mm512_loadu_ps(c.as_ptr().add(16)),
                    );
                    for k in (0..DEGREE).rev() {
                        let c = poly.coefficients(l, k);
                        let ck = _mm512_permutex2var_ps(
                            _mm512_loadu_ps(c.as_ptr()),
                            idx,
                            _mm512_loadu_ps(c.as_ptr().add(16)),
                        );
                        v = _mm512_fmadd_ps(v, d, ck);
                    }
                    *o = Avx512(_mm512_maskz_mov_ps(keep.0, v));
                }
                Some(out)
            }
        }
        #[inline(always)]
        fn shade_taps<const NC: usize>(
            data: &[f32],
            taps: &[crate::lighting::Taps; MAX_LANES],
            g: &[Self; NC],
            out: &mut [[f32; 3]],
        ) -> bool {
            assert!(out.len() <= 16);
            for (starts, _) in taps {
                for &at in starts {
                    assert!(at + 3 * NC <= data.len(), "a tap past the cube map");
                }
            }
            // The identity `Iterator::sum` starts from (−0.0 on current Rust): the scalar
            // path's first addition, repeated here so that both give the same bits.
            let identity: f32 = std::iter::empty::<f32>().sum();
            // SAFETY: AVX-512F detected (module invariant). Every load is a masked load of
            // `data[at + ch·NC + k0 ..][..m]` with `m = min(16, NC − k0)` lanes enabled and
            // `at + 3·NC ≤ data.len()` (asserted above): masked-off lanes are not read. The
            // stores write 16 floats into 16-float stack arrays.
            unsafe {
                let mut sums = [_mm512_set1_ps(identity); 3];
                for (ch, sum) in sums.iter_mut().enumerate() {
                    for k0 in (0..NC).step_by(16) {
                        let m = (NC - k0).min(16);
                        let mask: __mmask16 = if m == 16 { 0xffff } else { (1u16 << m) - 1 };
                        let mut rows = [_mm512_setzero_ps(); 16];
                        for (row, &([a, b, c, d], [wa, wb, wc, wd])) in rows.iter_mut().zip(taps) {
                            let at = ch * NC + k0;
                            let p = data.as_ptr();
                            let ta = _mm512_maskz_loadu_ps(mask, p.add(a + at));
                            let tb = _mm512_maskz_loadu_ps(mask, p.add(b + at));
                            let tc = _mm512_maskz_loadu_ps(mask, p.add(c + at));
                            let td = _mm512_maskz_loadu_ps(mask, p.add(d + at));
                            // ((wa·ta + wb·tb) + wc·tc) + wd·td, unfused, as the scalar blend.
                            let v = _mm512_add_ps(
                                _mm512_add_ps(
                                    _mm512_add_ps(
                                        _mm512_mul_ps(_mm512_set1_ps(wa), ta),
                                        _mm512_mul_ps(_mm512_set1_ps(wb), tb),
                                    ),
                                    _mm512_mul_ps(_mm512_set1_ps(wc), tc),
                                ),
                                _mm512_mul_ps(_mm512_set1_ps(wd), td),
                            );
                            *row = v;
                        }
                        let cols = transpose16(rows);
                        for (col, gk) in cols.iter().zip(&g[k0..k0 + m]) {
                            *sum = _mm512_add_ps(*sum, _mm512_mul_ps(*col, gk.0));
                        }
                    }
                }
                let mut s = [[0.0f32; 16]; 3];
                for (s, v) in s.iter_mut().zip(&sums) {
                    _mm512_storeu_ps(s.as_mut_ptr(), *v);
                }
                for (lane, o) in out.iter_mut().enumerate() {
                    *o = [s[0][lane], s[1][lane], s[2][lane]];
                }
            }
            true
        }
        #[inline(always)]
        fn load(v: &[f32]) -> Self {
            let v = &v[..16];
            // SAFETY: `v` holds 16 floats (sliced above); AVX-512F detected.
            Avx512(unsafe { _mm512_loadu_ps(v.as_ptr()) })
        }
        #[inline(always)]
        fn store(self, out: &mut [f32]) {
            let out = &mut out[..16];
            // SAFETY: `out` holds 16 floats (sliced above); AVX-512F detected.
            unsafe { _mm512_storeu_ps(out.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn mul_add(self, b: Self, c: Self) -> Self {
            // SAFETY: AVX-512F detected.
            Avx512(unsafe { _mm512_fmadd_ps(self.0, b.0, c.0) })
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            // SAFETY: AVX-512F detected.
            Avx512(unsafe { _mm512_sqrt_ps(self.0) })
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            // SAFETY: AVX-512F detected.
            Avx512(unsafe { _mm512_max_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            // SAFETY: AVX-512F detected.
            Avx512(unsafe { _mm512_min_ps(self.0, o.0) })
        }
        #[inline(always)]
        fn gt(self, o: Self) -> Avx512Mask {
            // SAFETY: AVX-512F detected.
            Avx512Mask(unsafe { _mm512_cmp_ps_mask::<_CMP_GT_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn lt(self, o: Self) -> Avx512Mask {
            // SAFETY: AVX-512F detected.
            Avx512Mask(unsafe { _mm512_cmp_ps_mask::<_CMP_LT_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn ge(self, o: Self) -> Avx512Mask {
            // SAFETY: AVX-512F detected.
            Avx512Mask(unsafe { _mm512_cmp_ps_mask::<_CMP_GE_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        fn select(m: Avx512Mask, a: Self, b: Self) -> Self {
            // SAFETY: AVX-512F detected. mask_blend takes the second operand where set.
            Avx512(unsafe { _mm512_mask_blend_ps(m.0, b.0, a.0) })
        }
        #[inline(always)]
        fn asin(self) -> Self {
            asin_generic(self)
        }
        #[inline(always)]
        fn table_lerp<const B: usize>(
            table: &[f32],
            x: Self,
            j_max: usize,
            keep: u32,
        ) -> [Self; B] {
            assert!(table.len() >= (j_max + 2) * B && (j_max + 2) * B <= i32::MAX as usize);
            // SAFETY: AVX-512F detected. Indices as in `Avx2::table_lerp`: clamped to
            // `0 ≤ j ≤ j_max` as integers, so every read is below `(j_max + 2)·B ≤
            // table.len()` (asserted above); masked-off lanes read nothing.
            unsafe {
                let j = _mm512_cvttps_epi32(x.0);
                let j = _mm512_max_epi32(
                    _mm512_min_epi32(j, _mm512_set1_epi32(j_max as i32)),
                    _mm512_setzero_si512(),
                );
                let t = _mm512_sub_ps(x.0, _mm512_cvtepi32_ps(j));
                let base = _mm512_mullo_epi32(j, _mm512_set1_epi32(B as i32));
                let mask = keep as __mmask16;
                let zero = _mm512_setzero_ps();
                let mut out = [Avx512(zero); B];
                for (l, o) in out.iter_mut().enumerate() {
                    let i0 = _mm512_add_epi32(base, _mm512_set1_epi32(l as i32));
                    let i1 = _mm512_add_epi32(i0, _mm512_set1_epi32(B as i32));
                    let r0 = _mm512_mask_i32gather_ps::<4>(zero, mask, i0, table.as_ptr());
                    let r1 = _mm512_mask_i32gather_ps::<4>(zero, mask, i1, table.as_ptr());
                    *o = Avx512(_mm512_add_ps(r0, _mm512_mul_ps(_mm512_sub_ps(r1, r0), t)));
                }
                out
            }
        }
    }
}

// ---------------------------------------------------------------- dispatch

use crate::frame::{FrameContext, ShadeMethod};
use glam::Vec3;
use prt_geom::Sphere;
use prt_sh::Shexp;

/// The ISA a kernel runs on: `isa` or the widest available below it, except products
/// beyond 6 bands, which run on SSE: their grouped product loop
/// (`TripleProduct::product_lanes`) is not forced inline, and intrinsics that do not inline
/// into a `#[target_feature]` function run as calls (many times slower than SSE).
fn lane_isa(isa: Isa, products: bool, n_bands: usize) -> Isa {
    if products && n_bands > 6 {
        Isa::Sse
    } else {
        isa.or_fallback()
    }
}

/// Shades one rayon task's receivers ([`crate::frame::shade_task`]) on `isa` (or the widest
/// available ISA below it).
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_task(
    isa: Isa,
    ctx: &FrameContext,
    method: ShadeMethod,
    p: &[Vec3],
    n: &[Vec3],
    spheres: &[Sphere],
    base_logs: Option<&[f32]>,
    out: &mut [[f32; 3]],
) {
    let products = matches!(
        method,
        ShadeMethod::Visibility(crate::receiver::VisibilityMethod::Products)
    );
    match lane_isa(isa, products, ctx.shexp.n_bands()) {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => {
            // SAFETY: `or_fallback` returns Avx512 only where `Isa::available` detected
            // AVX-512F, AVX2 and FMA, the features `task_avx512` enables.
            unsafe { task_avx512(ctx, method, p, n, spheres, base_logs, out) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => {
            // SAFETY: `or_fallback` returns Avx2 only where AVX2 and FMA were detected.
            unsafe { task_avx2(ctx, method, p, n, spheres, base_logs, out) }
        }
        _ => crate::frame::shade_task::<wide::f32x8>(ctx, method, p, n, spheres, base_logs, out),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn task_avx2(
    ctx: &FrameContext,
    method: ShadeMethod,
    p: &[Vec3],
    n: &[Vec3],
    spheres: &[Sphere],
    base_logs: Option<&[f32]>,
    out: &mut [[f32; 3]],
) {
    crate::frame::shade_task::<Avx2>(ctx, method, p, n, spheres, base_logs, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn task_avx512(
    ctx: &FrameContext,
    method: ShadeMethod,
    p: &[Vec3],
    n: &[Vec3],
    spheres: &[Sphere],
    base_logs: Option<&[f32]>,
    out: &mut [[f32; 3]],
) {
    crate::frame::shade_task::<Avx512>(ctx, method, p, n, spheres, base_logs, out)
}

/// Which block kernel [`run_block`] runs.
#[derive(Clone, Copy)]
pub(crate) enum BlockKernel<'a> {
    /// Log accumulation with optional per-band weights (writes logs).
    Logs(Option<&'a [f32]>),
    /// The per-blocker product baseline (writes visibility).
    Products,
}

/// One block of up to 16 receivers ([`crate::frame::block_dyn`]) on `isa` (or below).
pub(crate) fn run_block(
    isa: Isa,
    kernel: BlockKernel<'_>,
    shexp: &Shexp,
    p: &[Vec3],
    n: &[Vec3],
    spheres: &[Sphere],
    out: &mut [f32],
) {
    let products = matches!(kernel, BlockKernel::Products);
    match lane_isa(isa, products, shexp.n_bands()) {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => {
            // SAFETY: as in `run_task`.
            unsafe { block_avx512(kernel, shexp, p, n, spheres, out) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => {
            // SAFETY: as in `run_task`.
            unsafe { block_avx2(kernel, shexp, p, n, spheres, out) }
        }
        _ => {
            // Blocks of 8 (a 16-receiver block routed here by `lane_isa` is two).
            let nc = shexp.n_bands() * shexp.n_bands();
            for (b, (pb, nb)) in p.chunks(8).zip(n.chunks(8)).enumerate() {
                let out = &mut out[b * 8 * nc..];
                crate::frame::block_dyn::<wide::f32x8>(kernel, shexp, pb, nb, spheres, out);
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn block_avx2(
    kernel: BlockKernel<'_>,
    shexp: &Shexp,
    p: &[Vec3],
    n: &[Vec3],
    spheres: &[Sphere],
    out: &mut [f32],
) {
    crate::frame::block_dyn::<Avx2>(kernel, shexp, p, n, spheres, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn block_avx512(
    kernel: BlockKernel<'_>,
    shexp: &Shexp,
    p: &[Vec3],
    n: &[Vec3],
    spheres: &[Sphere],
    out: &mut [f32],
) {
    crate::frame::block_dyn::<Avx512>(kernel, shexp, p, n, spheres, out)
}

// ---------------------------------------------------------------- peak

/// Independent multiply-add chains of the peak loop: enough to cover the FMA latency
/// (4 cycles) on two ports with room to spare.
const PEAK_CHAINS: usize = 16;

#[inline(always)]
fn peak_kernel<L: Lane>(iters: u64, seed: f32) -> f32 {
    let m = L::splat(0.999_999);
    let c = L::splat(1e-7);
    let mut acc = [L::splat(seed); PEAK_CHAINS];
    for _ in 0..iters {
        for a in &mut acc {
            *a = a.mul_add(m, c);
        }
    }
    let mut s = L::splat(0.0);
    for a in acc {
        s = s + a;
    }
    let mut out = [0.0f32; MAX_LANES];
    s.store(&mut out);
    out.iter().sum()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn peak_avx2(iters: u64, seed: f32) -> f32 {
    peak_kernel::<Avx2>(iters, seed)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn peak_avx512(iters: u64, seed: f32) -> f32 {
    peak_kernel::<Avx512>(iters, seed)
}

/// Measures the arithmetic peak of `isa` (or the widest available below it) with a
/// multiply-add loop on every thread of the current rayon pool at once: GFLOP/s, counting
/// a multiply-add as 2 flops per lane (SSE has no FMA: a separate multiply and add, the
/// same 2 flops). Runs about `seconds` (the best of three runs).
pub fn measure_peak_gflops(isa: Isa, seconds: f64) -> f64 {
    use rayon::prelude::*;
    let isa = isa.or_fallback();
    let run = |iters: u64| -> f64 {
        let threads = rayon::current_num_threads();
        let t = std::time::Instant::now();
        let sink: f32 = (0..threads)
            .into_par_iter()
            .map(|i| {
                let seed = std::hint::black_box(1.0 + i as f32);
                match isa {
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: `or_fallback` returned Avx512 only where it was detected.
                    Isa::Avx512 => unsafe { peak_avx512(iters, seed) },
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: `or_fallback` returned Avx2 only where AVX2+FMA were detected.
                    Isa::Avx2 => unsafe { peak_avx2(iters, seed) },
                    _ => peak_kernel::<wide::f32x8>(iters, seed),
                }
            })
            .sum();
        std::hint::black_box(sink);
        let flops = threads as f64 * iters as f64 * (PEAK_CHAINS * 2 * isa.lanes()) as f64;
        flops / t.elapsed().as_secs_f64() / 1e9
    };
    // Calibrate to about `seconds / 3` per run.
    let mut iters = 1u64 << 16;
    loop {
        let t = std::time::Instant::now();
        run(iters);
        let dt = t.elapsed().as_secs_f64();
        if dt > seconds / 30.0 || iters > 1 << 40 {
            iters = ((iters as f64) * (seconds / 3.0) / dt.max(1e-9)) as u64;
            break;
        }
        iters *= 4;
    }
    (0..3).map(|_| run(iters.max(1))).fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    //! Agreement of the ISA paths: products bitwise, AVX2 and AVX-512 frames bitwise, (the same IEEE operations in the same
    //! order on every ISA: no fused multiply-add, exact `sqrt`/`div`/`min`/`max`), logs and
    //! SHEXP frames within stated tolerances (AVX2 and AVX-512 fuse the accumulation and
    //! the `asin` polynomial, one rounding fewer per term), and the lane exponentiation
    //! bitwise against the scalar one. Tests whichever ISAs this CPU has and prints the rest.
    use super::*;
    use crate::{
        FrameContext, ShadeMethod, VisibilityMethod,
        frame::{accumulate_log_block_isa, product_visibility_block_isa},
    };
    use prt_geom::Rng;
    use prt_sh::{ExpMethod, ShLight, Window, n_coeffs};

    /// Log vectors, FMA paths vs SSE: `‖Δf‖ ≤ TOL · Σ_s |log_s|` per receiver, where the
    /// sum of the spheres' log magnitudes bounds the accumulated rounding; measured ≤ 2e-6
    /// here. FMA drops one rounding per multiply-add (≤ ½ ulp ≈ 6e-8 relative each), and the
    /// fused `asin` polynomial moves α by a few ulp, which the log table's slope (steep near
    /// α = 90°) turns into up to ~1e-6 relative.
    const TOL_LOGS: f64 = 1e-5;
    /// Shaded radiance, FMA paths vs SSE, relative to the unshadowed radiance: the log
    /// difference above, through OL's ~linear map and HYB's ≤ 2^k amplification of squarings;
    /// measured ≤ 5e-7 (3 to 6 bands).
    const TOL_RADIANCE: f64 = 1e-5;
    /// Logs, AVX-512 (piecewise polynomials, `prt_sh::LogCapPoly`) vs SSE (α table): the two
    /// approximations of the same log differ by ≤ 5e-4 per sphere and coefficient, mostly
    /// where the table interpolates across a kink; measured ≤ 3.8e-5 (2 to 8 bands).
    const TOL_LOGS_POLY: f64 = 1e-4;
    /// Shaded radiance, AVX-512 vs SSE, relative to the unshadowed radiance: the log
    /// difference above through the exponentiation; measured ≤ 2.2e-4 for OL (its `a`, `b` table is steep in
    /// `‖f̂‖`) and ≤ 1.2e-5 for HYB and PS* (3 to 6 bands).
    const TOL_RADIANCE_POLY: f64 = 5e-4;

    /// Whether `isa` looks the log up in the polynomials (16-lane blocks on AVX-512).
    fn uses_poly(isa: Isa, shexp: &Shexp) -> bool {
        isa == Isa::Avx512 && shexp.log_poly.is_some()
    }

    fn scene(
        seed: u64,
        n_receivers: usize,
        n_spheres: usize,
    ) -> (Vec<Vec3>, Vec<Vec3>, Vec<Sphere>) {
        let mut rng = Rng::new(seed);
        let mut u = || rng.uniform_f32();
        let mut positions = Vec::new();
        let mut normals = Vec::new();
        for _ in 0..n_receivers {
            positions.push(Vec3::new(u() * 2.0 - 1.0, u() * 0.2, u() * 2.0 - 1.0));
            let n = Vec3::new(u() - 0.5, 1.0, u() - 0.5).normalize();
            normals.push(n);
        }
        // Spheres above, straddling and below the receivers' planes (shrink and fade zones).
        let spheres = (0..n_spheres)
            .map(|_| Sphere {
                center: Vec3::new(u() * 2.0 - 1.0, u() * 0.8 - 0.1, u() * 2.0 - 1.0),
                radius: 0.05 + 0.25 * u(),
            })
            .collect();
        (positions, normals, spheres)
    }

    fn available() -> Vec<Isa> {
        let mut out = Vec::new();
        for isa in Isa::ALL {
            if isa.available() {
                out.push(isa);
            } else {
                println!("skipped: ISA {} is not available on this CPU", isa.name());
            }
        }
        out
    }

    #[test]
    fn detect_and_fallback_are_consistent() {
        assert!(Isa::Sse.available());
        assert!(Isa::detect().available());
        for isa in Isa::ALL {
            assert!(isa.or_fallback().available());
            assert!(isa.or_fallback() <= isa);
            assert_eq!(Isa::parse(isa.name()), Some(isa));
        }
        println!("detected ISA: {}", Isa::detect().name());
    }

    #[test]
    fn products_agree_bitwise_across_isas() {
        for n_bands in [2usize, 4, 6, 8] {
            let shexp = Shexp::new(n_bands);
            let nc = n_coeffs(n_bands);
            let (p, n, s) = scene(7, 16, 30);
            for isa in available() {
                for k in [1usize, 5, 8, 16] {
                    if k > isa.lanes().max(8) {
                        continue;
                    }
                    let mut want = vec![0.0f32; k * nc];
                    for (b, w) in want.chunks_mut(8 * nc).enumerate() {
                        let r = b * 8..(b * 8 + 8).min(k);
                        product_visibility_block_isa(Isa::Sse, &shexp, &p[r.clone()], &n[r], &s, w);
                    }
                    let mut got = vec![0.0f32; k * nc];
                    product_visibility_block_isa(isa, &shexp, &p[..k], &n[..k], &s, &mut got);
                    let same = want
                        .iter()
                        .zip(&got)
                        .all(|(a, b)| a.to_bits() == b.to_bits());
                    assert!(
                        same,
                        "{} products differ from SSE at {n_bands} bands, {k} receivers",
                        isa.name()
                    );
                }
            }
        }
    }

    #[test]
    fn logs_agree_across_isas_within_tolerance() {
        for n_bands in [2usize, 4, 6, 8] {
            let shexp = Shexp::new(n_bands);
            let nc = n_coeffs(n_bands);
            let (p, n, s) = scene(11, 16, 40);
            let mut want = vec![0.0f32; 16 * nc];
            for b in 0..2 {
                let r = b * 8..b * 8 + 8;
                accumulate_log_block_isa(
                    Isa::Sse,
                    &shexp,
                    &p[r.clone()],
                    &n[r],
                    &s,
                    None,
                    &mut want[b * 8 * nc..],
                );
            }
            // Σ_s |log_s| per receiver: the scale of the accumulated rounding.
            let mut scale = [0.0f64; 16];
            for (i, sc) in scale.iter_mut().enumerate() {
                for sphere in &s {
                    let mut one = vec![0.0f32; nc];
                    accumulate_log_block_isa(
                        Isa::Sse,
                        &shexp,
                        &p[i..i + 1],
                        &n[i..i + 1],
                        std::slice::from_ref(sphere),
                        None,
                        &mut one,
                    );
                    *sc += one.iter().map(|x| (*x as f64).powi(2)).sum::<f64>().sqrt();
                }
            }
            for isa in available() {
                let mut got = vec![0.0f32; 16 * nc];
                if isa.lanes() == 16 {
                    accumulate_log_block_isa(isa, &shexp, &p, &n, &s, None, &mut got);
                } else {
                    for b in 0..2 {
                        let r = b * 8..b * 8 + 8;
                        accumulate_log_block_isa(
                            isa,
                            &shexp,
                            &p[r.clone()],
                            &n[r],
                            &s,
                            None,
                            &mut got[b * 8 * nc..],
                        );
                    }
                }
                let mut worst = 0.0f64;
                for i in 0..16 {
                    let d = (0..nc)
                        .map(|c| (got[i * nc + c] as f64 - want[i * nc + c] as f64).powi(2))
                        .sum::<f64>()
                        .sqrt();
                    worst = worst.max(d / scale[i].max(1e-30));
                }
                println!(
                    "{} bands, {}: max ‖Δlog‖ / Σ|log| = {worst:.2e}",
                    n_bands,
                    isa.name()
                );
                if isa == Isa::Sse {
                    assert_eq!(worst, 0.0);
                }
                let tol = if uses_poly(isa, &shexp) {
                    TOL_LOGS_POLY
                } else {
                    TOL_LOGS
                };
                assert!(
                    worst <= tol,
                    "{} logs differ from SSE by {worst:.2e} at {n_bands} bands",
                    isa.name()
                );
            }
        }
    }

    #[test]
    fn lane_exponentiation_matches_the_scalar_one_bitwise() {
        let shexp = Shexp::new(4);
        let (p, n, s) = scene(3, 8, 60);
        let mut f = vec![0.0f32; 8 * 16];
        accumulate_log_block_isa(Isa::Sse, &shexp, &p, &n, &s, None, &mut f);
        let lanes: [wide::f32x8; 16] = std::array::from_fn(|i| {
            wide::f32x8::from(std::array::from_fn::<f32, 8, _>(|lane| f[lane * 16 + i]))
        });
        for method in [
            ExpMethod::Ol,
            ExpMethod::Hyb { threshold: 0.25 },
            ExpMethod::Hyb { threshold: 1.5 },
            ExpMethod::Ps2 {
                threshold: prt_sh::PS2_THRESHOLD,
            },
            ExpMethod::Ps2 { threshold: 0.5 },
            ExpMethod::PsStar {
                terms: 4,
                squarings: 2,
            },
        ] {
            let g = crate::frame::exp_lanes::<wide::f32x8, 4, 16>(&shexp, method, &lanes, 8);
            for lane in 0..8 {
                let mut want = [0.0f32; 16];
                shexp.exp(method, &f[lane * 16..(lane + 1) * 16], &mut want);
                for i in 0..16 {
                    assert_eq!(
                        g[i].to_array()[lane].to_bits(),
                        want[i].to_bits(),
                        "{method:?} lane {lane} coefficient {i}"
                    );
                }
            }
        }
    }

    /// `LhCubeMap::taps_block` on every ISA against the scalar taps, bit for bit: random
    /// normals, the axes, ties between axes (where the face choice is decided by `≥`),
    /// signed zeros, and a zero normal (the scalar fallback).
    #[test]
    fn block_taps_match_the_scalar_ones_bitwise() {
        let lh = FrameContext::new(
            ShLight::from_rgb(&[[1.0; 3]; 16]).windowed(Window::shexp_default(4)),
        )
        .lh;
        let mut rng = Rng::new(11);
        let mut normals: Vec<Vec3> = (0..400)
            .map(|_| {
                Vec3::new(
                    rng.uniform_f32() * 2.0 - 1.0,
                    rng.uniform_f32() * 2.0 - 1.0,
                    rng.uniform_f32() * 2.0 - 1.0,
                )
                .normalize_or(Vec3::Y)
            })
            .collect();
        let s = std::f32::consts::FRAC_1_SQRT_2;
        for v in [
            Vec3::X,
            -Vec3::X,
            Vec3::Y,
            -Vec3::Y,
            Vec3::Z,
            -Vec3::Z,
            Vec3::new(s, s, 0.0),
            Vec3::new(-s, 0.0, s),
            Vec3::new(0.0, -s, -s),
            Vec3::new(-0.0, 1.0, -0.0),
            Vec3::new(1.0, -0.0, 0.0),
            Vec3::splat(1.0 / 3f32.sqrt()),
            Vec3::splat(-1.0 / 3f32.sqrt()),
            Vec3::ZERO,
        ] {
            normals.push(v);
        }
        let check = |isa: Isa, got: &[crate::lighting::Taps], block: &[Vec3]| {
            for (lane, t) in got.iter().enumerate() {
                let want = lh.taps_scalar(block[lane.min(block.len() - 1)]);
                assert_eq!(t.0, want.0, "{} lane {lane}: texels", isa.name());
                let (a, b) = (t.1.map(f32::to_bits), want.1.map(f32::to_bits));
                assert_eq!(a, b, "{} lane {lane}: weights", isa.name());
            }
        };
        for isa in available() {
            for block in normals
                .chunks(isa.lanes())
                .chain([&normals[normals.len() - 3..]])
            {
                let mut got = [([0usize; 4], [0.0f32; 4]); MAX_LANES];
                match isa {
                    Isa::Sse => lh.taps_block::<wide::f32x8>(block, &mut got),
                    #[cfg(target_arch = "x86_64")]
                    Isa::Avx2 => lh.taps_block::<x86::Avx2>(block, &mut got),
                    #[cfg(target_arch = "x86_64")]
                    Isa::Avx512 => lh.taps_block::<x86::Avx512>(block, &mut got),
                    #[cfg(not(target_arch = "x86_64"))]
                    _ => continue,
                }
                check(isa, &got[..isa.lanes()], block);
            }
        }
    }

    #[test]
    fn frames_agree_across_isas_within_tolerance() {
        for n_bands in [3usize, 4, 6] {
            let mut rgb = vec![[0.0f32; 3]; n_coeffs(n_bands)];
            rgb[0] = [3.5, 3.3, 3.0];
            rgb[1] = [1.5, 1.4, 1.2];
            rgb[2] = [0.4, 0.5, 0.6];
            let ctx =
                FrameContext::new(ShLight::from_rgb(&rgb).windowed(Window::shexp_default(n_bands)));
            // 300 receivers: two rayon tasks, a ragged last block.
            let (p, n, s) = scene(5, 300, 25);
            let unshadowed = {
                let mut out = vec![[0.0f32; 3]; p.len()];
                crate::shade(
                    &ctx.clone().with_isa(Isa::Sse),
                    &ShadeMethod::Visibility(VisibilityMethod::Unshadowed).into(),
                    &p,
                    &n,
                    &s,
                    None,
                    &mut out,
                );
                out
            };
            for method in [
                ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::Ol)),
                ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::Hyb {
                    threshold: 0.25,
                })),
                ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::PsStar {
                    terms: 4,
                    squarings: 2,
                })),
                ShadeMethod::Visibility(VisibilityMethod::Products),
            ] {
                let run = |isa: Isa| {
                    let mut out = vec![[0.0f32; 3]; p.len()];
                    crate::shade(
                        &ctx.clone().with_isa(isa),
                        &method.into(),
                        &p,
                        &n,
                        &s,
                        None,
                        &mut out,
                    );
                    out
                };
                let want = run(Isa::Sse);
                let mut fma: Option<Vec<[f32; 3]>> = None;
                for isa in available() {
                    let got = run(isa);
                    // AVX2 and AVX-512 do the same fused arithmetic: bitwise equal, where
                    // both read the α table (products read no log at all).
                    let poly = uses_poly(isa, &ctx.shexp)
                        && method != ShadeMethod::Visibility(VisibilityMethod::Products);
                    if isa != Isa::Sse && !poly {
                        if let Some(first) = &fma {
                            let same = first
                                .iter()
                                .flatten()
                                .zip(got.iter().flatten())
                                .all(|(a, b)| a.to_bits() == b.to_bits());
                            assert!(
                                same,
                                "{} differs from the other FMA path for {}",
                                isa.name(),
                                method.label()
                            );
                        } else {
                            fma = Some(got.clone());
                        }
                    }
                    let mut worst = 0.0f64;
                    for ((a, b), u) in got.iter().zip(&want).zip(&unshadowed) {
                        for c in 0..3 {
                            worst = worst.max(
                                (a[c] as f64 - b[c] as f64).abs() / (u[c] as f64).abs().max(1e-6),
                            );
                        }
                    }
                    println!(
                        "{n_bands} bands, {}, {}: max |Δ| / unshadowed = {worst:.2e}",
                        method.label(),
                        isa.name()
                    );
                    if isa == Isa::Sse
                        || method == ShadeMethod::Visibility(VisibilityMethod::Products)
                    {
                        assert_eq!(
                            worst,
                            0.0,
                            "{} {} must be bitwise",
                            isa.name(),
                            method.label()
                        );
                    }
                    let tol = if poly {
                        TOL_RADIANCE_POLY
                    } else {
                        TOL_RADIANCE
                    };
                    assert!(
                        worst <= tol,
                        "{} {} differs from SSE by {worst:.2e}",
                        isa.name(),
                        method.label()
                    );
                }
            }
        }
    }
}
