//! Zonal-harmonic lobe fitting of an RTT (LDPRT, Sloan, Luna, Snyder 2005; dissertation
//! eqs. 4.2 and 4.7).
//!
//! Each (texel, view) cell's SH vector `B` is approximated by `N` lobes,
//! `B ≈ Σ_i y(s_i) ⊙ G_i` (eq. 4.2), where `G_i` repeats the per-band ZH coefficient
//! `g_il` over the `2l+1` coefficients of band `l`; so lobe `i` has SH coefficients
//! `g_il · y_lm(s_i)`. This `g` already contains the `√(4π/(2l+1))` factor of the ZH rotation
//! formula (an open question of the reconstruction; here it is absorbed, so eq. 4.2 reads
//! literally). The fitting error of a cell is eq. 4.7,
//! `E = ∫ (B(s) − Σ_i y(s)ᵀ(y(s_i) ⊙ G_i))² ds = Σ_c ‖B_c − Σ_i y(s_i) ⊙ G_ic‖²`
//! (SH is orthonormal), summed over the three colour channels.
//!
//! For fixed axes the problem splits by band: per band `l` and channel, a linear least-squares
//! problem in `N` unknowns with `2l+1` equations, solved in closed form through the normal
//! equations with a tiny ridge (1e−10 of the normal matrix's trace) that picks the
//! minimum-norm solution where the band has fewer equations than lobes.
//! The axes are found by a derivative-free pattern search: each axis is moved along the two
//! directions of its tangent plane by ±step, a move is kept when it lowers E, the step halves
//! after a sweep without improvement (from 0.35 rad down to 1e−4 rad). Initialisation: the
//! first lobe's axis is the band-1 direction of the cell (the optimal axis of a pure band-1
//! lobe); lobe `N+1` starts from the `N`-lobe solution plus the direction where the residual is
//! largest (over 162 directions); and for neighbour coherence the left neighbour's axes are
//! tried too and the start with the lower E is kept. Lobe counts 1..N are fitted in turn, so
//! E is non-increasing in N by construction (up to the ridge).

use glam::Vec3;
use rayon::prelude::*;

use crate::btf::DirSampling;
use crate::rtt::Rtt;

/// Most lobes per cell.
pub const MAX_LOBES: usize = 4;

/// The fitted lobes of every (texel, view) cell of an RTT.
#[derive(Clone, Debug, PartialEq)]
pub struct LobeRtt {
    /// Texels in u.
    pub res_u: u32,
    /// Texels in v.
    pub res_v: u32,
    /// View bins.
    pub view: DirSampling,
    /// SH bands of the lobes.
    pub n_bands: u32,
    /// Lobes per cell.
    pub n_lobes: u32,
    /// Unit axes (local frame), index `cell * n_lobes + i`, `cell = texel * view.len() + view_idx`.
    pub axes: Vec<[f32; 3]>,
    /// RGB ZH coefficients, index `(cell * n_lobes + i) * n_bands + l`.
    pub zh: Vec<[f32; 3]>,
    /// Eq. 4.7 error per cell (sum over channels).
    pub error: Vec<f32>,
}

impl LobeRtt {
    /// Number of cells.
    pub fn n_cells(&self) -> usize {
        self.res_u as usize * self.res_v as usize * self.view.len()
    }

    /// The SH coefficients the lobes of `cell` stand for.
    pub fn cell_coeffs(&self, cell: usize) -> Vec<[f32; 3]> {
        let nl = self.n_lobes as usize;
        let nb = self.n_bands as usize;
        let axes: Vec<Vec3> = (0..nl)
            .map(|i| Vec3::from(self.axes[cell * nl + i]))
            .collect();
        let zh = &self.zh[cell * nl * nb..(cell + 1) * nl * nb];
        lobe_coeffs(&axes, zh, nb)
    }
}

/// Fitting options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitConfig {
    /// Lobes per cell (1..=[`MAX_LOBES`]).
    pub n_lobes: usize,
    /// Use the left neighbour's axes as a second start (neighbour coherence).
    pub coherence: bool,
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            n_lobes: 4,
            coherence: true,
        }
    }
}

/// Totals of a fit.
#[derive(Clone, Debug, PartialEq)]
pub struct FitReport {
    /// Σ over cells of E for 1, 2, …, n_lobes lobes.
    pub error_per_n: Vec<f64>,
    /// Σ over cells of ‖B‖² (the E of zero lobes).
    pub energy: f64,
}

