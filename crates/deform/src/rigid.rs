//! Rigid (affine) motion of meshes, point sets and sphere sets (keyframed tracks are
//! [`prt_scene::RigidTrack`]).

use glam::{Affine3A, Mat3, Mat3A, Vec3, Vec3A};
use rayon::prelude::*;

use crate::PosedMesh;

/// Points per rayon task for per-vertex work: large enough that scheduling is negligible.
pub(crate) const CHUNK: usize = 2048;

/// The cofactor matrix `cof(M) = det(M) · M⁻ᵀ` of a 3×3 matrix with columns `a, b, c`:
/// its columns are `b × c`, `c × a`, `a × b`. Normals transform by `M⁻ᵀ`; the cofactor
/// matrix gives the same direction (up to the sign of `det M`) without a division, so it
/// stays finite for singular `M`.
#[inline]
pub(crate) fn cofactor(m: Mat3A) -> Mat3A {
    Mat3A::from_cols(
        m.y_axis.cross(m.z_axis),
        m.z_axis.cross(m.x_axis),
        m.x_axis.cross(m.y_axis),
    )
}

/// Transforms a normal by the inverse transpose of `m`, renormalised. Where `m` is singular
/// the result is the normalised cofactor image, or `n` itself if that vanishes too.
#[inline]
pub(crate) fn transform_normal(m: Mat3A, n: Vec3A) -> Vec3A {
    let c = cofactor(m) * n;
    // Sign of det(M) = a · (b × c): a mirror flips the cofactor image.
    let det = m.x_axis.dot(m.y_axis.cross(m.z_axis));
    let c = if det < 0.0 { -c } else { c };
    c.try_normalize().unwrap_or(n)
}

/// `world_from_local · p` for every point.
pub fn transform_points(world_from_local: &Affine3A, points: &[Vec3]) -> Vec<Vec3> {
    points
        .par_iter()
        .with_min_len(CHUNK)
        .map(|&p| world_from_local.transform_point3(p))
        .collect()
}

/// Unit normals transformed by the inverse transpose of the linear part of
/// `world_from_local`, renormalised (correct under non-uniform scale and mirroring).
pub fn transform_normals(world_from_local: &Affine3A, normals: &[Vec3]) -> Vec<Vec3> {
    let m = world_from_local.matrix3;
    normals
        .par_iter()
        .with_min_len(CHUNK)
        .map(|&n| Vec3::from(transform_normal(m, n.into())))
        .collect()
}

/// The mesh's positions and normals moved by `world_from_local`.
pub fn transform_mesh(
    world_from_local: &Affine3A,
    positions: &[Vec3],
    normals: &[Vec3],
) -> PosedMesh {
    PosedMesh {
        positions: transform_points(world_from_local, positions),
        normals: transform_normals(world_from_local, normals),
    }
}

/// The largest singular value of `m`: the most any length is stretched by `m`.
///
/// A ball of radius `r` maps under an affine map with linear part `m` into an ellipsoid
/// contained in the ball of radius `max_stretch(m) · r` about the mapped centre, so this is
/// the conservative radius scale. For a similarity (rotation × uniform scale `s`) it is `s`.
/// Computed in `f64` from the eigenvalues of `mᵀm` by the closed-form trigonometric
/// solution for symmetric 3×3 matrices (Smith 1961, "Eigenvalues of a symmetric 3 × 3 matrix").
pub fn max_stretch(m: Mat3) -> f32 {
    let m = m.as_dmat3();
    let a = m.transpose() * m;
    let (a00, a11, a22) = (a.x_axis.x, a.y_axis.y, a.z_axis.z);
    let (a01, a02, a12) = (a.y_axis.x, a.z_axis.x, a.z_axis.y);
    let p1 = a01 * a01 + a02 * a02 + a12 * a12;
    let lambda_max = if p1 <= 1e-30 * (a00 * a00 + a11 * a11 + a22 * a22) {
        a00.max(a11).max(a22)
    } else {
        let q = (a00 + a11 + a22) / 3.0;
        let p2 = (a00 - q).powi(2) + (a11 - q).powi(2) + (a22 - q).powi(2) + 2.0 * p1;
        let p = (p2 / 6.0).sqrt();
        let b = (a - glam::DMat3::from_diagonal(glam::DVec3::splat(q))) * (1.0 / p);
        let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
        let phi = r.acos() / 3.0;
        q + 2.0 * p * phi.cos()
    };
    lambda_max.max(0.0).sqrt() as f32
}

/// Sphere centres moved by `world_from_local`, radii scaled by [`max_stretch`] of its linear
/// part (exactly the uniform scale for a similarity), so moved spheres still bound the
/// moved geometry they bounded.
pub fn transform_spheres(
    world_from_local: &Affine3A,
    centres: &[Vec3],
    radii: &[f32],
) -> (Vec<Vec3>, Vec<f32>) {
    debug_assert_eq!(centres.len(), radii.len());
    let s = max_stretch(world_from_local.matrix3.into());
    (
        transform_points(world_from_local, centres),
        radii.iter().map(|r| r * s).collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    /// Single-precision round-off of a few matrix products on unit-size values.
    const TOL: f32 = 1e-5;

    #[test]
    fn normals_follow_non_uniform_scale_and_mirror() {
        // Plane x + y = 0 with normal (1,1,0)/√2, scaled by 2 in x: the plane becomes
        // x/2 + y = 0, normal ∝ (1/2, 1, 0).
        let xf = Affine3A::from_scale(Vec3::new(2.0, 1.0, 1.0));
        let n = transform_normals(&xf, &[Vec3::new(1.0, 1.0, 0.0).normalize()])[0];
        assert!(
            (n - Vec3::new(0.5, 1.0, 0.0).normalize()).length() < TOL,
            "{n}"
        );
        // A mirror x → −x maps the normal (1,0,0) of the plane x = 0 to (−1,0,0).
        let xf = Affine3A::from_scale(Vec3::new(-1.0, 1.0, 1.0));
        let n = transform_normals(&xf, &[Vec3::X])[0];
        assert!((n + Vec3::X).length() < TOL, "{n}");
    }

    #[test]
    fn max_stretch_is_largest_singular_value() {
        let r = Mat3::from_quat(Quat::from_axis_angle(
            Vec3::new(1.0, 2.0, 3.0).normalize(),
            0.7,
        ));
        assert!((max_stretch(r * 2.5) - 2.5).abs() < TOL);
        let m = r * Mat3::from_diagonal(Vec3::new(0.5, 3.0, 1.5)) * r.transpose();
        assert!((max_stretch(m) - 3.0).abs() < 1e-4);
        assert!((max_stretch(Mat3::from_diagonal(Vec3::new(-4.0, 1.0, 0.0))) - 4.0).abs() < TOL);
        let (c, rad) = transform_spheres(
            &Affine3A::from_scale_rotation_translation(Vec3::splat(2.0), Quat::IDENTITY, Vec3::X),
            &[Vec3::Y],
            &[0.5],
        );
        assert!((c[0] - Vec3::new(1.0, 2.0, 0.0)).length() < TOL && (rad[0] - 1.0).abs() < TOL);
    }
}
