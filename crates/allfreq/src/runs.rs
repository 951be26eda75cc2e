//! Run-length relighting (ours, not in the dissertation): a row's columns are mostly
//! consecutive cube-map texels (one local bin covers a contiguous patch of each face row;
//! visibility punches holes), so a row, a bicluster's column set or a residual row is
//! stored as runs `[a, a + len)` of consecutive columns sharing one level, and evaluated
//! from per-lighting prefix sums: `Σ_{k∈[a,b)} level · c_k L_k = T_l[b] − T_l[a]` with
//! `T_l[k] = l · Σ_{k'<k} c_{k'} L_{k'}`. A run costs two loads and two adds whatever its
//! length.
//!
//! - [`PrefixTable`]: the four tables `T_1..T_4`, f64 (so the difference of two prefix
//!   sums keeps f32 accuracy even next to a bright sun: f64 rounding of the running sum,
//!   ≈ 1e-16 of the whole map, is far below f32 rounding of the row), interleaved by key
//!   `4k + l − 1`, built once per lighting change (6N²·4 values, 768 KB at N = 32).
//! - [`RunCsr`]: plain `M` row by row as runs (a fair baseline for the run-length trick:
//!   what it gives without biclustering).
//! - [`RunPlan`]: Algorithm 4 (eqs. 4.12, 4.13, 4.15) in [`crate::RelightPlan`]'s bin-major
//!   layout with the biclusters' column sets and the residual rows as runs; the partial
//!   products `P_i` are kept in f64.
//!
//! Results equal `M·L` up to float summation order (the sums are f64, so they are closer to
//! the f64 [`crate::relight_reference`] than the f32 kernels). The kernels run in AVX2
//! (one 4-lane f64 vector per value) when the CPU has it (`is_x86_feature_detected!`),
//! else in portable scalar code; both sum in the same order, so they agree bit for bit.

use glam::Vec4;
use rayon::prelude::*;

use crate::bake::TransferMatrix;
use crate::bicluster::BiclusteredTransfer;
use crate::local::N_LOCAL;
use crate::relight::{BinMajor, LocalIds};

/// Longest run one [`Run`] holds (14 bits of length).
const MAX_RUN: usize = (1 << 14) - 1;

/// Vertices per rayon task of [`RunCsr::relight`] (64 rows each).
const VERTEX_CHUNK: usize = 64;

/// Columns `start..start + len` at one level: `start` and `len << 2 | (level − 1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Run {
    start: u16,
    len_level: u16,
}

impl Run {
    /// The run of `len` (1..=16,383) columns from `start` at `level` (1..=4).
    fn new(start: u16, len: usize, level: u8) -> Self {
        debug_assert!((1..=MAX_RUN).contains(&len) && (1..=4).contains(&level));
        Run {
            start,
            len_level: ((len as u16) << 2) | u16::from(level - 1),
        }
    }

    /// The prefix-table keys of both ends: `(4a + l − 1, 4b + l − 1)`.
    #[inline(always)]
    fn keys(self) -> (usize, usize) {
        let a = (usize::from(self.start) << 2) | usize::from(self.len_level & 3);
        (a, a + usize::from(self.len_level & !3))
    }

    /// Columns in the run.
    pub fn len(self) -> usize {
        usize::from(self.len_level >> 2)
    }

    /// Never empty (a run holds at least one column).
    pub fn is_empty(self) -> bool {
        false
    }
}

/// Appends the runs of one column set (`cols` and their `levels`): maximal stretches of
/// consecutive columns with one level.
pub fn push_runs(cols: &[u16], levels: &[u8], out: &mut Vec<Run>) {
    let mut i = 0;
    while i < cols.len() {
        let (k, l) = (cols[i], levels[i]);
        let mut len = 1;
        while i + len < cols.len()
            && len < MAX_RUN
            && usize::from(cols[i + len]) == usize::from(k) + len
            && levels[i + len] == l
        {
            len += 1;
        }
        out.push(Run::new(k, len, l));
        i += len;
    }
}

/// Four f64 lanes (RGB and an unused lane), aligned so that one never straddles a cache line.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct F64x4(pub [f64; 4]);

impl F64x4 {
    #[inline(always)]
    fn to_vec4(self) -> Vec4 {
        let [a, b, c, d] = self.0;
        Vec4::new(a as f32, b as f32, c as f32, d as f32)
    }
}

