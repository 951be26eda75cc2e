//! Area lights: the emissive triangles of a mesh (glTF emissive materials, the Cornell box's
//! ceiling light), for next-event estimation in the path tracer.
//!
//! Every triangle whose material has a non-zero `emission` is a light of uniform radiance,
//! emitting from its front face only (the side of `(p₁−p₀) × (p₂−p₀)`, as Mitsuba's `area`
//! emitter). Sampling (pbrt-v4 §12.2 "Diffuse Area Lights" with a power light sampler): a
//! triangle is chosen with probability proportional to its power `luminance(L)·A`, then a
//! point uniformly on it; the density per unit area is `luminance(L) / Σ luminance(L)·A`
//! wherever `L ≠ 0`, and per steradian seen from `x` it is that times `r² / cos θ_l`.

use glam::{Vec2, Vec3};
use prt_geom::sampling::sample_uniform_triangle;
use prt_scene::{Material, TriangleMesh, luminance};

/// The emissive triangles of a mesh, with a power-proportional sampling table.
#[derive(Clone, Debug, Default)]
pub struct AreaLights {
    /// Light index per mesh triangle (`u32::MAX`: not a light); empty when there are none.
    light_of: Vec<u32>,
    /// Vertices of each light.
    verts: Vec<[Vec3; 3]>,
    /// Unit front normal of each light.
    normals: Vec<Vec3>,
    /// Area of each light.
    areas: Vec<f32>,
    /// Radiance of each light.
    radiance: Vec<Vec3>,
    /// Cumulative selection probabilities (`n + 1` entries, last is 1).
    cdf: Vec<f64>,
    /// `Σ luminance(L)·A` over the lights.
    total: f64,
}

/// A point sampled on an [`AreaLights`] seen from a shading point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AreaSample {
    /// Point on the light.
    pub point: Vec3,
    /// Unit direction from the shading point to `point`.
    pub dir: Vec3,
    /// Distance from the shading point to `point`.
    pub dist: f32,
    /// Radiance arriving along `dir` (zero when the point's back face is seen).
    pub radiance: Vec3,
    /// Density per steradian of `dir` (zero for a back face).
    pub pdf: f32,
}

impl AreaLights {
    /// No lights.
    pub fn none() -> Self {
        Self::default()
    }

    /// The emissive triangles of `mesh`, with `materials` indexed per triangle by
    /// `triangle_materials` (empty: every triangle uses `materials[0]`), as in
    /// [`crate::PathTracerInputs`].
    pub fn from_mesh(
        mesh: &TriangleMesh,
        materials: &[Material],
        triangle_materials: &[u32],
    ) -> Self {
        let emission: Vec<Vec3> = (0..mesh.triangles.len())
            .map(|t| {
                let m = triangle_materials.get(t).copied().unwrap_or(0) as usize;
                materials
                    .get(m.min(materials.len().saturating_sub(1)))
                    .map_or(Vec3::ZERO, |m| m.emission)
            })
            .collect();
        Self::from_triangles(&mesh.positions, &mesh.triangles, &emission)
    }

    /// Lights from per-triangle emitted radiance (triangles of zero emission or zero area are
    /// not lights).
    pub fn from_triangles(positions: &[Vec3], triangles: &[[u32; 3]], emission: &[Vec3]) -> Self {
        let mut s = Self::default();
        let mut light_of = vec![u32::MAX; triangles.len()];
        let mut acc = 0.0f64;
        let mut weights = Vec::new();
        for (t, tri) in triangles.iter().enumerate() {
            let le = emission
                .get(t)
                .copied()
                .unwrap_or(Vec3::ZERO)
                .max(Vec3::ZERO);
            let w_l = f64::from(luminance(le.to_array()));
            if w_l <= 0.0 {
                continue;
            }
            let v = tri.map(|i| positions[i as usize]);
            let c = (v[1] - v[0]).cross(v[2] - v[0]);
            let area = 0.5 * c.length();
            if area <= 0.0 || !area.is_finite() {
                continue;
            }
            light_of[t] = s.verts.len() as u32;
            s.verts.push(v);
            s.normals.push(c.normalize());
            s.areas.push(area);
            s.radiance.push(le);
            let w = w_l * f64::from(area);
            weights.push(w);
            acc += w;
        }
        if s.verts.is_empty() {
            return Self::default();
        }
        s.total = acc;
        s.cdf.push(0.0);
        let mut c = 0.0;
        for w in weights {
            c += w / acc;
            s.cdf.push(c);
        }
        *s.cdf.last_mut().expect("non-empty") = 1.0;
        s.light_of = light_of;
        s
    }

