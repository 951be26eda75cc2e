//! The pinhole look-at camera shared by the rasterizer and the path tracer, so that both
//! put a world point on exactly the same pixel.

use glam::{Vec2, Vec3};
use prt_scene::Camera;

/// A [`Camera`] bound to an image size: view frame and projection.
///
/// Frame: `forward = normalize(target − eye)`, `right = normalize(forward × up)`,
/// `up' = right × forward`. Image `x` grows to the right and `y` downwards; pixel `(i, j)`
/// covers `[i, i+1) × [j, j+1)` and its centre is `(i + 0.5, j + 0.5)`. `vfov_deg` is the
/// full vertical angle (Mitsuba's `fov_axis = "y"`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraRig {
    /// Eye position.
    pub eye: Vec3,
    /// Unit view direction.
    pub forward: Vec3,
    /// Unit right vector.
    pub right: Vec3,
    /// Unit up vector, orthogonal to `forward` and `right`.
    pub up: Vec3,
    /// `tan(vfov / 2)`.
    pub tan_half_y: f32,
    /// `tan_half_y × width / height`.
    pub tan_half_x: f32,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

impl CameraRig {
    /// The rig of `camera` for a `width × height` image. Precondition: `eye ≠ target`, `up`
    /// not parallel to the view direction.
    pub fn new(camera: &Camera, width: u32, height: u32) -> Self {
        let forward = (camera.target - camera.eye).normalize();
        let mut right = forward.cross(camera.up);
        if right.length_squared() < 1e-12 {
            right = forward.any_orthonormal_vector();
        }
        let right = right.normalize();
        let up = right.cross(forward);
        let tan_half_y = (0.5 * camera.vfov_deg.to_radians()).tan();
        CameraRig {
            eye: camera.eye,
            forward,
            right,
            up,
            tan_half_y,
            tan_half_x: tan_half_y * width as f32 / height as f32,
            width,
            height,
        }
    }

    /// Unit direction of the ray through continuous image position `p` (pixels).
    #[inline]
    pub fn ray_dir(&self, p: Vec2) -> Vec3 {
        let x = (2.0 * p.x / self.width as f32 - 1.0) * self.tan_half_x;
        let y = (1.0 - 2.0 * p.y / self.height as f32) * self.tan_half_y;
        (self.forward + x * self.right + y * self.up).normalize()
    }

    /// View-space coordinates `(x right, y up, z forward)` of a world point.
    #[inline]
    pub fn to_view(&self, p: Vec3) -> Vec3 {
        let d = p - self.eye;
        Vec3::new(d.dot(self.right), d.dot(self.up), d.dot(self.forward))
    }

    /// Continuous image position of a view-space point with `z > 0` (inverse of [`CameraRig::ray_dir`]).
    #[inline]
    pub fn view_to_image(&self, v: Vec3) -> Vec2 {
        let x = v.x / (v.z * self.tan_half_x);
        let y = v.y / (v.z * self.tan_half_y);
        Vec2::new(
            0.5 * (x + 1.0) * self.width as f32,
            0.5 * (1.0 - y) * self.height as f32,
        )
    }
}

/// A camera that frames the bounding box `(lo, hi)`: it looks at the box centre from the
/// direction `normalize(0, 0.25, 1)` (front, slightly above), far enough that the box's
/// bounding sphere fits the smaller field of view with 5 % margin.
pub fn frame_bounds(bounds: (Vec3, Vec3), vfov_deg: f32, aspect: f32) -> Camera {
    frame_bounds_from(bounds, vfov_deg, aspect, Vec3::new(0.0, 0.25, 1.0))
}

/// [`frame_bounds`] seen from the direction `from` (towards the eye from the box centre,
/// normalised here; +Z when zero), e.g. `(0, 0.75, 1)` for a view from above.
pub fn frame_bounds_from(bounds: (Vec3, Vec3), vfov_deg: f32, aspect: f32, from: Vec3) -> Camera {
    let (lo, hi) = bounds;
    let centre = 0.5 * (lo + hi);
    let radius = (0.5 * (hi - lo).length()).max(1e-6);
    let half_y = 0.5 * vfov_deg.to_radians();
    let half_x = (half_y.tan() * aspect).atan();
    let half = half_y.min(half_x);
    let distance = 1.05 * radius / half.sin();
    let dir = from.normalize_or(Vec3::Z);
    Camera {
        eye: centre + dir * distance,
        target: centre,
        up: Vec3::Y,
        vfov_deg,
    }
}
