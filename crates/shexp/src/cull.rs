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

use glam::Vec3;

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