/// One fitted cell.
#[derive(Clone, Debug, PartialEq)]
pub struct CellFit {
    /// Unit axes.
    pub axes: Vec<Vec3>,
    /// ZH coefficients, `[i * n_bands + l]`, RGB.
    pub zh: Vec<[f32; 3]>,
    /// Eq. 4.7 error.
    pub error: f64,
}

/// SH coefficients of lobes with `axes` and ZH coefficients `zh` (`[i * n_bands + l]`).
pub fn lobe_coeffs(axes: &[Vec3], zh: &[[f32; 3]], n_bands: usize) -> Vec<[f32; 3]> {
    let nc = n_bands * n_bands;
    let mut out = vec![[0.0f32; 3]; nc];
    let mut y = vec![0.0f32; nc];
    for (i, a) in axes.iter().enumerate() {
        prt_sh::eval_basis(n_bands, a.to_array(), &mut y);
        for l in 0..n_bands {
            let g = zh[i * n_bands + l];
            for k in l * l..(l + 1) * (l + 1) {
                for c in 0..3 {
                    out[k][c] += g[c] * y[k];
                }
            }
        }
    }
    out
}

/// Solves the small symmetric positive definite system `m x = b` (n ≤ 4) by Cholesky.
fn solve_spd(n: usize, m: &mut [f64; 16], b: &mut [[f64; 3]; 4]) {
    for j in 0..n {
        let mut d = m[j * 4 + j];
        for k in 0..j {
            d -= m[j * 4 + k] * m[j * 4 + k];
        }
        let d = d.max(1e-300).sqrt();
        m[j * 4 + j] = d;
        for i in j + 1..n {
            let mut s = m[i * 4 + j];
            for k in 0..j {
                s -= m[i * 4 + k] * m[j * 4 + k];
            }
            m[i * 4 + j] = s / d;
        }
    }
    for c in 0..3 {
        for i in 0..n {
            let mut s = b[i][c];
            for k in 0..i {
                s -= m[i * 4 + k] * b[k][c];
            }
            b[i][c] = s / m[i * 4 + i];
        }
        for i in (0..n).rev() {
            let mut s = b[i][c];
            for k in i + 1..n {
                s -= m[k * 4 + i] * b[k][c];
            }
            b[i][c] = s / m[i * 4 + i];
        }
    }
}

/// The closed-form band-wise ZH coefficients for fixed `axes` and the resulting eq. 4.7
/// error. `target` holds `n_bands²` RGB coefficients.
pub fn fit_zh_fixed_axes(
    target: &[[f32; 3]],
    n_bands: usize,
    axes: &[Vec3],
) -> (Vec<[f32; 3]>, f64) {
    let n = axes.len();
    assert!(
        n <= MAX_LOBES,
        "fit_zh_fixed_axes: at most {MAX_LOBES} lobes"
    );
    let nc = n_bands * n_bands;
    let mut y = [[0.0f32; 64]; MAX_LOBES];
    for (i, a) in axes.iter().enumerate() {
        prt_sh::eval_basis(n_bands, a.to_array(), &mut y[i][..nc]);
    }
    let mut zh = vec![[0.0f32; 3]; n * n_bands];
    let mut err = 0.0f64;
    for l in 0..n_bands {
        let (k0, k1) = (l * l, (l + 1) * (l + 1));
        let mut m = [0.0f64; 16];
        let mut rhs = [[0.0f64; 3]; 4];
        let mut trace = 0.0;
        for i in 0..n {
            for j in 0..=i {
                let mut s = 0.0f64;
                for k in k0..k1 {
                    s += y[i][k] as f64 * y[j][k] as f64;
                }
                m[i * 4 + j] = s;
                m[j * 4 + i] = s;
            }
            trace += m[i * 4 + i];
            for k in k0..k1 {
                for c in 0..3 {
                    rhs[i][c] += y[i][k] as f64 * target[k][c] as f64;
                }
            }
        }
        let ridge = 1e-10 * trace.max(1e-30);
        for i in 0..n {
            m[i * 4 + i] += ridge;
        }
        if n > 0 {
            solve_spd(n, &mut m, &mut rhs);
        }
        for i in 0..n {
            zh[i * n_bands + l] = [rhs[i][0] as f32, rhs[i][1] as f32, rhs[i][2] as f32];
        }
        for k in k0..k1 {
            for c in 0..3 {
                let mut r = target[k][c] as f64;
                for i in 0..n {
                    r -= zh[i * n_bands + l][c] as f64 * y[i][k] as f64;
                }
                err += r * r;
            }
        }
    }
    (zh, err)
}

