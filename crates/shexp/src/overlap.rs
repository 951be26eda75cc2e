//! A remedy for overlap darkening (issue 8, item 6; ours, not the dissertation's).
//!
//! Binary visibility is idempotent (`V·V = V`), truncated SH products are not: `k`
//! coincident copies of a cap darken the receiver `k` times, and SHEXP's
//! `exp*(Σ f_b)` is the same `k`-th power in the product algebra. Sphere sets overlap
//! by construction (a fitted set covers the mesh with intersecting balls), and seen
//! from a receiver, spheres behind one another give nested caps.
//!
//! The remedy merges, per receiver, the caps that mostly coincide before the log sum:
//! while some pair of seen caps shares more than `τ` of the smaller cap's solid angle
//! (closed form, [`cap_intersection_solid_angle`]), the pair sharing the most is
//! replaced by one cap with the solid angle of their union `Ω_a + Ω_b − Ω_ab`, about the
//! mean of their axes weighted by the solid angle each does not share. `k` coincident
//! copies become the single cap, and a cap nested in another merges into the outer one,
//! exactly; partly overlapping pairs below `τ` are summed as before, and a merged union
//! that is not round is approximated by a cap of its solid angle. Only pairs whose
//! axes are closer than the larger half-angle are candidates (otherwise the smaller
//! cap's axis lies outside the larger cap and they share about half of it at most), so
//! `τ ≥ ½` loses nothing to that filter. [`OverlapMerge::DEFAULT_TAU`] = 0.75 was chosen
//! on the elephant test of `tests/overlap_remedy.rs` (0.6 to 0.85 measured there).
//!
//! The first remedy tried, scaling each log by `w_b = Ω_b / (Ω_b + Σ_c Ω_bc)` (exact for
//! coincident copies), doubled the error on the same test (object vertices 27 % vs
//! 13.6 % for plain HYB, ground 30 % vs 13.5 %): `exp*(w f)` with `w < 1` makes the
//! parts of a cap that are not shared translucent. It is not kept.
//!
//! Products cannot use the remedy's rule cheaply (they would need the merged cap's
//! visibility product per receiver, which is what they compute anyway), so it is for the
//! SHEXP methods ([`crate::FrameContext::overlap`]).

use crate::cull::seen_cap;
use glam::Vec3;
use prt_geom::Sphere;
use prt_sh::{Shexp, n_coeffs};
use std::f64::consts::{PI, TAU};

/// The overlap remedy's setting: merge pairs of seen caps sharing more than `tau` of the
/// smaller cap's solid angle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OverlapMerge {
    /// Shared fraction of the smaller cap above which two caps merge, in `[½, 1]`.
    pub tau: f32,
}

impl OverlapMerge {
    /// The threshold measured best on the elephant test (object and ground vertices).
    pub const DEFAULT_TAU: f32 = 0.75;
}

impl Default for OverlapMerge {
    fn default() -> Self {
        OverlapMerge {
            tau: Self::DEFAULT_TAU,
        }
    }
}

/// Solid angle of a cap of half-angle `a`: `2π(1 − cos a)`.
#[inline]
pub fn cap_solid_angle(a: f64) -> f64 {
    TAU * (1.0 - a.cos())
}

/// Solid angle shared by two caps of half-angles `a`, `b` (radians, in `[0, π/2]`) whose
/// axes are `d` radians apart: zero when `d ≥ a + b`, the smaller cap when one contains
/// the other, and otherwise (the lens)
///
/// ```text
/// Ω = 2[π − γ − cos a · α' − cos b · β']
/// ```
///
/// with `γ`, `α'`, `β'` the angles of the spherical triangle formed by the two axes and
/// a point where the cap boundaries cross (at that point, at axis `a`, at axis `b`):
/// Gauss–Bonnet on the lens. Tested against quadrature.
pub fn cap_intersection_solid_angle(a: f64, b: f64, d: f64) -> f64 {
    if d >= a + b {
        return 0.0;
    }
    if d <= (a - b).abs() {
        return cap_solid_angle(a.min(b));
    }
    let (ca, cb, cd) = (a.cos(), b.cos(), d.cos());
    let (sa, sb, sd) = (a.sin(), b.sin(), d.sin());
    let clamp = |x: f64| x.clamp(-1.0, 1.0);
    let gamma = clamp((cd - ca * cb) / (sa * sb)).acos();
    let alpha = clamp((cb - ca * cd) / (sa * sd)).acos();
    let beta = clamp((ca - cb * cd) / (sb * sd)).acos();
    (2.0 * (PI - gamma - ca * alpha - cb * beta)).clamp(0.0, cap_solid_angle(a.min(b)))
}

/// Reusable buffers of [`merged_caps_into`] (one per thread).
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    /// Seen caps: (sphere index, axis, half-angle, solid angle, alive).
    caps: Vec<(usize, Vec3, f64, f64, bool)>,
    /// Candidate pairs and their shared fraction of the smaller cap.
    candidates: Vec<(u32, u32, f64, f64)>,
}