    /// Number of light triangles.
    pub fn len(&self) -> usize {
        self.verts.len()
    }

    /// Whether there is no light.
    pub fn is_empty(&self) -> bool {
        self.verts.is_empty()
    }

    /// Total emitted power `Σ π L A` (RGB, W for radiance in W/m²/sr).
    pub fn power(&self) -> Vec3 {
        self.radiance
            .iter()
            .zip(&self.areas)
            .map(|(&l, &a)| l * a * std::f32::consts::PI)
            .sum()
    }

    fn light(&self, triangle: u32) -> Option<usize> {
        let l = *self.light_of.get(triangle as usize)?;
        (l != u32::MAX).then_some(l as usize)
    }

    /// Radiance leaving mesh triangle `triangle` towards a ray of direction `ray_dir` that hit
    /// it (zero on the back face or for a non-emitter).
    pub fn emitted(&self, triangle: u32, ray_dir: Vec3) -> Vec3 {
        match self.light(triangle) {
            Some(l) if self.normals[l].dot(ray_dir) < 0.0 => self.radiance[l],
            _ => Vec3::ZERO,
        }
    }

    /// Density per steradian with which [`AreaLights::sample`] from `from` picks the point
    /// `point` of mesh triangle `triangle` (zero for a non-emitter or its back face).
    pub fn pdf(&self, triangle: u32, from: Vec3, point: Vec3) -> f32 {
        let Some(l) = self.light(triangle) else {
            return 0.0;
        };
        let d = point - from;
        let r2 = d.length_squared();
        let cos_l = -self.normals[l].dot(d) / r2.sqrt();
        if cos_l <= 0.0 || r2 <= 0.0 {
            return 0.0;
        }
        let p_area = f64::from(luminance(self.radiance[l].to_array())) / self.total;
        (p_area * f64::from(r2) / f64::from(cos_l)) as f32
    }

    /// Samples a light point seen from `from` with `u_light` (triangle choice) and `u`
    /// (point in the triangle). `None` when there are no lights or the point coincides with
    /// `from`.
    pub fn sample(&self, from: Vec3, u_light: f32, u: Vec2) -> Option<AreaSample> {
        if self.is_empty() {
            return None;
        }
        let x = f64::from(u_light);
        let l = (self.cdf.partition_point(|&c| c <= x).max(1) - 1).min(self.len() - 1);
        let b = sample_uniform_triangle(u);
        let v = self.verts[l];
        let point = v[0] * (1.0 - b.x - b.y) + v[1] * b.x + v[2] * b.y;
        let d = point - from;
        let dist = d.length();
        if dist <= 0.0 || !dist.is_finite() {
            return None;
        }
        let dir = d / dist;
        let cos_l = -self.normals[l].dot(dir);
        if cos_l <= 0.0 {
            return Some(AreaSample {
                point,
                dir,
                dist,
                radiance: Vec3::ZERO,
                pdf: 0.0,
            });
        }
        let p_area = f64::from(luminance(self.radiance[l].to_array())) / self.total;
        Some(AreaSample {
            point,
            dir,
            dist,
            radiance: self.radiance[l],
            pdf: (p_area * f64::from(dist * dist) / f64::from(cos_l)) as f32,
        })
    }
}
