//! The discretised line space: three slab families, two parallel planes each, a grid of
//! samples on every plane, all in integer coordinates (quanta) so that the crossing test of
//! [`crate::exact`] is exact.
//!
//! Family `α ∈ {x, y, z}` has the planes `α = α₀` and `α = α₁` just outside the scene's box
//! (a margin of 1 % of the largest extent). Its other two axes are `u = α+1`, `v = α+2`
//! (mod 3). A line of family α runs from sample `(i, j)` of plane α₀ to sample `(k, m)` of
//! plane α₁; its parameter is `T = (x_α − α₀)/(α₁ − α₀)`, 0 on the first plane, 1 on the second.
//!
//! Coverage: a line whose direction has `|d_α| ≥ |d_u|, |d_v|` and that meets the box moves
//! by at most `L = α₁ − α₀` in `u` and in `v` between the planes, so both planes' rectangles
//! are the box's `(u, v)` rectangle enlarged by `L` on every side. Every line through the box
//! is then covered by the family of its dominant axis (ties go to the lower axis), and the
//! three families together cover all directions. The price: for a cube, a third of each
//! plane's samples lie over the box (the published field's 76×127 would resolve about 25×42
//! across the box under this choice).
//!
//! Grid: one cell size `h` (in quanta, even) for every plane of every family, so that the
//! largest plane side has `res` samples; sample `k` along `u` sits at the cell centre
//! `lo_u + h·k + h/2`.

use glam::{DVec3, Vec3};

/// Most samples along a plane side.
pub const MAX_RES: u32 = 1024;

/// Most lines of one field (all three families): 2³² − 1, the range of a line index.
pub const MAX_LINES: u64 = u32::MAX as u64;

/// Quanta per largest scene extent: 2²⁴, finer than f32 at the scene's scale.
const QUANTA_PER_EXTENT_LOG2: i32 = 24;

/// One slab family: the planes `α = planes[0]` and `α = planes[1]` and their common grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Slab {
    /// The principal axis α (0 = x, 1 = y, 2 = z).
    pub axis: u8,
    /// α₀ < α₁ in quanta.
    pub planes: [i64; 2],
    /// Lower corner `(u, v)` of the plane rectangle in quanta.
    pub lo: [i64; 2],
    /// Cell size in quanta (even), the same along `u` and `v`.
    pub step: i64,
    /// Samples along `u` and `v`.
    pub n: [u32; 2],
}

impl Slab {
    /// The axes `(α, u, v)`.
    pub fn axes(&self) -> [usize; 3] {
        let a = self.axis as usize;
        [a, (a + 1) % 3, (a + 2) % 3]
    }

    /// Samples on one plane: `n_u · n_v`; also the number of slices and of lines per slice.
    pub fn n_samples(&self) -> u64 {
        u64::from(self.n[0]) * u64::from(self.n[1])
    }

    /// The `(u, v)` quanta of sample `(i, j)`.
    pub fn sample(&self, i: u32, j: u32) -> [i64; 2] {
        [
            self.lo[0] + self.step * i64::from(i) + self.step / 2,
            self.lo[1] + self.step * i64::from(j) + self.step / 2,
        ]
    }

    /// The point of plane `side` (0 or 1) at sample `(i, j)`, as integer xyz quanta.
    pub fn point(&self, side: usize, i: u32, j: u32) -> [i64; 3] {
        let [a, u, v] = self.axes();
        let s = self.sample(i, j);
        let mut p = [0i64; 3];
        p[a] = self.planes[side];
        p[u] = s[0];
        p[v] = s[1];
        p
    }
}

/// Where a line lives: family, first-plane sample `(i, j)`, second-plane sample `(k, m)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LineCoord {
    /// Family (principal axis).
    pub family: u8,
    /// Sample on plane α₀ along `u`.
    pub i: u32,
    /// Sample on plane α₀ along `v`.
    pub j: u32,
    /// Sample on plane α₁ along `u`.
    pub k: u32,
    /// Sample on plane α₁ along `v`.
    pub m: u32,
}