impl Scratch {
    /// The pairs of cap `i` with every other alive cap `j < below` that share more than
    /// `tau` of the smaller one, appended to the candidates (lower index first) with the
    /// fraction and the shared solid angle.
    fn add_candidates(&mut self, i: usize, below: usize, tau: f64) {
        let (_, di, ai, oi, _) = self.caps[i];
        for (j, &(_, dj, aj, oj, alive)) in self.caps[..below].iter().enumerate() {
            if j == i || !alive {
                continue;
            }
            let cos_d = f64::from(di.dot(dj)).clamp(-1.0, 1.0);
            if cos_d <= ai.max(aj).cos() {
                continue;
            }
            let shared = cap_intersection_solid_angle(ai, aj, cos_d.acos());
            let q = shared / oi.min(oj).max(1e-30);
            if q > tau {
                self.candidates
                    .push((j.min(i) as u32, j.max(i) as u32, q, shared));
            }
        }
    }
}

/// The seen caps of the receiver `(p, n)` after merging ([`OverlapMerge`]), as
/// `(sphere index, axis, half-angle)`: a merged cap keeps the index of the first sphere of
/// its pair. Spheres the receiver does not see, or merged away, are absent.
pub fn merged_caps(
    p: Vec3,
    n: Vec3,
    spheres: &[Sphere],
    merge: OverlapMerge,
) -> Vec<(usize, Vec3, f32)> {
    let mut out = Vec::new();
    merged_caps_into(p, n, spheres, merge, &mut Scratch::default(), &mut out);
    out
}

/// [`merged_caps`] into `out` (cleared) with reusable buffers.
pub fn merged_caps_into(
    p: Vec3,
    n: Vec3,
    spheres: &[Sphere],
    merge: OverlapMerge,
    scratch: &mut Scratch,
    out: &mut Vec<(usize, Vec3, f32)>,
) {
    let tau = f64::from(merge.tau);
    scratch.caps.clear();
    scratch.candidates.clear();
    for (k, s) in spheres.iter().enumerate() {
        if let Some(c) = seen_cap(p, n, s.center, s.radius) {
            let a = f64::from(c.alpha);
            scratch.caps.push((k, c.dir, a, cap_solid_angle(a), true));
        }
    }
    for i in 0..scratch.caps.len() {
        // Pairs (j, i), j < i: every pair once.
        scratch.add_candidates(i, i, tau);
    }
    while let Some(best) = scratch
        .candidates
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.2.total_cmp(&b.1.2))
        .map(|(k, _)| k)
    {
        let (i, j, _, shared) = scratch.candidates.swap_remove(best);
        let (i, j) = (i as usize, j as usize);
        let (si, di, _, oi, _) = scratch.caps[i];
        let (_, dj, _, oj, _) = scratch.caps[j];
        let union = (oi + oj - shared).min(TAU);
        let fallback = if oi >= oj { di } else { dj };
        let dir = (di * (oi - shared) as f32 + dj * (oj - shared) as f32).normalize_or(fallback);
        let alpha = (1.0 - union / TAU)
            .clamp(-1.0, 1.0)
            .acos()
            .min(std::f64::consts::FRAC_PI_2);
        scratch.caps[i] = (si, dir, alpha, cap_solid_angle(alpha), true);
        scratch.caps[j].4 = false;
        let (i32_, j32) = (i as u32, j as u32);
        scratch
            .candidates
            .retain(|c| c.0 != i32_ && c.1 != i32_ && c.0 != j32 && c.1 != j32);
        let alive = scratch.caps.len();
        scratch.add_candidates(i, alive, tau);
    }
    out.clear();
    out.extend(
        scratch
            .caps
            .iter()
            .filter(|c| c.4)
            .map(|&(k, d, a, _, _)| (k, d, a as f32)),
    );
}

/// Per-lane caps of a block of receivers after merging, sphere-major
/// (`[s · lanes + lane]`): the SIMD frame kernel reads them instead of culling and
/// shrinking the spheres itself. `sin_a = 0` marks a cap the lane does not sum.
#[derive(Clone, Debug, Default)]
pub struct BlockCaps {
    /// Axis x per sphere and lane.
    pub dx: Vec<f32>,
    /// Axis y.
    pub dy: Vec<f32>,
    /// Axis z.
    pub dz: Vec<f32>,
    /// `sin α` of the cap (0: not summed).
    pub sin_a: Vec<f32>,
    merged: Vec<(usize, Vec3, f32)>,
}

/// Fills `out` with the merged caps of up to `lanes` receivers against `spheres`.
pub fn block_caps(
    merge: OverlapMerge,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    lanes: usize,
    scratch: &mut Scratch,
    out: &mut BlockCaps,
) {
    assert!(positions.len() <= lanes && normals.len() == positions.len());
    let len = spheres.len() * lanes;
    for v in [&mut out.dx, &mut out.dy, &mut out.dz, &mut out.sin_a] {
        v.clear();
        v.resize(len, 0.0);
    }
    let mut merged = std::mem::take(&mut out.merged);
    for (lane, (&p, &n)) in positions.iter().zip(normals).enumerate() {
        merged_caps_into(p, n, spheres, merge, scratch, &mut merged);
        for &(k, d, a) in &merged {
            let at = k * lanes + lane;
            out.dx[at] = d.x;
            out.dy[at] = d.y;
            out.dz[at] = d.z;
            out.sin_a[at] = a.sin();
        }
    }
    out.merged = merged;
}

