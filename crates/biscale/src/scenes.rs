//! Deforming receivers for bi-scale frames: a waving cloth grid and any mesh bent by a
//! skinned bone chain, each with tiled texture coordinates, tangent frames recomputed per
//! frame and the blocker spheres that cast its macro-scale shadows.
//!
//! - [`ClothConfig`] / [`cloth_mesh`]: a `n × n` grid (51 × 51 = 2,601 vertices, the
//!   dissertation's figure 4.4 count) in the plane y = 0, displaced by two travelling
//!   waves; UVs tile the BTF `tiles` times per side; normals are the analytic normals of the
//!   height function. A sphere ([`cloth_blocker`]) circles above it.
//! - [`cylindrical_uvs`]: tiled UVs for a mesh without them (the armadillo, the elephant):
//!   `u` around the vertical axis (an integer number of tiles, so the wrap is seamless for a
//!   tileable texture), `v` up the axis at the same texel size; triangles straddling the
//!   wrap get duplicated vertices with `u + tiles`.
//! - [`BiscaleScene`]: a cloth or a skinned object ([`prt_deform::bending`]) and its
//!   blockers; [`BiscaleScene::pose`] gives the frame's receiver mesh (with tangents) and
//!   spheres.

use std::collections::HashMap;
use std::f32::consts::TAU;

use glam::{Vec2, Vec3};
use prt_deform::PointBinding;
use prt_geom::Sphere;
use prt_scene::{SceneObject, TriangleMesh};

/// The cloth grid and its motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClothConfig {
    /// Vertices per side (2..=1024).
    pub n: usize,
    /// Side length (world units).
    pub size: f32,
    /// BTF tiles per side.
    pub tiles: f32,
    /// Peak height of the first wave.
    pub amplitude: f32,
    /// Period of the motion, seconds.
    pub period: f32,
    /// Radius of the blocker sphere.
    pub sphere_radius: f32,
}

impl Default for ClothConfig {
    fn default() -> Self {
        ClothConfig {
            n: 51,
            size: 2.0,
            tiles: 6.0,
            amplitude: 0.07,
            period: 4.0,
            sphere_radius: 0.3,
        }
    }
}

/// The cloth's height and its gradient at `(x, z)` and time `t`.
fn cloth_height(cfg: &ClothConfig, x: f32, z: f32, t: f32) -> (f32, f32, f32) {
    let w = TAU * t / cfg.period;
    let (k1, k2) = (TAU / cfg.size * 1.2, TAU / cfg.size * 0.9);
    let a1 = cfg.amplitude;
    let a2 = 0.6 * cfg.amplitude;
    // Wave 1 travels along (0.8, 0.6), wave 2 along z at twice the frequency in time.
    let s1 = k1 * (0.8 * x + 0.6 * z) - w;
    let s2 = k2 * z - 2.0 * w + 1.0;
    let h = a1 * s1.sin() + a2 * s2.sin();
    let dx = a1 * k1 * 0.8 * s1.cos();
    let dz = a1 * k1 * 0.6 * s1.cos() + a2 * k2 * s2.cos();
    (h, dx, dz)
}

/// The cloth at time `t`: positions, analytic normals, tiled UVs, tangents.
pub fn cloth_mesh(cfg: &ClothConfig, t: f32) -> TriangleMesh {
    let n = cfg.n.max(2);
    let mut positions = Vec::with_capacity(n * n);
    let mut normals = Vec::with_capacity(n * n);
    let mut uvs = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            let (s, r) = (i as f32 / (n - 1) as f32, j as f32 / (n - 1) as f32);
            let (x, z) = ((s - 0.5) * cfg.size, (r - 0.5) * cfg.size);
            let (h, dx, dz) = cloth_height(cfg, x, z, t);
            positions.push(Vec3::new(x, h, z));
            normals.push(Vec3::new(-dx, 1.0, -dz).normalize());
            uvs.push(Vec2::new(s * cfg.tiles, r * cfg.tiles));
        }
    }
    let mut triangles = Vec::with_capacity(2 * (n - 1) * (n - 1));
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let v = |a: usize, b: usize| (b * n + a) as u32;
            // Counter-clockwise seen from +y: (x, z+1, x+1) and (x+1, z+1, x+1 z+1).
            triangles.push([v(i, j), v(i, j + 1), v(i + 1, j)]);
            triangles.push([v(i + 1, j), v(i, j + 1), v(i + 1, j + 1)]);
        }
    }
    let mut mesh = TriangleMesh {
        positions,
        normals,
        uvs: Some(uvs),
        tangents: None,
        triangles,
    };
    mesh.compute_tangents();
    mesh
}