/// The prefix sums of one lighting (module docs): entry `4k + l − 1` is
/// `l · Σ_{k'<k} c_{k'} L_{k'}` for `k` in `0..=6N²`.
#[derive(Clone, Debug, Default)]
pub struct PrefixTable {
    values: Vec<F64x4>,
}

impl PrefixTable {
    /// Rebuilds the table for `scaled` (`c_k L_k`, [`crate::CubeLighting::scaled`]).
    pub fn build(&mut self, scaled: &[Vec4]) {
        self.values.clear();
        self.values.reserve(4 * (scaled.len() + 1));
        let mut s = [0.0f64; 4];
        for k in 0..=scaled.len() {
            for l in 1..=4 {
                let f = f64::from(l);
                self.values
                    .push(F64x4([f * s[0], f * s[1], f * s[2], f * s[3]]));
            }
            if let Some(v) = scaled.get(k) {
                for c in 0..4 {
                    s[c] += f64::from(v[c]);
                }
            }
        }
    }

    /// Columns the table covers.
    pub fn n_cols(&self) -> usize {
        (self.values.len() / 4).saturating_sub(1)
    }
}

/// How a kernel sums: [`Scalar`] (portable) or [`Avx2`] (entered only on CPUs with AVX2).
trait Lanes {
    /// `Σ T[b] − T[a]` over `runs`, two accumulators (even and odd runs, joined at the end).
    fn runs(runs: &[Run], t: &[F64x4]) -> [f64; 4];
    /// `Σ P_i` over `ids` (bin-local), two accumulators likewise.
    fn ids<T: Copy + Into<u64>>(ids: &[T], partials: &[F64x4]) -> [f64; 4];
}

struct Scalar;

impl Lanes for Scalar {
    #[inline(always)]
    fn runs(runs: &[Run], t: &[F64x4]) -> [f64; 4] {
        let (mut a0, mut a1) = ([0.0f64; 4], [0.0f64; 4]);
        let mut pairs = runs.chunks_exact(2);
        for p in &mut pairs {
            let (x0, y0) = p[0].keys();
            let (x1, y1) = p[1].keys();
            let (u0, v0, u1, v1) = (t[x0].0, t[y0].0, t[x1].0, t[y1].0);
            for c in 0..4 {
                a0[c] += v0[c] - u0[c];
                a1[c] += v1[c] - u1[c];
            }
        }
        if let [r] = pairs.remainder() {
            let (x, y) = r.keys();
            let (u, v) = (t[x].0, t[y].0);
            for c in 0..4 {
                a0[c] += v[c] - u[c];
            }
        }
        std::array::from_fn(|c| a0[c] + a1[c])
    }

    #[inline(always)]
    fn ids<T: Copy + Into<u64>>(ids: &[T], partials: &[F64x4]) -> [f64; 4] {
        let (mut a0, mut a1) = ([0.0f64; 4], [0.0f64; 4]);
        let mut pairs = ids.chunks_exact(2);
        for p in &mut pairs {
            let (u, v) = (
                partials[p[0].into() as usize].0,
                partials[p[1].into() as usize].0,
            );
            for c in 0..4 {
                a0[c] += u[c];
                a1[c] += v[c];
            }
        }
        if let [i] = pairs.remainder() {
            let u = partials[(*i).into() as usize].0;
            for c in 0..4 {
                a0[c] += u[c];
            }
        }
        std::array::from_fn(|c| a0[c] + a1[c])
    }
}

#[inline(always)]
fn add4(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    std::array::from_fn(|c| a[c] + b[c])
}

#[inline(always)]
fn to_vec4(a: [f64; 4]) -> Vec4 {
    F64x4(a).to_vec4()
}

/// The AVX2 kernels and the loops compiled for them.
#[allow(unsafe_code)]
mod simd {
    #[cfg(target_arch = "x86_64")]
    use std::arch::x86_64::*;

    #[cfg(target_arch = "x86_64")]
    use super::{F64x4, Lanes, Run};

    /// Whether this CPU can run the AVX2 path.
    pub(super) fn available() -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("avx2")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    #[cfg(target_arch = "x86_64")]
    pub(super) struct Avx2;

    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn load(v: &F64x4) -> __m256d {
        // SAFETY: `v` is a valid, 32-byte aligned `[f64; 4]`; only reached from the
        // `#[target_feature(enable = "avx2")]` functions below (entered after `available()`).
        unsafe { _mm256_load_pd(v.0.as_ptr()) }
    }

    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn store(v: __m256d) -> [f64; 4] {
        let mut out = F64x4::default();
        // SAFETY: as in `load`.
        unsafe { _mm256_store_pd(out.0.as_mut_ptr(), v) };
        out.0
    }