/// The whole line space: the quantisation and the three slabs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineSpace {
    /// World position of the integer origin.
    pub origin: DVec3,
    /// World size of one quantum (a power of two).
    pub quantum: f64,
    /// The families x, y, z.
    pub slabs: [Slab; 3],
}

/// Why a line space could not be made.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SpaceError {
    /// The resolution is outside `1..=MAX_RES`.
    #[error("resolution {0} must be between 1 and {MAX_RES}")]
    Resolution(u32),
    /// The bounds are not finite or empty.
    #[error("scene bounds are not finite or are inverted")]
    Bounds,
    /// Too many lines.
    #[error("{0} lines exceed the limit of {MAX_LINES}; lower the resolution")]
    TooManyLines(u64),
}

impl LineSpace {
    /// The line space around the box `[lo, hi]` with `res` samples along the largest plane side.
    pub fn new(lo: Vec3, hi: Vec3, res: u32) -> Result<LineSpace, SpaceError> {
        if !(1..=MAX_RES).contains(&res) {
            return Err(SpaceError::Resolution(res));
        }
        if !(lo.is_finite() && hi.is_finite()) || lo.cmpgt(hi).any() {
            return Err(SpaceError::Bounds);
        }
        let (lo, hi) = (lo.as_dvec3(), hi.as_dvec3());
        let ext = (hi - lo).max_element().max(1e-6);
        let quantum = 2f64.powi(ext.log2().floor() as i32 - QUANTA_PER_EXTENT_LOG2);
        let origin = ((lo + hi) * 0.5 / quantum).round() * quantum;
        let q = |x: f64, a: usize| ((x - origin[a]) / quantum).round() as i64;
        let qlo = [q(lo.x, 0), q(lo.y, 1), q(lo.z, 2)];
        let qhi = [q(hi.x, 0), q(hi.y, 1), q(hi.z, 2)];
        let margin = ((0.01 * ext / quantum) as i64).max(2);
        // Plane pairs and enlarged rectangles first, then one cell size for all.
        let mut rects = [[[0i64; 2]; 2]; 3];
        let mut planes = [[0i64; 2]; 3];
        let mut longest = 1i64;
        for a in 0..3 {
            let (u, v) = ((a + 1) % 3, (a + 2) % 3);
            planes[a] = [qlo[a] - margin, qhi[a] + margin];
            let l = planes[a][1] - planes[a][0];
            rects[a] = [[qlo[u] - l, qhi[u] + l], [qlo[v] - l, qhi[v] + l]];
            longest = longest.max(rects[a][0][1] - rects[a][0][0]);
            longest = longest.max(rects[a][1][1] - rects[a][1][0]);
        }
        let mut step = (longest + i64::from(res) - 1) / i64::from(res);
        step += step & 1;
        let mut slabs = [Slab {
            axis: 0,
            planes: [0; 2],
            lo: [0; 2],
            step,
            n: [1; 2],
        }; 3];
        let mut total = 0u64;
        for a in 0..3 {
            let mut n = [0u32; 2];
            let mut lo2 = [0i64; 2];
            for s in 0..2 {
                let w = rects[a][s][1] - rects[a][s][0];
                let cells = ((w + step - 1) / step).max(1);
                n[s] = cells as u32;
                let centre = (rects[a][s][0] + rects[a][s][1]) / 2;
                lo2[s] = centre - cells * step / 2;
            }
            slabs[a] = Slab {
                axis: a as u8,
                planes: planes[a],
                lo: lo2,
                step,
                n,
            };
            total += slabs[a].n_samples() * slabs[a].n_samples();
        }
        if total > MAX_LINES {
            return Err(SpaceError::TooManyLines(total));
        }
        Ok(LineSpace {
            origin,
            quantum,
            slabs,
        })
    }