/// The blocker sphere over the cloth at time `t`: circling at 0.28 × the side from the
/// centre, its bottom `0.12 ×` the side above the rest plane.
pub fn cloth_blocker(cfg: &ClothConfig, t: f32) -> Sphere {
    let a = TAU * t / cfg.period;
    let r = 0.28 * cfg.size;
    Sphere::new(
        Vec3::new(
            r * a.cos(),
            cfg.sphere_radius + 0.12 * cfg.size,
            r * a.sin(),
        ),
        cfg.sphere_radius,
    )
}

/// A latitude–longitude sphere mesh (for drawing blockers), outward normals.
pub fn sphere_mesh(s: &Sphere, n_around: usize, n_rings: usize) -> TriangleMesh {
    let (na, nr) = (n_around.max(3), n_rings.max(2));
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    for r in 0..=nr {
        let th = std::f32::consts::PI * r as f32 / nr as f32;
        for a in 0..=na {
            let ph = TAU * a as f32 / na as f32;
            let d = Vec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin());
            positions.push(s.center + d * s.radius);
            normals.push(d);
        }
    }
    let mut triangles = Vec::new();
    for r in 0..nr {
        for a in 0..na {
            let v = |r: usize, a: usize| (r * (na + 1) + a) as u32;
            triangles.push([v(r, a), v(r, a + 1), v(r + 1, a)]);
            triangles.push([v(r, a + 1), v(r + 1, a + 1), v(r + 1, a)]);
        }
    }
    TriangleMesh {
        positions,
        normals,
        uvs: None,
        tangents: None,
        triangles,
    }
}

/// Tiled cylindrical UVs about the vertical axis through the mesh's box centre:
/// `u ∈ [0, tiles_around)` around (an integer number of tiles), `v` up at the same world
/// size per tile. Triangles across the wrap get duplicated vertices with `u + tiles_around`,
/// so no triangle interpolates across it. Normals are kept; tangents are computed.
pub fn cylindrical_uvs(mesh: &TriangleMesh, tiles_around: u32) -> TriangleMesh {
    let k = tiles_around.max(1) as f32;
    let (lo, hi) = mesh.bounding_box().unwrap_or((Vec3::ZERO, Vec3::ONE));
    let c = 0.5 * (lo + hi);
    let radius = 0.25 * ((hi.x - lo.x) + (hi.z - lo.z));
    let tile_size = (TAU * radius / k).max(1e-6);
    let mut out = mesh.clone();
    let mut uvs: Vec<Vec2> = mesh
        .positions
        .iter()
        .map(|p| {
            let a = (p.x - c.x).atan2(p.z - c.z) / TAU + 0.5;
            Vec2::new((a * k).clamp(0.0, k), (p.y - lo.y) / tile_size)
        })
        .collect();
    let mut dup: HashMap<u32, u32> = HashMap::new();
    for tri in &mut out.triangles {
        let us = tri.map(|i| uvs[i as usize].x);
        let (mn, mx) = (us[0].min(us[1]).min(us[2]), us[0].max(us[1]).max(us[2]));
        if mx - mn <= 0.5 * k {
            continue;
        }
        for v in tri.iter_mut() {
            if uvs[*v as usize].x < 0.5 * k {
                let new = *dup.entry(*v).or_insert_with(|| {
                    let i = *v as usize;
                    out.positions.push(mesh.positions[i]);
                    out.normals.push(mesh.normals[i]);
                    uvs.push(uvs[i] + Vec2::new(k, 0.0));
                    (uvs.len() - 1) as u32
                });
                *v = new;
            }
        }
    }
    out.uvs = Some(uvs);
    out.compute_tangents();
    out
}

