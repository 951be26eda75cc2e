//! Receiver-side treatment of one blocker sphere: culling against the receiver's
//! tangent plane and the shrink of spheres that straddle it (`shexp.md` step 6).
//!
//! With receiver `p`, unit normal `N`, sphere `(c, r)` and `h = (c − p)·N`:
//!
//! - `h + r ≤ 0`: the sphere lies below the tangent plane, where the cosine kernel is
//!   zero: it is dropped.
//! - `−r < h < r`: it straddles the plane and is replaced by the sphere whose diameter
//!   spans from the plane point `q₁ = c − hN` to the top point `q₀ = c + rN`:
//!   centre `c + (r − h)/2 · N`, radius `(r + h)/2`. The radius goes to 0 as `h → −r`
//!   and to `r` as `h → r`, so the shrink is continuous in `h`.
//! - **Fade** (receivers near or inside the sphere): shexp-demo and danini fade the
//!   radius by `min(1, (|p − q₁| − ρ)/ρ)` with `ρ = √(r² − h²)` (the radius of the
//!   sphere's circle on the plane) when `h ≤ 0`, which also drops spheres that contain
//!   the receiver with their centre below the plane. Applied only for `h ≤ 0` this
//!   jumps at `h = 0`; here the fade is blended out linearly over
//!   `0 ≤ h ≤ FADE_BLEND · r` instead, which makes the effective sphere a continuous
//!   function of `p`, `N` and the sphere (a test sweeps receivers to check it).
//!   A receiver inside a sphere whose centre is above its plane (`h > FADE_BLEND·r`)
//!   sees the shrunk sphere, which touches the plane at `q₁`, under a cap that grows to
//!   π/2 as the receiver approaches `q₁` (a receiver inside a sphere always has `h < r`,
//!   so the sphere is always shrunk for it).
//! - Zero or negative radii and non-finite input are dropped.
//!
//! # Distance culling ([`DistanceCull`])
//!
//! Optionally, a blocker whose cap can hide only a negligible part of the receiver's
//! cosine-weighted hemisphere is skipped. Removing one blocker changes the binary
//! visibility only inside its cap `C` (half-angle `α`, axis at polar angle `θ` from `N`),
//! so the diffuse exit radiance (albedo 1) changes by at most
//!
//! `ΔR ≤ (1/π) ∫_C L(ω) max(ω·N, 0) dω ≤ L_max · w`,  `w = min(sin²α, 2(1 − cos α) · c⁺)`,
//!
//! where `c⁺ = max(0, cos(max(θ − α, 0)))` is the largest cosine over the cap: the first
//! term is the projected solid angle of a cap at the zenith, π sin²α, the most any cap of
//! half-angle α can have; the second is the solid angle 2π(1 − cos α) times the largest
//! cosine on it (small for caps near the horizon). [`cap_weight`] computes `w`. A
//! blocker is dropped when `w < min_weight`, so the error of one receiver is at most
//! `L_max · Σ_dropped w_i < L_max · (dropped count) · min_weight` — a bound on the true
//! (binary) visibility; the SH shading inherits it up to truncation and exponentiation
//! error, and the tests and `prt bench shexp` measure the real change. HYB stayed inside
//! the bound on the bunny scene; OL, whose table fit is not linear in the summed log,
//! exceeded it there by 1.17–1.28× (2°: 1.32e-2 against 1.13e-2; 5°: 0.133 against 0.104). `w` is evaluated on the *unshrunk*
//! sphere, whose cap contains the shrunk and faded one ([`effective_sphere`] keeps the
//! sphere inside the original), so the test is conservative. With
//! `min_weight = sin²(α₀)` ([`DistanceCull::from_angle`]) a blocker at the zenith is
//! dropped when its cap is narrower than α₀; towards the horizon wider caps are dropped.
//!
//! The bound is for diffuse receivers (the cosine kernel). For glossy receivers the lobe
//! replaces the cosine: the same `w` bounds the lobe-weighted change only up to the lobe's
//! peak `(s+1)/2` over the cosine's `1/π` and is not enforced.

use glam::Vec3;
use prt_geom::Sphere;
use wide::{CmpGe, CmpGt, CmpLe, f32x8};