/// The direction of the band-1 part of `f` (summed over channels): the axis of the best
/// single band-1 lobe; +z when band 1 vanishes.
fn band1_axis(f: &[[f32; 3]]) -> Vec3 {
    if f.len() < 4 {
        return Vec3::Z;
    }
    let s = |k: usize| f[k][0] + f[k][1] + f[k][2];
    // Band 1 is √(3/4π)·(y, z, x) at indices 1, 2, 3.
    Vec3::new(s(3), s(1), s(2))
        .try_normalize()
        .unwrap_or(Vec3::Z)
}

/// 162 roughly uniform directions (a Fibonacci sphere) for residual peak search.
fn search_dirs() -> Vec<Vec3> {
    let n = 162;
    let ga = std::f32::consts::PI * (3.0 - 5.0f32.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f32 + 1.0) / n as f32;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = ga * i as f32;
            Vec3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect()
}

fn tangents(a: Vec3) -> (Vec3, Vec3) {
    let t = a.any_orthonormal_vector();
    (t, a.cross(t))
}

/// Pattern search over the axes (see the module docs) from `axes`.
fn refine(target: &[[f32; 3]], n_bands: usize, axes: &mut [Vec3]) -> f64 {
    let mut best = fit_zh_fixed_axes(target, n_bands, axes).1;
    let mut step = 0.35f32;
    let mut sweeps = 0;
    while step > 1e-4 && sweeps < 400 {
        sweeps += 1;
        let mut improved = false;
        for i in 0..axes.len() {
            let (t1, t2) = tangents(axes[i]);
            for dir in [t1, -t1, t2, -t2] {
                let old = axes[i];
                axes[i] = (old + dir * step.tan()).normalize();
                let e = fit_zh_fixed_axes(target, n_bands, axes).1;
                if e < best {
                    best = e;
                    improved = true;
                } else {
                    axes[i] = old;
                }
            }
        }
        if !improved {
            step *= 0.5;
        }
    }
    best
}

/// Fits 1..=`n_lobes` lobes to one cell in turn; returns the fit for each count.
/// `neighbour` (the left neighbour's axes for each count) is a second start.
pub fn fit_cell(
    target: &[[f32; 3]],
    n_bands: usize,
    n_lobes: usize,
    neighbour: Option<&[CellFit]>,
) -> Vec<CellFit> {
    assert!(
        (1..=MAX_LOBES).contains(&n_lobes),
        "fit_cell: 1..={MAX_LOBES} lobes"
    );
    let dirs = search_dirs();
    let mut out: Vec<CellFit> = Vec::with_capacity(n_lobes);
    let mut y = vec![0.0f32; n_bands * n_bands];
    for n in 1..=n_lobes {
        let mut axes: Vec<Vec3> = match out.last() {
            None => vec![band1_axis(target)],
            Some(prev) => {
                // Residual of the previous fit; the new axis goes where it is largest.
                let rec = lobe_coeffs(&prev.axes, &prev.zh, n_bands);
                let res: Vec<[f32; 3]> = target
                    .iter()
                    .zip(&rec)
                    .map(|(t, r)| [t[0] - r[0], t[1] - r[1], t[2] - r[2]])
                    .collect();
                let mut best = (f32::NEG_INFINITY, Vec3::Z);
                for d in &dirs {
                    prt_sh::eval_basis(n_bands, d.to_array(), &mut y);
                    let v: f32 = res
                        .iter()
                        .zip(&y)
                        .map(|(r, yk)| (r[0] + r[1] + r[2]) * yk)
                        .sum::<f32>()
                        .abs();
                    if v > best.0 {
                        best = (v, *d);
                    }
                }
                let mut a = prev.axes.clone();
                a.push(best.1);
                a
            }
        };
        if let Some(nb) = neighbour.and_then(|nb| nb.get(n - 1)) {
            let e0 = fit_zh_fixed_axes(target, n_bands, &axes).1;
            let e1 = fit_zh_fixed_axes(target, n_bands, &nb.axes).1;
            if e1 < e0 {
                axes = nb.axes.clone();
            }
        }
        refine(target, n_bands, &mut axes);
        let (zh, error) = fit_zh_fixed_axes(target, n_bands, &axes);
        out.push(CellFit { axes, zh, error });
    }
    out
}