/// One frame's geometry: the receiver (with UVs and tangents), the blocker spheres, and
/// what the ray-traced references cast rays against (`truth`: triangles and spheres).
#[derive(Clone, Debug)]
pub struct PosedFrame {
    /// Receiver mesh with the bi-scale material.
    pub receiver: TriangleMesh,
    /// SHEXP blocker spheres.
    pub spheres: Vec<Sphere>,
    /// Spheres to draw (the cloth's blocker; none for self-shadowing objects).
    pub drawn_spheres: Vec<Sphere>,
    /// Occluding triangles of the true geometry (the receiver itself).
    pub truth_triangles: TriangleMesh,
    /// Occluding analytic spheres of the true geometry (the cloth's blocker).
    pub truth_spheres: Vec<Sphere>,
}

/// A deforming receiver and its blockers.
#[derive(Clone, Debug)]
pub enum BiscaleScene {
    /// The waving cloth and its circling sphere.
    Cloth(ClothConfig),
    /// A skinned object (rest mesh with UVs) shadowing itself through fitted spheres.
    Object {
        /// The object (mesh with UVs, skinned motion).
        object: Box<SceneObject>,
        /// Motion period, seconds.
        period: f32,
        /// Rest-pose sphere centres.
        centres: Vec<Vec3>,
        /// Sphere radii.
        radii: Vec<f32>,
        /// How the centres follow the skin.
        binding: PointBinding,
    },
}

impl BiscaleScene {
    /// A skinned object from the first object of `scene` (as built by
    /// [`prt_deform::bending`] on a mesh with UVs) and its rest-pose blocker spheres.
    pub fn object(scene: &prt_scene::AnimatedScene, spheres: &[Sphere]) -> Option<BiscaleScene> {
        let object = scene.objects.first()?.clone();
        let centres: Vec<Vec3> = spheres.iter().map(|s| s.center).collect();
        let radii: Vec<f32> = spheres.iter().map(|s| s.radius).collect();
        let binding = prt_deform::bind_points(&object, &centres, Some(&radii));
        Some(BiscaleScene::Object {
            object: Box::new(object),
            period: scene.period,
            centres,
            radii,
            binding,
        })
    }

    /// Seconds per loop of the motion.
    pub fn period(&self) -> f32 {
        match self {
            BiscaleScene::Cloth(c) => c.period,
            BiscaleScene::Object { period, .. } => *period,
        }
    }

    /// The number of receiver vertices at rest.
    pub fn n_vertices(&self) -> usize {
        match self {
            BiscaleScene::Cloth(c) => c.n * c.n,
            BiscaleScene::Object { object, .. } => object.mesh.n_vertices(),
        }
    }

    /// The receiver and blockers at time `t` (tangents recomputed from the deformed mesh).
    pub fn pose(&self, t: f32) -> PosedFrame {
        match self {
            BiscaleScene::Cloth(cfg) => {
                let receiver = cloth_mesh(cfg, t);
                let s = cloth_blocker(cfg, t);
                PosedFrame {
                    truth_triangles: receiver.clone(),
                    receiver,
                    spheres: vec![s],
                    drawn_spheres: vec![s],
                    truth_spheres: vec![s],
                }
            }
            BiscaleScene::Object {
                object,
                centres,
                radii,
                binding,
                ..
            } => {
                let mut posed = prt_deform::pose(object, t);
                posed
                    .normals
                    .iter_mut()
                    .for_each(|n| *n = n.normalize_or(Vec3::Y));
                let c = prt_deform::pose_points(object, t, centres, binding, Some(&posed));
                let spheres = c
                    .iter()
                    .zip(radii)
                    .map(|(&c, &r)| Sphere::new(c, r))
                    .collect();
                let mut receiver = posed.to_mesh(&object.mesh);
                receiver.compute_tangents();
                PosedFrame {
                    truth_triangles: receiver.clone(),
                    receiver,
                    spheres,
                    drawn_spheres: Vec::new(),
                    truth_spheres: Vec::new(),
                }
            }
        }
    }
}