/// Distance culling: skip blockers whose cap bound [`cap_weight`] is below `min_weight`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DistanceCull {
    /// Threshold on `w` (the fraction of the cosine-weighted hemisphere the cap can cover).
    pub min_weight: f32,
}

impl DistanceCull {
    /// Drops a blocker at the zenith whose cap half-angle is below `alpha0_deg` degrees
    /// (`min_weight = sin²α₀`), and wider caps the nearer they are to the horizon.
    pub fn from_angle(alpha0_deg: f32) -> Self {
        let s = alpha0_deg.to_radians().sin();
        DistanceCull { min_weight: s * s }
    }

    /// The default: α₀ = 3° (`w < 2.7e-3` per dropped blocker).
    pub fn standard() -> Self {
        Self::from_angle(3.0)
    }
}

/// `w = min(sin²α, 2(1 − cos α) · c⁺)` for sphere `(c, r)` seen from `(p, n)`: an upper
/// bound on the fraction `(1/π) ∫_cap max(ω·N, 0) dω` of the receiver's cosine-weighted
/// hemisphere the sphere can hide (module docs). 1 when the receiver is inside the
/// sphere, 0 when the sphere lies below the tangent plane or is invalid.
pub fn cap_weight(p: Vec3, n: Vec3, c: Vec3, r: f32) -> f32 {
    if r.is_nan() || r <= 0.0 || !c.is_finite() {
        return 0.0;
    }
    let v = c - p;
    let h = v.dot(n);
    if h + r <= 0.0 {
        return 0.0;
    }
    let d2 = v.length_squared();
    if d2 <= r * r {
        return 1.0;
    }
    let sin2 = r * r / d2;
    let cos_a = (1.0 - sin2).max(0.0).sqrt();
    let cos_t = (h / d2.sqrt()).clamp(-1.0, 1.0);
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    let c_max = if cos_t >= cos_a {
        1.0
    } else {
        (cos_t * cos_a + sin_t * sin2.sqrt()).max(0.0)
    };
    sin2.min(2.0 * (1.0 - cos_a) * c_max)
}

/// `cap_weight` on 8 receivers at once (padding lanes repeat the last receiver).
#[inline(always)]
fn cap_weight_lanes(p: &[f32x8; 3], n: &[f32x8; 3], s: &Sphere) -> f32x8 {
    let zero = f32x8::splat(0.0);
    let one = f32x8::splat(1.0);
    let r = f32x8::splat(s.radius);
    let r2 = r * r;
    let v = [
        f32x8::splat(s.center.x) - p[0],
        f32x8::splat(s.center.y) - p[1],
        f32x8::splat(s.center.z) - p[2],
    ];
    let h = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
    let d2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    let inside = d2.cmp_le(r2);
    let below = (h + r).cmp_le(zero);
    let sin2 = (r2 / d2).min(one);
    let cos_a = (one - sin2).max(zero).sqrt();
    let cos_t = (h / d2.sqrt()).max(-one).min(one);
    let sin_t = (one - cos_t * cos_t).max(zero).sqrt();
    let c_max = cos_t
        .cmp_ge(cos_a)
        .blend(one, (cos_t * cos_a + sin_t * sin2.sqrt()).max(zero));
    let w = sin2.min(f32x8::splat(2.0) * (one - cos_a) * c_max);
    below.blend(zero, inside.blend(one, w))
}