    /// World position of integer quanta `p`.
    pub fn world(&self, p: [i64; 3]) -> DVec3 {
        self.origin + DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) * self.quantum
    }

    /// Quanta of world position `p`, rounded.
    pub fn quantise(&self, p: Vec3) -> [i64; 3] {
        let q = (p.as_dvec3() - self.origin) / self.quantum;
        [q.x.round() as i64, q.y.round() as i64, q.z.round() as i64]
    }

    /// Slices (pencils through one first-plane sample) of every family.
    pub fn n_slices(&self) -> u64 {
        self.slabs.iter().map(Slab::n_samples).sum()
    }

    /// Lines of every family.
    pub fn n_lines(&self) -> u64 {
        self.slabs
            .iter()
            .map(|s| s.n_samples() * s.n_samples())
            .sum()
    }

    /// Pages (scanlines: one slice, one row `m` of the second plane) of every family.
    pub fn n_pages(&self) -> u64 {
        self.slabs
            .iter()
            .map(|s| s.n_samples() * u64::from(s.n[1]))
            .sum()
    }

    /// The family and first-plane sample `(i, j)` of global slice `s` (families in order x,
    /// y, z; within one, `j` major, `i` minor). Precondition: `s < n_slices()`.
    pub fn slice_coord(&self, mut s: u64) -> (u8, u32, u32) {
        for slab in &self.slabs {
            let n = slab.n_samples();
            if s < n {
                return (
                    slab.axis,
                    (s % u64::from(slab.n[0])) as u32,
                    (s / u64::from(slab.n[0])) as u32,
                );
            }
            s -= n;
        }
        panic!("slice index out of range");
    }

    /// Global index of the first slice of `family`.
    pub fn slice_base(&self, family: u8) -> u64 {
        self.slabs[..family as usize]
            .iter()
            .map(Slab::n_samples)
            .sum()
    }

    /// Global index of the first page of `family`.
    pub fn page_base(&self, family: u8) -> u64 {
        self.slabs[..family as usize]
            .iter()
            .map(|s| s.n_samples() * u64::from(s.n[1]))
            .sum()
    }

    /// Global page index of line `l` (its page holds the lines `k = 0..n_u` of row `m`).
    pub fn page_of(&self, l: &LineCoord) -> u64 {
        let s = &self.slabs[l.family as usize];
        let slice = u64::from(l.j) * u64::from(s.n[0]) + u64::from(l.i);
        self.page_base(l.family) + slice * u64::from(s.n[1]) + u64::from(l.m)
    }

    /// Both ends of line `l` in integer quanta: `(E on α₀, G on α₁)`.
    pub fn endpoints(&self, l: &LineCoord) -> ([i64; 3], [i64; 3]) {
        let s = &self.slabs[l.family as usize];
        (s.point(0, l.i, l.j), s.point(1, l.k, l.m))
    }

    /// Where the ray's line meets the planes of the family of its dominant axis, in
    /// continuous grid coordinates (sample `k` is at `k`): `(family, [i, j, k, m], T of the
    /// origin, ascending)`, `ascending` when the ray runs towards α₁. `None` for a zero or
    /// non-finite direction.
    pub fn locate(&self, origin: Vec3, dir: Vec3) -> Option<Located> {
        let ad = dir.abs();
        let a = if ad.x >= ad.y && ad.x >= ad.z {
            0
        } else if ad.y >= ad.z {
            1
        } else {
            2
        };
        let s = &self.slabs[a];
        let [_, u, v] = s.axes();
        let o = (origin.as_dvec3() - self.origin) / self.quantum;
        let d = dir.as_dvec3();
        if !(d[a] != 0.0 && d.is_finite() && o.is_finite()) {
            return None;
        }
        let h = s.step as f64;
        let mut g = [0f64; 4];
        for side in 0..2 {
            let t = (s.planes[side] as f64 - o[a]) / d[a];
            let pu = o[u] + t * d[u];
            let pv = o[v] + t * d[v];
            g[2 * side] = (pu - s.lo[0] as f64) / h - 0.5;
            g[2 * side + 1] = (pv - s.lo[1] as f64) / h - 0.5;
        }
        let t_origin = (o[a] - s.planes[0] as f64) / (s.planes[1] - s.planes[0]) as f64;
        Some(Located {
            family: a as u8,
            grid: g,
            t_origin,
            ascending: d[a] > 0.0,
        })
    }

    /// The line nearest to a located ray: each grid coordinate rounded and clamped.
    pub fn nearest(&self, loc: &Located) -> LineCoord {
        let s = &self.slabs[loc.family as usize];
        let r = |x: f64, n: u32| (x.round().max(0.0) as u32).min(n - 1);
        LineCoord {
            family: loc.family,
            i: r(loc.grid[0], s.n[0]),
            j: r(loc.grid[1], s.n[1]),
            k: r(loc.grid[2], s.n[0]),
            m: r(loc.grid[3], s.n[1]),
        }
    }

    /// The up to 16 lines at the corners of the grid cell holding a located ray (floor and
    /// floor + 1 of each coordinate, clamped; duplicates removed at the borders), into `out`.
    pub fn corners(&self, loc: &Located, out: &mut Vec<LineCoord>) {
        self.neighbourhood(loc, 1, out);
    }

    /// The lines whose every grid coordinate is within `floor − r + 1 ..= floor + r` of the
    /// ray's (clamped, duplicates removed): `(2r)⁴` lines inside the grid; `r = 1` gives the
    /// cell's corners.
    pub fn neighbourhood(&self, loc: &Located, r: u32, out: &mut Vec<LineCoord>) {
        out.clear();
        let s = &self.slabs[loc.family as usize];
        let range = |x: f64, n: u32| -> (u32, u32) {
            let f = x.floor();
            let lo = (f - f64::from(r) + 1.0).clamp(0.0, f64::from(n - 1)) as u32;
            let hi = (f + f64::from(r)).clamp(0.0, f64::from(n - 1)) as u32;
            (lo, hi)
        };
        let (i0, i1) = range(loc.grid[0], s.n[0]);
        let (j0, j1) = range(loc.grid[1], s.n[1]);
        let (k0, k1) = range(loc.grid[2], s.n[0]);
        let (m0, m1) = range(loc.grid[3], s.n[1]);
        for m in m0..=m1 {
            for k in k0..=k1 {
                for j in j0..=j1 {
                    for i in i0..=i1 {
                        out.push(LineCoord {
                            family: loc.family,
                            i,
                            j,
                            k,
                            m,
                        });
                    }
                }
            }
        }
    }
}