/// Fits lobes to every cell of `rtt`. Rows of texels run in parallel; within a row cells are
/// fitted left to right so a cell can start from its left neighbour: deterministic at any
/// thread count.
pub fn fit_lobes(rtt: &Rtt, cfg: &FitConfig) -> (LobeRtt, FitReport) {
    let n_lobes = cfg.n_lobes.clamp(1, MAX_LOBES);
    let nb = rtt.n_bands as usize;
    let n_view = rtt.view.len();
    let res_u = rtt.res_u as usize;
    let rows: Vec<Vec<Vec<CellFit>>> = (0..rtt.res_v as usize)
        .into_par_iter()
        .map(|tv| {
            let mut row: Vec<Vec<CellFit>> = Vec::with_capacity(res_u * n_view);
            for tu in 0..res_u {
                let texel = tv * res_u + tu;
                for v in 0..n_view {
                    let neighbour = if cfg.coherence && tu > 0 {
                        Some(row[(tu - 1) * n_view + v].as_slice())
                    } else {
                        None
                    };
                    let fits = fit_cell(rtt.cell(texel, v), nb, n_lobes, neighbour);
                    row.push(fits);
                }
            }
            row
        })
        .collect();
    let mut error_per_n = vec![0.0f64; n_lobes];
    let mut energy = 0.0f64;
    let n_cells = rtt.n_cells();
    let mut axes = Vec::with_capacity(n_cells * n_lobes);
    let mut zh = Vec::with_capacity(n_cells * n_lobes * nb);
    let mut error = Vec::with_capacity(n_cells);
    let mut cell = 0;
    for row in &rows {
        for fits in row {
            for (n, f) in fits.iter().enumerate() {
                error_per_n[n] += f.error;
            }
            energy += rtt
                .cell(cell / n_view, cell % n_view)
                .iter()
                .map(|c| (c[0] as f64).powi(2) + (c[1] as f64).powi(2) + (c[2] as f64).powi(2))
                .sum::<f64>();
            let last = fits.last().expect("at least one lobe");
            axes.extend(last.axes.iter().map(|a| a.to_array()));
            zh.extend_from_slice(&last.zh);
            error.push(last.error as f32);
            cell += 1;
        }
    }
    (
        LobeRtt {
            res_u: rtt.res_u,
            res_v: rtt.res_v,
            view: rtt.view,
            n_bands: rtt.n_bands,
            n_lobes: n_lobes as u32,
            axes,
            zh,
            error,
        },
        FitReport {
            error_per_n,
            energy,
        },
    )
}

/// The first `n_lobes` lobes of every cell of `lobes` (fitted to `rtt`), their ZH
/// coefficients re-solved in closed form for the kept axes ([`fit_zh_fixed_axes`]): a cheap
/// way to shade with fewer lobes than were fitted (E is at least that of an `n_lobes` fit).
/// Returns `lobes` unchanged when `n_lobes` is not below its count.
///
/// Panics if `rtt` is not the RTT `lobes` was fitted to (cell count or bands differ).
pub fn truncate_lobes(lobes: &LobeRtt, rtt: &Rtt, n_lobes: usize) -> LobeRtt {
    let have = lobes.n_lobes as usize;
    let n = n_lobes.clamp(1, have.max(1));
    if n >= have {
        return lobes.clone();
    }
    assert_eq!(
        lobes.n_cells(),
        rtt.n_cells(),
        "truncate_lobes: cell counts differ"
    );
    assert_eq!(
        lobes.n_bands, rtt.n_bands,
        "truncate_lobes: band counts differ"
    );
    let nb = lobes.n_bands as usize;
    let n_view = rtt.view.len();
    // Per cell: the kept axes, their re-solved ZH coefficients, the fitting error.
    type CellFit = (Vec<[f32; 3]>, Vec<[f32; 3]>, f32);
    let cells: Vec<CellFit> = (0..lobes.n_cells())
        .into_par_iter()
        .map(|cell| {
            let axes: Vec<Vec3> = (0..n)
                .map(|i| Vec3::from(lobes.axes[cell * have + i]))
                .collect();
            let (zh, e) = fit_zh_fixed_axes(rtt.cell(cell / n_view, cell % n_view), nb, &axes);
            (axes.iter().map(|a| a.to_array()).collect(), zh, e as f32)
        })
        .collect();
    let mut out = LobeRtt {
        n_lobes: n as u32,
        axes: Vec::with_capacity(cells.len() * n),
        zh: Vec::with_capacity(cells.len() * n * nb),
        error: Vec::with_capacity(cells.len()),
        ..lobes.clone()
    };
    for (a, z, e) in cells {
        out.axes.extend(a);
        out.zh.extend(z);
        out.error.push(e);
    }
    out
}