/// The spheres a block of receivers (any count; the kernels use 8 or 16) must process under `cull`: all of `spheres`
/// without culling (no copy), else those some receiver of the block sees with
/// [`cap_weight`] `≥ min_weight`, compacted into `kept`. The per-block pre-pass of
/// [`crate::frame`]: a sphere dropped for the block is below the threshold for every
/// receiver in it, so the per-receiver bound holds.
pub fn block_spheres<'a>(
    cull: Option<&DistanceCull>,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &'a [Sphere],
    kept: &'a mut Vec<Sphere>,
) -> &'a [Sphere] {
    let Some(cull) = cull else {
        return spheres;
    };
    if positions.is_empty() {
        return spheres;
    }
    let lanes = |v: &[Vec3]| -> [f32x8; 3] {
        let at = |i: usize| v[i.min(v.len() - 1)];
        [0, 1, 2].map(|c| f32x8::from(std::array::from_fn::<f32, 8, _>(|i| at(i)[c])))
    };
    // Receivers in groups of 8 lanes (a block of 16 is two groups), on the stack.
    assert!(
        positions.len() <= 8 * MAX_GROUPS && normals.len() == positions.len(),
        "a block of at most {} receivers with one normal each",
        8 * MAX_GROUPS
    );
    let zero = [f32x8::splat(0.0); 3];
    let mut all = [(zero, zero); MAX_GROUPS];
    let mut n_groups = 0;
    for (p, n) in positions.chunks(8).zip(normals.chunks(8)) {
        all[n_groups] = (lanes(p), lanes(n));
        n_groups += 1;
    }
    let groups = &all[..n_groups];
    let threshold = f32x8::splat(cull.min_weight);
    kept.clear();
    kept.extend(spheres.iter().filter(|s| {
        !(s.radius.is_nan() || s.radius <= 0.0 || !s.center.is_finite())
            && groups.iter().any(|(p, n)| {
                // Fast reject without roots: w ≤ sin²α = r²/d², and below the plane w = 0.
                let r = f32x8::splat(s.radius);
                let v = [
                    f32x8::splat(s.center.x) - p[0],
                    f32x8::splat(s.center.y) - p[1],
                    f32x8::splat(s.center.z) - p[2],
                ];
                let d2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
                let h = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
                let maybe = (r * r).cmp_ge(threshold * d2) & (h + r).cmp_gt(f32x8::splat(0.0));
                maybe.any() && cap_weight_lanes(p, n, s).cmp_ge(threshold).any()
            })
    }));
    kept
}

/// Receiver groups of 8 in one [`block_spheres`] call (blocks of up to 32 receivers).
const MAX_GROUPS: usize = 4;

/// Statistics of distance culling over receivers: the mean number of spheres a receiver's
/// 8-block processes (what the kernel does), the mean a receiver keeps alone, the mean
/// number it would process without culling (those above its tangent plane), and the
/// largest bound `Σ_dropped w` of any receiver (times `L_max`: its worst radiance change).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CullStats {
    /// Mean spheres per receiver after the block pre-pass.
    pub per_receiver_block: f64,
    /// Mean spheres per receiver if each receiver culled alone.
    pub per_receiver_alone: f64,
    /// Mean spheres per receiver above the tangent plane (no distance culling).
    pub per_receiver_uncull: f64,
    /// Largest `Σ_dropped w` over receivers.
    pub max_dropped_weight: f64,
}

/// [`CullStats`] for a frame (single-threaded; a report, not the hot path).
pub fn cull_stats(
    cull: &DistanceCull,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
) -> CullStats {
    let mut st = CullStats::default();
    let mut kept = Vec::new();
    for (p, n) in positions.chunks(8).zip(normals.chunks(8)) {
        let k = block_spheres(Some(cull), p, n, spheres, &mut kept).len();
        st.per_receiver_block += (k * p.len()) as f64;
        for (&pi, &ni) in p.iter().zip(n) {
            let mut dropped = 0.0f64;
            for s in spheres {
                let w = cap_weight(pi, ni, s.center, s.radius);
                if w > 0.0 {
                    st.per_receiver_uncull += 1.0;
                }
                if w >= cull.min_weight {
                    st.per_receiver_alone += 1.0;
                } else {
                    dropped += w as f64;
                }
            }
            st.max_dropped_weight = st.max_dropped_weight.max(dropped);
        }
    }
    let m = positions.len().max(1) as f64;
    st.per_receiver_block /= m;
    st.per_receiver_alone /= m;
    st.per_receiver_uncull /= m;
    st
}

/// Width of the band `0 ≤ h ≤ FADE_BLEND · r` over which the fade is blended out.
pub const FADE_BLEND: f32 = 0.25;

/// How a receiver sees one blocker after culling: unit direction to the (possibly
/// shrunk) sphere's centre and the cap half-angle, in radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeenCap {
    /// Unit direction from the receiver to the effective sphere's centre.
    pub dir: Vec3,
    /// Half-angle `asin(min(r/d, 1))` of the cap it subtends.
    pub alpha: f32,
}