    #[cfg(target_arch = "x86_64")]
    impl Lanes for Avx2 {
        #[inline(always)]
        fn runs(runs: &[Run], t: &[F64x4]) -> [f64; 4] {
            // SAFETY (every intrinsic here): as in `load`.
            unsafe {
                let (mut a0, mut a1) = (_mm256_setzero_pd(), _mm256_setzero_pd());
                let mut pairs = runs.chunks_exact(2);
                for p in &mut pairs {
                    let (x0, y0) = p[0].keys();
                    let (x1, y1) = p[1].keys();
                    a0 = _mm256_add_pd(a0, _mm256_sub_pd(load(&t[y0]), load(&t[x0])));
                    a1 = _mm256_add_pd(a1, _mm256_sub_pd(load(&t[y1]), load(&t[x1])));
                }
                if let [r] = pairs.remainder() {
                    let (x, y) = r.keys();
                    a0 = _mm256_add_pd(a0, _mm256_sub_pd(load(&t[y]), load(&t[x])));
                }
                store(_mm256_add_pd(a0, a1))
            }
        }

        #[inline(always)]
        fn ids<T: Copy + Into<u64>>(ids: &[T], partials: &[F64x4]) -> [f64; 4] {
            // SAFETY (every intrinsic here): as in `load`.
            unsafe {
                let (mut a0, mut a1) = (_mm256_setzero_pd(), _mm256_setzero_pd());
                let mut pairs = ids.chunks_exact(2);
                for p in &mut pairs {
                    a0 = _mm256_add_pd(a0, load(&partials[p[0].into() as usize]));
                    a1 = _mm256_add_pd(a1, load(&partials[p[1].into() as usize]));
                }
                if let [i] = pairs.remainder() {
                    a0 = _mm256_add_pd(a0, load(&partials[(*i).into() as usize]));
                }
                store(_mm256_add_pd(a0, a1))
            }
        }
    }

    /// [`super::RunCsr::chunk`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub(super) fn csr_chunk_avx2(
        m: &super::RunCsr,
        r0: usize,
        t: &[F64x4],
        out: &mut [glam::Vec4],
    ) {
        m.chunk::<Avx2>(r0, t, out);
    }

    /// [`super::RunPlan::bin`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub(super) fn plan_bin_avx2(
        p: &super::RunPlan,
        j: usize,
        t: &[F64x4],
        partials: &mut [F64x4],
        out: &mut [glam::Vec4],
    ) {
        p.bin::<Avx2>(j, t, partials, out);
    }

    /// Runs `avx2` when the CPU has AVX2 (checked by the caller through `available()`),
    /// else nothing: the one place the target-feature functions are entered.
    #[cfg(target_arch = "x86_64")]
    pub(super) fn csr_chunk(
        m: &super::RunCsr,
        r0: usize,
        t: &[F64x4],
        out: &mut [glam::Vec4],
    ) -> bool {
        if !available() {
            return false;
        }
        // SAFETY: the CPU has AVX2 (just checked).
        unsafe { csr_chunk_avx2(m, r0, t, out) };
        true
    }

    /// See [`csr_chunk`].
    #[cfg(target_arch = "x86_64")]
    pub(super) fn plan_bin(
        p: &super::RunPlan,
        j: usize,
        t: &[F64x4],
        partials: &mut [F64x4],
        out: &mut [glam::Vec4],
    ) -> bool {
        if !available() {
            return false;
        }
        // SAFETY: the CPU has AVX2 (just checked).
        unsafe { plan_bin_avx2(p, j, t, partials, out) };
        true
    }

    #[cfg(not(target_arch = "x86_64"))]
    pub(super) fn csr_chunk(
        _: &super::RunCsr,
        _: usize,
        _: &[super::F64x4],
        _: &mut [glam::Vec4],
    ) -> bool {
        false
    }

    #[cfg(not(target_arch = "x86_64"))]
    pub(super) fn plan_bin(
        _: &super::RunPlan,
        _: usize,
        _: &[super::F64x4],
        _: &mut [super::F64x4],
        _: &mut [glam::Vec4],
    ) -> bool {
        false
    }
}

/// Which kernels [`RunCsr::relight_with`] and [`RunPlan::relight_with`] use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RunKernel {
    /// AVX2 when the CPU has it, else scalar.
    #[default]
    Auto,
    /// Portable scalar code.
    Scalar,
}

