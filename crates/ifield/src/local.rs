//! Local intersection fields of rigidly moving objects (the slides' "local/global IF").
//!
//! A [`LocalField`] is an ordinary field baked from one object's triangles in the object's
//! own frame. Under a rigid motion `T` (rotation and translation, no scale) a world ray
//! `x + t·ω` is the object-frame ray `T⁻¹x + t·R⁻¹ω` with the same `t` (a rigid map keeps
//! lengths), so the local field's answer merges with the global one by comparing `t`.
//! Moving an object costs nothing here: only `T` changes. Triangle ids are reported in the
//! numbering of the whole scene (`first_triangle + local id`).

use glam::{Affine3A, Vec3};
use prt_geom::Ray;

use crate::query::{FieldHit, IntersectionField, Refine};
use crate::store::{IFieldBake, StoreError};

/// Largest deviation of `RᵀR` from the identity (and of `det R` from 1) accepted as rigid:
/// f32 rotations composed a few times stay far below it, a 0.1 % scale does not.
const TOL_RIGID: f32 = 1e-4;

/// One object's field in its own frame and its current placement.
pub struct LocalField {
    field: IntersectionField,
    first_triangle: u32,
    /// Object-frame bounding box.
    lo: Vec3,
    hi: Vec3,
    to_world: Affine3A,
    to_object: Affine3A,
    /// Refinement of the queries.
    pub refine: Refine,
}

impl LocalField {
    /// Indexes the bake of the object `(positions, triangles)` (object frame) whose
    /// triangles are `first_triangle..` in the whole scene; placed at the identity.
    pub fn new(
        bake: &IFieldBake,
        positions: &[Vec3],
        triangles: &[[u32; 3]],
        first_triangle: u32,
    ) -> Result<LocalField, StoreError> {
        let field = IntersectionField::new(bake, positions, triangles)?;
        let lo = positions.iter().fold(Vec3::INFINITY, |a, &p| a.min(p));
        let hi = positions.iter().fold(Vec3::NEG_INFINITY, |a, &p| a.max(p));
        Ok(LocalField {
            field,
            first_triangle,
            lo,
            hi,
            to_world: Affine3A::IDENTITY,
            to_object: Affine3A::IDENTITY,
            refine: Refine::Cells,
        })
    }

    /// The object's triangles in the whole scene's numbering.
    pub fn triangles(&self) -> std::ops::Range<u32> {
        self.first_triangle..self.first_triangle + self.field.n_triangles() as u32
    }

    /// The current object-to-world map.
    pub fn transform(&self) -> Affine3A {
        self.to_world
    }

    /// Places the object by the rigid map `t` (object frame → world). Refuses a map with
    /// scale, shear, reflection or non-finite entries.
    pub fn set_transform(&mut self, t: Affine3A) -> Result<(), StoreError> {
        let m = t.matrix3;
        let dev = (m.transpose() * m - glam::Mat3A::IDENTITY)
            .to_cols_array()
            .iter()
            .fold(0f32, |a, x| a.max(x.abs()));
        if !(t.is_finite() && dev <= TOL_RIGID && (m.determinant() - 1.0).abs() <= TOL_RIGID) {
            return Err(StoreError::Inconsistent(format!(
                "a local field moves rigidly only (rotation and translation): got {t:?}"
            )));
        }
        self.to_world = t;
        self.to_object = t.inverse();
        Ok(())
    }

    /// World bounding box of the placed object (the object box's corners mapped).
    pub fn world_bounds(&self) -> (Vec3, Vec3) {
        box_under(self.lo, self.hi, self.to_world)
    }

    /// The object-frame ray of world ray `ray` (same `t`).
    #[inline]
    pub fn to_object_ray(&self, ray: &Ray) -> Ray {
        Ray::new(
            self.to_object.transform_point3(ray.origin),
            self.to_object.transform_vector3(ray.dir),
        )
    }

    /// The closest hit of the placed object at `0 < t ≤ t_max`, triangle in the scene's
    /// numbering.
    pub fn first_hit(&self, ray: &Ray, t_max: f32) -> Option<FieldHit> {
        self.field
            .first_hit(&self.to_object_ray(ray), t_max, self.refine)
            .map(|h| FieldHit {
                triangle: h.triangle + self.first_triangle,
                t: h.t,
            })
    }

    /// Whether the placed object blocks `ray` at `0 < t ≤ t_max`.
    pub fn occluded(&self, ray: &Ray, t_max: f32) -> bool {
        self.field
            .occluded_with(&self.to_object_ray(ray), t_max, self.refine)
    }
}

/// The box of the corners of `[lo, hi]` under `t`.
pub fn box_under(lo: Vec3, hi: Vec3, t: Affine3A) -> (Vec3, Vec3) {
    let mut a = Vec3::INFINITY;
    let mut b = Vec3::NEG_INFINITY;
    for c in 0..8 {
        let p = Vec3::new(
            if c & 1 == 0 { lo.x } else { hi.x },
            if c & 2 == 0 { lo.y } else { hi.y },
            if c & 4 == 0 { lo.z } else { hi.z },
        );
        let q = t.transform_point3(p);
        a = a.min(q);
        b = b.max(q);
    }
    (a, b)
}

/// The interval of `t` in `(0, t_max]` where `ray` is inside the box `[lo, hi]` (slab test),
/// or `None`.
#[inline]
pub fn ray_box(ray: &Ray, lo: Vec3, hi: Vec3, t_max: f32) -> Option<(f32, f32)> {
    let inv = ray.dir.recip();
    let a = (lo - ray.origin) * inv;
    let b = (hi - ray.origin) * inv;
    // NaN (0 · ∞ on a slab boundary) is treated as "inside" by max/min's NaN rules.
    let t0 = a.min(b).max_element().max(0.0);
    let t1 = a.max(b).min_element().min(t_max);
    (t0 <= t1).then_some((t0, t1))
}