/// The effective sphere `(centre, radius)` that receiver `(p, n)` sees in place of
/// `(c, r)`, or `None` if it is culled. `n` must be unit length.
#[inline]
pub fn effective_sphere(p: Vec3, n: Vec3, c: Vec3, r: f32) -> Option<(Vec3, f32)> {
    if r.is_nan() || r <= 0.0 || !c.is_finite() {
        return None;
    }
    let h = (c - p).dot(n);
    if h + r <= 0.0 {
        return None;
    }
    if h >= r {
        return Some((c, r));
    }
    // Straddling: shrink to the part above the plane.
    let center = c + (0.5 * (r - h)) * n;
    let mut radius = 0.5 * (r + h);
    if h < FADE_BLEND * r {
        let q1 = c - h * n;
        let rho = (r * r - h * h).max(0.0).sqrt();
        let dist = (p - q1).length();
        let fade_dist = if rho > 0.0 {
            ((dist - rho) / rho).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let blend = (h / (FADE_BLEND * r)).clamp(0.0, 1.0);
        radius *= fade_dist + (1.0 - fade_dist) * blend;
    }
    if radius > 0.0 {
        Some((center, radius))
    } else {
        None
    }
}

/// The cap the receiver sees, after [`effective_sphere`]; `None` if culled.
#[inline]
pub fn seen_cap(p: Vec3, n: Vec3, c: Vec3, r: f32) -> Option<SeenCap> {
    let (center, radius) = effective_sphere(p, n, c, r)?;
    let v = center - p;
    let d = v.length();
    if d.is_nan() || d <= 0.0 {
        // The receiver sits on the effective centre: treat the cap as the hemisphere about N.
        return Some(SeenCap {
            dir: n,
            alpha: std::f32::consts::FRAC_PI_2,
        });
    }
    let alpha = (radius / d).min(1.0).asin();
    Some(SeenCap { dir: v / d, alpha })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `(1/π) ∫_cap max(ω·N, 0) dω` by quadrature over the cap (polar grid about its axis).
    fn projected_cap_fraction(axis: Vec3, alpha: f32) -> f64 {
        let (t, b) = axis.any_orthonormal_pair();
        let (nt, np) = (400, 400);
        let mut sum = 0.0f64;
        let ca = (alpha as f64).cos();
        for i in 0..nt {
            // Uniform in cos θ' over [cos α, 1].
            let z = 1.0 - (1.0 - ca) * (i as f64 + 0.5) / nt as f64;
            let s = (1.0 - z * z).max(0.0).sqrt();
            for j in 0..np {
                let phi = std::f64::consts::TAU * (j as f64 + 0.5) / np as f64;
                let w = axis.as_dvec3() * z
                    + t.as_dvec3() * (s * phi.cos())
                    + b.as_dvec3() * (s * phi.sin());
                sum += w.y.max(0.0);
            }
        }
        sum * std::f64::consts::TAU * (1.0 - ca) / (nt * np) as f64 / std::f64::consts::PI
    }

    #[test]
    fn cap_weight_bounds_the_projected_solid_angle() {
        // Receiver at the origin, N = +Y; spheres at every elevation and several sizes.
        for &(elev_deg, dist, r) in &[
            (90.0f32, 3.0f32, 0.3f32),
            (60.0, 2.0, 0.5),
            (30.0, 4.0, 1.0),
            (10.0, 2.0, 0.3),
            (5.0, 1.5, 0.6),
            (-3.0, 3.0, 0.5),
            (45.0, 1.2, 1.0),
        ] {
            let e = elev_deg.to_radians();
            let c = Vec3::new(e.cos(), e.sin(), 0.0) * dist;
            let w = cap_weight(Vec3::ZERO, N, c, r);
            let alpha = (r / dist).asin();
            let exact = projected_cap_fraction(c.normalize(), alpha);
            assert!(
                w as f64 >= exact * (1.0 - 1e-3),
                "w = {w} below the projected fraction {exact} at elevation {elev_deg}°"
            );
            // And not wildly loose: within a factor 2.5 for caps above the horizon.
            if elev_deg > 20.0 {
                assert!(
                    (w as f64) < 2.5 * exact,
                    "w = {w} vs {exact} at {elev_deg}°"
                );
            }
        }
        assert_eq!(
            cap_weight(Vec3::ZERO, N, Vec3::new(0.0, 0.5, 0.0), 1.0),
            1.0
        );
        assert_eq!(
            cap_weight(Vec3::ZERO, N, Vec3::new(0.0, -2.0, 0.0), 1.0),
            0.0
        );
    }

    #[test]
    fn block_prepass_keeps_what_any_lane_needs_and_agrees_with_scalar() {
        let mut rng = prt_geom::Rng::new(7);
        let spheres: Vec<Sphere> = (0..200)
            .map(|_| Sphere {
                center: Vec3::new(
                    rng.uniform_f32() * 8.0 - 4.0,
                    rng.uniform_f32() * 2.0 - 0.5,
                    rng.uniform_f32() * 8.0 - 4.0,
                ),
                radius: 0.02 + 0.3 * rng.uniform_f32(),
            })
            .collect();
        let cull = DistanceCull::from_angle(4.0);
        let mut kept = Vec::new();
        for k in [1usize, 5, 8] {
            let p: Vec<Vec3> = (0..k)
                .map(|i| Vec3::new(i as f32 * 0.1, 0.0, 0.0))
                .collect();
            let n = vec![Vec3::new(0.2, 1.0, 0.0).normalize(); k];
            let out = block_spheres(Some(&cull), &p, &n, &spheres, &mut kept).to_vec();
            for s in &spheres {
                let any = p.iter().zip(&n).any(|(&pi, &ni)| {
                    cap_weight(pi, ni, s.center, s.radius) >= cull.min_weight * 1.0001
                });
                let none = p.iter().zip(&n).all(|(&pi, &ni)| {
                    cap_weight(pi, ni, s.center, s.radius) < cull.min_weight * 0.9999
                });
                let kept_it = out.contains(s);
                assert!(!any || kept_it, "dropped a sphere a lane needs: {s:?}");
                assert!(!none || !kept_it, "kept a sphere no lane needs: {s:?}");
            }
        }
        assert_eq!(
            block_spheres(None, &[Vec3::ZERO], &[N], &spheres, &mut kept).len(),
            200
        );
    }

    const N: Vec3 = Vec3::Y;

    #[test]
    fn sphere_below_the_plane_is_culled() {
        assert_eq!(
            effective_sphere(Vec3::ZERO, N, Vec3::new(0.0, -2.0, 0.0), 1.0),
            None
        );
        assert_eq!(
            effective_sphere(Vec3::ZERO, N, Vec3::new(3.0, -1.0, 0.0), 1.0),
            None,
            "touching from below"
        );
    }

    #[test]
    fn sphere_above_the_plane_is_unchanged() {
        let c = Vec3::new(1.0, 2.0, 0.5);
        assert_eq!(effective_sphere(Vec3::ZERO, N, c, 1.0), Some((c, 1.0)));
    }

    #[test]
    fn zero_negative_and_nan_radius_are_dropped() {
        let c = Vec3::new(0.0, 2.0, 0.0);
        assert_eq!(effective_sphere(Vec3::ZERO, N, c, 0.0), None);
        assert_eq!(effective_sphere(Vec3::ZERO, N, c, -1.0), None);
        assert_eq!(effective_sphere(Vec3::ZERO, N, c, f32::NAN), None);
        assert_eq!(
            effective_sphere(Vec3::ZERO, N, Vec3::splat(f32::NAN), 1.0),
            None
        );
    }

    #[test]
    fn receiver_inside_a_sphere_centred_below_is_culled() {
        // d < r and h ≤ 0: the fade is 0.
        assert_eq!(
            effective_sphere(Vec3::ZERO, N, Vec3::new(0.1, -0.3, 0.0), 1.0),
            None
        );
    }

    #[test]
    fn receiver_inside_a_sphere_centred_above_sees_the_shrunk_sphere() {
        // At the touching point q₁ the cap is the hemisphere.
        let cap = seen_cap(Vec3::ZERO, N, Vec3::new(0.0, 0.9, 0.0), 1.0).unwrap();
        assert!((cap.alpha - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        // Off q₁: shrunk centre (0, 0.95, 0), radius 0.95, seen from (0.3, 0, 0).
        let p = Vec3::new(0.3, 0.0, 0.0);
        let cap = seen_cap(p, N, Vec3::new(0.0, 0.9, 0.0), 1.0).unwrap();
        let expect = (0.95f32 / (0.3f32 * 0.3 + 0.95 * 0.95).sqrt()).asin();
        assert!(
            (cap.alpha - expect).abs() < 1e-5,
            "{} vs {expect}",
            cap.alpha
        );
        assert!((cap.dir - (Vec3::new(0.0, 0.95, 0.0) - p).normalize()).length() < 1e-5);
    }

    #[test]
    fn straddling_sphere_is_shrunk_to_the_part_above_the_plane() {
        // Far from the receiver (no fade): h = 0.5, r = 1 ⇒ radius 0.75, top point kept.
        let c = Vec3::new(10.0, 0.5, 0.0);
        let (center, radius) = effective_sphere(Vec3::ZERO, N, c, 1.0).unwrap();
        assert!((radius - 0.75).abs() < 1e-6);
        assert!(
            ((center.y + radius) - (c.y + 1.0)).abs() < 1e-6,
            "same top point"
        );
        assert!(
            ((center.y - radius) - 0.0).abs() < 1e-6,
            "touches the plane"
        );
    }

    #[test]
    fn effective_sphere_is_continuous_in_the_normal_and_the_radius() {
        // Tilt the normal through the straddling regime, and grow the radius through
        // h + r = 0, with the receiver outside the sphere.
        let (p, c) = (Vec3::ZERO, Vec3::new(1.2, 0.3, 0.0));
        let mut prev = effective_sphere(p, N, c, 1.0);
        for i in 1..20_000 {
            let a = i as f32 * 1e-4 * std::f32::consts::PI;
            let n = Vec3::new(a.sin(), a.cos(), 0.0);
            let cur = effective_sphere(p, n, c, 1.0);
            let r_of = |e: Option<(Vec3, f32)>| e.map_or(0.0, |x| x.1);
            assert!(
                (r_of(prev) - r_of(cur)).abs() < 5e-3,
                "jump at normal angle {a}"
            );
            prev = cur;
        }
        let c = Vec3::new(2.0, -0.5, 0.0);
        let mut prev = 0.0;
        for i in 0..20_000 {
            let r = i as f32 * 1e-4;
            let cur = effective_sphere(p, N, c, r).map_or(0.0, |x| x.1);
            assert!((cur - prev).abs() < 5e-3, "jump at radius {r}");
            prev = cur;
        }
    }

    #[test]
    fn r_over_d_near_one_clamps_the_asin() {
        let cap = seen_cap(Vec3::ZERO, N, Vec3::new(0.0, 1.0 + 1e-7, 0.0), 1.0).unwrap();
        assert!(cap.alpha.is_finite() && cap.alpha <= std::f32::consts::FRAC_PI_2);
    }

    #[test]
    fn effective_sphere_is_continuous_along_receiver_sweeps() {
        // Move the receiver along lines through every regime (below, straddling with and
        // without fade, inside) and check the effective sphere never jumps.
        let c = Vec3::new(0.0, 0.0, 0.0);
        let r = 1.0;
        let step = 1e-4;
        for (origin, dir) in [
            (Vec3::new(-3.0, 0.2, 0.0), Vec3::X),
            (Vec3::new(-3.0, -0.2, 0.1), Vec3::X),
            (Vec3::new(0.3, -3.0, 0.0), Vec3::Y),
            (
                Vec3::new(-2.0, -2.0, 0.3),
                Vec3::new(1.0, 1.0, 0.0).normalize(),
            ),
        ] {
            let mut prev: Option<(Vec3, f32)> = effective_sphere(origin, N, c, r);
            for i in 1..60_000 {
                let p = origin + dir * (i as f32 * step);
                let cur = effective_sphere(p, N, c, r);
                match (prev, cur) {
                    (Some(a), Some(b)) => {
                        // Lipschitz bound: a 1e-4 step moves the radius and centre by at
                        // most a few 1e-4 (the fade's slope is 1/ρ with ρ ≥ ~0.2 here).
                        assert!(
                            (a.1 - b.1).abs() < 5e-3,
                            "radius jump at {p:?}: {} -> {}",
                            a.1,
                            b.1
                        );
                        assert!((a.0 - b.0).length() < 5e-3, "centre jump at {p:?}");
                    }
                    // Appearing or vanishing must happen at (near) zero radius.
                    (Some((_, rr)), None) | (None, Some((_, rr))) => {
                        assert!(rr < 5e-3, "sphere pops at {p:?} with radius {rr}")
                    }
                    (None, None) => {}
                }
                prev = cur;
            }
        }
    }
}