impl RunKernel {
    /// Whether [`RunKernel::Auto`] runs AVX2 on this CPU.
    pub fn avx2_available() -> bool {
        simd::available()
    }
}

/// Plain `M` as runs, row by row (row-major, `64n` rows): the run-length CSR baseline.
#[derive(Clone, Debug)]
pub struct RunCsr {
    /// Vertices `n`.
    pub n_vertices: usize,
    /// Columns `6N²`.
    pub n_cols: usize,
    /// Row `r` holds `runs[row_ptr[r]..row_ptr[r+1]]`.
    row_ptr: Vec<u32>,
    runs: Vec<Run>,
}

impl RunCsr {
    /// The runs of `m` (validated); `None` when there are more than `u32::MAX` runs.
    pub fn new(m: &TransferMatrix) -> Option<Self> {
        let mut runs = Vec::new();
        let mut row_ptr = Vec::with_capacity(m.n_rows() + 1);
        row_ptr.push(0u32);
        for r in 0..m.n_rows() {
            let (cols, levels) = m.row(r);
            push_runs(cols, levels, &mut runs);
            row_ptr.push(u32::try_from(runs.len()).ok()?);
        }
        Some(RunCsr {
            n_vertices: m.n_vertices,
            n_cols: 6 * (m.face_size as usize).pow(2),
            row_ptr,
            runs,
        })
    }

    /// Runs stored.
    pub fn n_runs(&self) -> usize {
        self.runs.len()
    }

    /// Bytes read per relight: 4 per run, 4 per row offset.
    pub fn bytes(&self) -> usize {
        4 * self.runs.len() + 4 * self.row_ptr.len()
    }

    /// `L_p` of every vertex (row-major, like [`crate::relight_matrix`]) from the prefix
    /// table of the lighting; panics when `table` is for another column count.
    pub fn relight(&self, table: &PrefixTable, out: &mut Vec<Vec4>) {
        self.relight_with(table, RunKernel::Auto, out);
    }

    /// [`RunCsr::relight`] with a chosen kernel.
    pub fn relight_with(&self, table: &PrefixTable, kernel: RunKernel, out: &mut Vec<Vec4>) {
        assert_eq!(table.n_cols(), self.n_cols, "prefix table of another basis");
        let t = &table.values[..];
        out.resize(self.row_ptr.len() - 1, Vec4::ZERO);
        out.par_chunks_mut(N_LOCAL * VERTEX_CHUNK)
            .enumerate()
            .for_each(|(c, block)| {
                let r0 = c * N_LOCAL * VERTEX_CHUNK;
                if kernel == RunKernel::Scalar || !simd::csr_chunk(self, r0, t, block) {
                    self.chunk::<Scalar>(r0, t, block);
                }
            });
    }

    /// Rows `r0..r0 + out.len()`.
    #[inline(always)]
    fn chunk<K: Lanes>(&self, r0: usize, t: &[F64x4], out: &mut [Vec4]) {
        for (i, o) in out.iter_mut().enumerate() {
            let (a, b) = (
                self.row_ptr[r0 + i] as usize,
                self.row_ptr[r0 + i + 1] as usize,
            );
            *o = to_vec4(K::runs(&self.runs[a..b], t));
        }
    }
}

/// Scratch of [`RunPlan::relight`]: one f64 partial product per bicluster.
#[derive(Clone, Debug, Default)]
pub struct RunScratch {
    partials: Vec<F64x4>,
}

/// Algorithm 4 with run-length column sets (module docs) in [`crate::RelightPlan`]'s
/// bin-major layout; output bin-major (`out[j·n + p]`, read by [`crate::shade_bin_major`]).
#[derive(Clone, Debug)]
pub struct RunPlan {
    /// Vertices `n`.
    pub n_vertices: usize,
    /// Columns `6N²`.
    pub n_cols: usize,
    layout: BinMajor<Run>,
}

impl RunPlan {
    /// Reorders `b` (validated) as [`crate::RelightPlan::new`] does; `None` in the same cases.
    pub fn new(b: &BiclusteredTransfer) -> Option<Self> {
        Some(RunPlan {
            n_vertices: b.n_vertices,
            n_cols: 6 * (b.face_size as usize).pow(2),
            layout: BinMajor::new(b, false, push_runs)?,
        })
    }