/// The scalar reference of the merged log sum: `F = Σ f` over [`merged_caps`] (`n²`
/// coefficients into `f`, overwritten). The SIMD frame kernel is tested against it.
pub fn accumulate_log_merged(
    shexp: &Shexp,
    p: Vec3,
    n: Vec3,
    spheres: &[Sphere],
    merge: OverlapMerge,
    f: &mut [f32],
) {
    let nc = n_coeffs(shexp.n_bands());
    f[..nc].fill(0.0);
    for (_, dir, alpha) in merged_caps(p, n, spheres, merge) {
        shexp
            .log_table
            .accumulate(dir.to_array(), alpha, None, &mut f[..nc]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shared solid angle by a polar-grid quadrature over cap `a` (axis +Z).
    fn shared_by_quadrature(a: f64, b: f64, d: f64) -> f64 {
        let axis_b = [d.sin(), 0.0, d.cos()];
        let (nt, np) = (600, 1200);
        let cb = b.cos();
        let mut sum = 0.0;
        for i in 0..nt {
            let z = 1.0 - (1.0 - a.cos()) * (i as f64 + 0.5) / nt as f64;
            let s = (1.0 - z * z).max(0.0).sqrt();
            for j in 0..np {
                let phi = TAU * (j as f64 + 0.5) / np as f64;
                let w = [s * phi.cos(), s * phi.sin(), z];
                if w[0] * axis_b[0] + w[2] * axis_b[2] >= cb {
                    sum += 1.0;
                }
            }
        }
        sum * cap_solid_angle(a) / (nt * np) as f64
    }

    /// The quadrature resolves the lens boundary to about one grid cell.
    const TOL_QUADRATURE_REL: f64 = 5e-3;

    #[test]
    fn closed_form_lens_matches_quadrature() {
        let cases: [(f64, f64, f64); 6] = [
            (20.0, 20.0, 10.0),
            (30.0, 10.0, 25.0),
            (45.0, 40.0, 60.0),
            (80.0, 85.0, 100.0),
            (60.0, 15.0, 50.0),
            (89.0, 5.0, 90.0),
        ];
        for (a, b, d) in cases {
            let (a, b, d) = (a.to_radians(), b.to_radians(), d.to_radians());
            let got = cap_intersection_solid_angle(a, b, d);
            let want = shared_by_quadrature(a, b, d);
            assert!(
                (got - want).abs() <= TOL_QUADRATURE_REL * cap_solid_angle(a.min(b)),
                "a {a} b {b} d {d}: closed form {got}, quadrature {want}"
            );
            // Symmetric in the two caps.
            assert!((got - cap_intersection_solid_angle(b, a, d)).abs() < 1e-12);
        }
        // Disjoint and nested.
        assert_eq!(cap_intersection_solid_angle(0.2, 0.3, 0.6), 0.0);
        let nested = cap_intersection_solid_angle(0.2, 0.6, 0.1);
        assert!((nested - cap_solid_angle(0.2)).abs() < 1e-12);
    }

    #[test]
    fn coincident_and_nested_caps_merge_exactly() {
        let s = Sphere {
            center: Vec3::new(0.0, 2.0, 0.0),
            radius: 0.5,
        };
        for k in [1usize, 2, 4, 8] {
            let caps = merged_caps(Vec3::ZERO, Vec3::Y, &vec![s; k], OverlapMerge::default());
            assert_eq!(caps.len(), 1, "{k} copies");
            let want = seen_cap(Vec3::ZERO, Vec3::Y, s.center, s.radius).unwrap();
            assert!((caps[0].2 - want.alpha).abs() < 1e-5);
            assert!(caps[0].1.distance(want.dir) < 1e-5);
        }
        // A small sphere behind a large one, on the same axis: the outer cap remains.
        let behind = Sphere {
            center: Vec3::new(0.0, 6.0, 0.0),
            radius: 0.5,
        };
        let caps = merged_caps(Vec3::ZERO, Vec3::Y, &[s, behind], OverlapMerge::default());
        assert_eq!(caps.len(), 1);
        let outer = seen_cap(Vec3::ZERO, Vec3::Y, s.center, s.radius).unwrap();
        assert!((caps[0].2 - outer.alpha).abs() < 1e-5);
        // Disjoint caps stay apart.
        let apart = Sphere {
            center: Vec3::new(2.0, 2.0, 0.0),
            radius: 0.5,
        };
        assert_eq!(
            merged_caps(Vec3::ZERO, Vec3::Y, &[s, apart], OverlapMerge::default()).len(),
            2
        );
    }
}