/// A ray located in the line space (see [`LineSpace::locate`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Located {
    /// Family of the dominant axis.
    pub family: u8,
    /// Continuous grid coordinates `[i, j, k, m]`.
    pub grid: [f64; 4],
    /// T of the ray's origin along the family's axis.
    pub t_origin: f64,
    /// Whether the ray runs towards α₁ (ascending T).
    pub ascending: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_lines_locate_to_themselves() {
        let sp = LineSpace::new(Vec3::new(-1.0, -0.5, -2.0), Vec3::new(1.0, 0.5, 2.0), 24).unwrap();
        for f in 0..3u8 {
            let s = sp.slabs[f as usize];
            let l = LineCoord {
                family: f,
                i: s.n[0] / 2,
                j: s.n[1] / 3,
                k: s.n[0] / 2 + 1,
                m: s.n[1] / 3,
            };
            let (e, g) = sp.endpoints(&l);
            let (e, g) = (sp.world(e), sp.world(g));
            let mid = (e + g) * 0.5;
            let dir = (g - e).normalize();
            let loc = sp.locate(mid.as_vec3(), dir.as_vec3()).unwrap();
            assert_eq!(loc.family, f);
            assert_eq!(sp.nearest(&loc), l);
            assert!(loc.ascending);
            assert!((loc.t_origin - 0.5).abs() < 1e-6);
        }
    }

    #[test]
    fn resolution_is_bounded() {
        assert!(LineSpace::new(Vec3::ZERO, Vec3::ONE, 0).is_err());
        assert!(LineSpace::new(Vec3::ZERO, Vec3::ONE, MAX_RES + 1).is_err());
        assert!(LineSpace::new(Vec3::ONE, Vec3::ZERO, 8).is_err());
    }
}