    /// Runs in the biclusters' column sets and in the residual rows.
    pub fn n_runs(&self) -> (usize, usize) {
        (
            self.layout.cluster_entries.len(),
            self.layout.residual.len(),
        )
    }

    /// Bytes read per relight: 4 per run, 2 or 4 per row membership, 4 per row (two counts),
    /// 4 per bicluster offset.
    pub fn bytes(&self) -> usize {
        self.layout.bytes(4)
    }

    /// `L_p` of every vertex, bin-major, from the prefix table of the lighting; panics when
    /// `table` is for another column count.
    pub fn relight(&self, table: &PrefixTable, scratch: &mut RunScratch, out: &mut Vec<Vec4>) {
        self.relight_with(table, RunKernel::Auto, scratch, out);
    }

    /// [`RunPlan::relight`] with a chosen kernel.
    pub fn relight_with(
        &self,
        table: &PrefixTable,
        kernel: RunKernel,
        scratch: &mut RunScratch,
        out: &mut Vec<Vec4>,
    ) {
        assert_eq!(table.n_cols(), self.n_cols, "prefix table of another basis");
        let t = &table.values[..];
        let n = self.n_vertices;
        let layout = &self.layout;
        scratch
            .partials
            .resize(layout.cluster_ptr.len() - 1, F64x4::default());
        out.resize(n * N_LOCAL, Vec4::ZERO);
        if n == 0 {
            return;
        }
        layout
            .split_bins(&mut scratch.partials)
            .into_par_iter()
            .zip(out.par_chunks_mut(n))
            .enumerate()
            .for_each(|(j, (partials, bin))| {
                if kernel == RunKernel::Scalar || !simd::plan_bin(self, j, t, partials, bin) {
                    self.bin::<Scalar>(j, t, partials, bin);
                }
            });
    }

    /// Bin `j`: its biclusters' partial products (eq. 4.12), then its rows (eqs. 4.13, 4.15).
    #[inline(always)]
    fn bin<K: Lanes>(&self, j: usize, t: &[F64x4], partials: &mut [F64x4], out: &mut [Vec4]) {
        let layout = &self.layout;
        for (i, p) in partials.iter_mut().enumerate() {
            *p = F64x4(K::runs(layout.cluster(j, i), t));
        }
        let partials = &*partials;
        match &layout.row_ids {
            LocalIds::U16(ids) => layout.for_rows(j, ids, out, |a, r| {
                to_vec4(add4(K::ids(a, partials), K::runs(r, t)))
            }),
            LocalIds::U32(ids) => layout.for_rows(j, ids, out, |a, r| {
                to_vec4(add4(K::ids(a, partials), K::runs(r, t)))
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_split_at_gaps_and_level_changes() {
        let cols = [3u16, 4, 5, 7, 8, 9, 10];
        let levels = [4u8, 4, 2, 1, 1, 1, 1];
        let mut runs = Vec::new();
        push_runs(&cols, &levels, &mut runs);
        let got: Vec<(u16, usize, u16)> = runs
            .iter()
            .map(|r| (r.start, r.len(), (r.len_level & 3) + 1))
            .collect();
        assert_eq!(got, vec![(3, 2, 4), (5, 1, 2), (7, 4, 1)]);
    }

    #[test]
    fn a_run_is_the_sum_of_its_columns() {
        let scaled: Vec<Vec4> = (0..20)
            .map(|k| Vec4::new(k as f32 + 0.5, 1.0, 0.25 * k as f32, 0.0))
            .collect();
        let mut t = PrefixTable::default();
        t.build(&scaled);
        assert_eq!(t.n_cols(), 20);
        let run = Run::new(4, 5, 3);
        let got = Scalar::runs(&[run], &t.values);
        for c in 0..3 {
            let want: f64 = (4..9).map(|k| 3.0 * f64::from(scaled[k][c])).sum();
            // Small integers and quarters: every partial sum is exact in f64.
            assert_eq!(got[c], want, "channel {c}");
        }
        if RunKernel::avx2_available() {
            let runs = [run, Run::new(0, 20, 1), Run::new(19, 1, 4)];
            let mut a = Vec::new();
            let mut s = Vec::new();
            let m = RunCsr {
                n_vertices: 0,
                n_cols: 20,
                row_ptr: vec![0, 3],
                runs: runs.to_vec(),
            };
            m.relight_with(&t, RunKernel::Auto, &mut a);
            m.relight_with(&t, RunKernel::Scalar, &mut s);
            assert_eq!(a, s, "AVX2 and scalar sum in the same order");
        }
    }
}
