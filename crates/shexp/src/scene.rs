//! SHEXP on an animated scene: the library type the CLI, the viewer and the GPU runtime
//! drive.
//!
//! [`ShexpScene`] holds an [`AnimatedScene`], binds a sphere set (fitted by the caller to
//! an object's rest mesh) and optionally a self-visibility bake ([`SelfVisibilityBake`],
//! rigid and static objects only) to its objects, poses everything at time `t` through
//! `prt-deform`, and shades a frame with one entry point, [`ShexpScene::shade`]
//! ([`ShadeOptions`]: method, bands, hierarchical culling, self-visibility). Every vertex of
//! every object is a receiver; the spheres of every object are blockers.
//! [`ShexpScene::accuracy`] measures the methods against ray-cast ground truth at a frame.

use std::sync::OnceLock;
use std::time::Instant;

use glam::{Mat3, Vec3};
use prt_deform::{PointBinding, PosedMesh, bind_points, pose, pose_points, radius_scale};
use prt_geom::Sphere;
use prt_scene::{AnimatedScene, Motion, TriangleMesh, luminance};
use prt_sh::{ExpMethod, MAX_BANDS, ShLight, Window, n_coeffs};

use crate::frame::{FrameContext, ShadeMethod, Shading, shade};
use crate::hierarchy::HierarchyConfig;
use crate::receiver::VisibilityMethod;
use crate::selfvis::SelfVisibilityBake;
use crate::truth::{TruthConfig, projected_visibility, raytrace_mesh, raytrace_spheres};

/// Why a [`ShexpScene`] call was refused.
#[derive(Debug, thiserror::Error)]
pub enum ShexpError {
    /// An object index past the scene's objects.
    #[error("object {0} does not exist ({1} objects)")]
    NoObject(usize, usize),
    /// Options that cannot be combined or are out of range.
    #[error("{0}")]
    Options(String),
    /// A bake that does not fit its object.
    #[error("object {object} ({name}): {why}")]
    Bind {
        /// Object index.
        object: usize,
        /// Object name.
        name: String,
        /// What does not fit.
        why: String,
    },
    /// The ground truth's ray-casting structure could not be built.
    #[error("building the ray-casting structure of the blockers: {0}")]
    Accel(String),
}

/// How [`ShexpScene::shade`] shades a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadeOptions {
    /// Shading method.
    pub method: ShadeMethod,
    /// SH band count, 2 to [`MAX_BANDS`] (at most the light's).
    pub n_bands: usize,
    /// Hierarchical culling (SHEXP methods only; not with self-visibility).
    pub hierarchy: bool,
    /// Use the bound self-visibility bakes: an object with a bake sees its own baked log
    /// and the other objects' spheres, not its own spheres (SHEXP methods only).
    pub self_visibility: bool,
    /// Distance culling of small and far-off blockers ([`crate::cull::DistanceCull`]).
    pub cull: Option<crate::cull::DistanceCull>,
    /// The overlap remedy ([`crate::overlap`]; SHEXP methods only, ours).
    pub overlap: Option<crate::overlap::OverlapMerge>,
}

impl ShadeOptions {
    /// `method` on `n_bands`, no hierarchy, no self-visibility.
    pub fn new(method: ShadeMethod, n_bands: usize) -> Self {
        ShadeOptions {
            method,
            n_bands,
            hierarchy: false,
            self_visibility: false,
            cull: None,
            overlap: None,
        }
    }

    /// Why these options cannot be used, if they cannot.
    pub fn check(&self) -> Result<(), ShexpError> {
        let is_shexp = matches!(
            self.method,
            ShadeMethod::Visibility(VisibilityMethod::Shexp(_))
        );
        if !(2..=MAX_BANDS).contains(&self.n_bands) {
            return Err(ShexpError::Options(format!(
                "the band count must be between 2 and {MAX_BANDS}, got {}",
                self.n_bands
            )));
        }
        if self.hierarchy && !is_shexp {
            return Err(ShexpError::Options(format!(
                "hierarchical culling needs a SHEXP method, not {}",
                self.method.label()
            )));
        }
        if self.self_visibility && !is_shexp {
            return Err(ShexpError::Options(format!(
                "self-visibility needs a SHEXP method, not {}",
                self.method.label()
            )));
        }
        if self.overlap.is_some() && !is_shexp {
            return Err(ShexpError::Options(format!(
                "the overlap remedy needs a SHEXP method, not {}",
                self.method.label()
            )));
        }
        if self.hierarchy && self.self_visibility {
            return Err(ShexpError::Options(
                "hierarchical culling and self-visibility cannot be combined yet".into(),
            ));
        }
        Ok(())
    }
}

/// One shaded frame.
#[derive(Clone, Debug)]
pub struct ShadedFrame {
    /// Time in seconds.
    pub t: f32,
    /// Every object posed at `t`, in the scene's object order (normals unit length).
    pub meshes: Vec<PosedMesh>,
    /// Exit radiance for albedo 1 at each vertex of each object (multiply by the albedo).
    pub radiance: Vec<Vec<[f32; 3]>>,
    /// The posed blocker spheres of every object.
    pub spheres: Vec<Sphere>,
    /// The object each sphere belongs to.
    pub owners: Vec<usize>,
    /// Seconds spent posing meshes and spheres.
    pub pose_s: f64,
    /// Seconds spent shading.
    pub shade_s: f64,
}

impl ShadedFrame {
    /// All posed objects as one mesh (`scene`'s triangles), e.g. for a rasterizer.
    pub fn merged_mesh(&self, scene: &AnimatedScene) -> TriangleMesh {
        TriangleMesh::concat(
            self.meshes
                .iter()
                .zip(&scene.objects)
                .map(|(p, o)| p.to_mesh(&o.mesh))
                .collect::<Vec<_>>()
                .iter(),
        )
    }

    /// The bounding box of the posed moving (non-static) objects, or of everything when all
    /// are static; `None` for an empty scene. What a camera should frame.
    pub fn moving_bounds(&self, scene: &AnimatedScene) -> Option<(Vec3, Vec3)> {
        let any_moving = scene.objects.iter().any(|o| !o.motion.is_static());
        let points = self
            .meshes
            .iter()
            .zip(&scene.objects)
            .filter(|(_, o)| !any_moving || !o.motion.is_static())
            .flat_map(|(m, _)| m.positions.iter().copied());
        points.fold(None, |acc, p| match acc {
            None => Some((p, p)),
            Some((lo, hi)) => Some((p.min(lo), p.max(hi))),
        })
    }

    /// The radiance of every vertex in object order (matching [`ShadedFrame::merged_mesh`]).
    pub fn merged_radiance(&self) -> Vec<[f32; 3]> {
        self.radiance.iter().flatten().copied().collect()
    }
}

/// Settings of [`ShexpScene::accuracy`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthSettings {
    /// Receivers: every k-th vertex of the whole scene such that about this many are used.
    pub receivers: usize,
    /// Rays per receiver.
    pub samples: usize,
    /// Seed of the ray streams.
    pub seed: u64,
}

/// One row of [`ShexpScene::accuracy`]: relative RMS errors of the per-vertex luminance,
/// `√mean((a−b)²) / mean(b)`, and the ratio of means against the mesh truth.
#[derive(Clone, Debug, PartialEq)]
pub struct AccuracyRow {
    /// Method label.
    pub method: String,
    /// Against rays cast at the moving objects' triangles.
    pub rel_rms_vs_mesh: f64,
    /// Against rays cast at each receiver's culled and shrunk spheres.
    pub rel_rms_vs_spheres: f64,
    /// `mean(method) / mean(mesh truth)`.
    pub mean_ratio_vs_mesh: f64,
    /// The quadrature residual of `rel_rms_vs_mesh`: the truths this row involves
    /// estimated again with half the nodes per axis ([`crate::truth::TruthConfig::halved`]),
    /// their relative RMS change (root sum of squares over the truths involved).
    /// Differences below it are not resolved.
    pub noise_vs_mesh: f64,
    /// The same for `rel_rms_vs_spheres`.
    pub noise_vs_spheres: f64,
    /// The receivers the truth was measured on (every k-th vertex; the true count, not
    /// [`TruthSettings::receivers`]).
    pub n_receivers: usize,
}

/// The methods [`ShexpScene::accuracy`] measures, in order (after the ray-cast sphere
/// truth and the SH truncation of the sphere visibility).
pub fn accuracy_methods() -> Vec<ShadeMethod> {
    use VisibilityMethod::*;
    vec![
        ShadeMethod::Visibility(Products),
        ShadeMethod::Visibility(Shexp(ExpMethod::Exact)),
        ShadeMethod::Visibility(Shexp(ExpMethod::Ps2 {
            threshold: prt_sh::PS2_THRESHOLD,
        })),
        ShadeMethod::Visibility(Shexp(ExpMethod::PsStar {
            terms: 4,
            squarings: 2,
        })),
        ShadeMethod::Visibility(Shexp(ExpMethod::PsAdaptive {
            terms: 4,
            threshold: 1.0,
        })),
        ShadeMethod::Visibility(Shexp(ExpMethod::Hyb { threshold: 0.25 })),
        ShadeMethod::Visibility(Shexp(ExpMethod::Hyb { threshold: 1.5 })),
        ShadeMethod::Visibility(Shexp(ExpMethod::Ol)),
        ShadeMethod::AmbientOcclusion,
        ShadeMethod::Visibility(Unshadowed),
    ]
}

/// Short names of the shading methods (for command lines and viewers), with a one-line
/// description each; [`method_by_name`] maps a name to its [`ShadeMethod`].
pub const METHOD_NAMES: [(&str, &str); 10] = [
    ("ol", "SHEXP with the optimal linear exponentiation (OL)"),
    (
        "hyb",
        "SHEXP with OL plus scaling and squaring (HYB, T = 0.25)",
    ),
    (
        "ol-fallback",
        "SHEXP with OL where |f| <= 1.5 and squaring beyond it (HYB, T = 1.5)",
    ),
    (
        "ps2",
        "SHEXP with the dissertation's PS*-2: the two-term series 1 + f/2^k, no products, \
         k squarings per receiver keeping |f|/2^k <= 0.125",
    ),
    (
        "ps",
        "SHEXP with a 4-term product series and as many squarings as keep |f|/2^s <= 1 (ours)",
    ),
    (
        "ps4-fixed2",
        "SHEXP with a 4-term product series and always 2 squarings (ours, not the paper's PS*-2)",
    ),
    (
        "exact",
        "SHEXP with the exact (eigen) exponentiation: slow reference",
    ),
    (
        "products",
        "one SH product per blocker sphere (shadow-fields baseline)",
    ),
    ("ao", "unshadowed irradiance times sphere ambient occlusion"),
    ("unshadowed", "no shadows"),
];

/// The [`ShadeMethod`] of a name of [`METHOD_NAMES`].
pub fn method_by_name(name: &str) -> Option<ShadeMethod> {
    use VisibilityMethod::*;
    let shexp = |e| Some(ShadeMethod::Visibility(Shexp(e)));
    match name {
        "ol" => shexp(ExpMethod::Ol),
        "hyb" => shexp(ExpMethod::Hyb { threshold: 0.25 }),
        "ol-fallback" => shexp(ExpMethod::Hyb { threshold: 1.5 }),
        "ps" => shexp(ExpMethod::PsAdaptive {
            terms: 4,
            threshold: 1.0,
        }),
        "ps2" => shexp(ExpMethod::Ps2 {
            threshold: prt_sh::PS2_THRESHOLD,
        }),
        "ps4-fixed2" => shexp(ExpMethod::PsStar {
            terms: 4,
            squarings: 2,
        }),
        "exact" => shexp(ExpMethod::Exact),
        "products" => Some(ShadeMethod::Visibility(Products)),
        "ao" => Some(ShadeMethod::AmbientOcclusion),
        "unshadowed" => Some(ShadeMethod::Visibility(Unshadowed)),
        _ => None,
    }
}

/// The spheres bound to one object.
#[derive(Clone, Debug)]
struct Bound {
    centres: Vec<Vec3>,
    radii: Vec<f32>,
    binding: PointBinding,
}

/// A dynamic SHEXP scene: an [`AnimatedScene`] with sphere sets and self-visibility bakes
/// bound to its objects, and the SHEXP tables for each band count (built on first use).
#[derive(Debug)]
pub struct ShexpScene {
    scene: AnimatedScene,
    light: ShLight,
    contexts: Vec<OnceLock<FrameContext>>,
    spheres: Vec<Option<Bound>>,
    selfvis: Vec<Option<SelfVisibilityBake>>,
    /// [`crate::receiver_order`] of every object's vertices (concatenated, as the first
    /// frame shaded posed them), the order [`Self::shade`] runs them in.
    order: OnceLock<Vec<u32>>,
}

impl ShexpScene {
    /// A scene lit by `light` (unwindowed SH lighting, e.g. `prt_envmap::project_sh`; each
    /// band count `n` uses its first `n` bands with [`Window::shexp_default`]). No object has
    /// spheres yet: without spheres an object casts no shadow.
    pub fn new(scene: AnimatedScene, light: ShLight) -> Self {
        let n = scene.objects.len();
        ShexpScene {
            scene,
            light,
            contexts: (0..=MAX_BANDS).map(|_| OnceLock::new()).collect(),
            spheres: vec![None; n],
            selfvis: vec![None; n],
            order: OnceLock::new(),
        }
    }

    /// The animated scene.
    pub fn scene(&self) -> &AnimatedScene {
        &self.scene
    }

    /// The tables, windowed light and `LH` map for `n_bands` (2 to the light's bands).
    pub fn context(&self, n_bands: usize) -> Result<&FrameContext, ShexpError> {
        if !(2..=self.light.n_bands().min(MAX_BANDS)).contains(&n_bands) {
            return Err(ShexpError::Options(format!(
                "the band count must be between 2 and {} (the light's), got {n_bands}",
                self.light.n_bands()
            )));
        }
        Ok(self.contexts[n_bands].get_or_init(|| {
            FrameContext::new(
                self.light
                    .truncated(n_bands)
                    .windowed(Window::shexp_default(n_bands)),
            )
        }))
    }

    /// Receivers: every vertex of every object.
    pub fn n_receivers(&self) -> usize {
        self.scene.n_vertices()
    }

    /// Blocker spheres bound over all objects.
    pub fn n_spheres(&self) -> usize {
        self.spheres.iter().flatten().map(|b| b.radii.len()).sum()
    }

    fn object(&self, i: usize) -> Result<&prt_scene::SceneObject, ShexpError> {
        self.scene
            .objects
            .get(i)
            .ok_or(ShexpError::NoObject(i, self.scene.objects.len()))
    }

    /// Binds `spheres` (fitted to the object's rest mesh) to object `i`: they move with it
    /// (rigidly, by its skin, or by mean value coordinates; see `prt_deform::bind_points`).
    pub fn bind_spheres(&mut self, i: usize, spheres: &[Sphere]) -> Result<(), ShexpError> {
        let o = self.object(i)?;
        let centres: Vec<Vec3> = spheres.iter().map(|s| s.center).collect();
        let radii: Vec<f32> = spheres.iter().map(|s| s.radius).collect();
        if let Some(k) = spheres
            .iter()
            .position(|s| !(s.center.is_finite() && s.radius.is_finite() && s.radius > 0.0))
        {
            return Err(ShexpError::Bind {
                object: i,
                name: o.name.clone(),
                why: format!("sphere {k} is not finite or has no positive radius"),
            });
        }
        let binding = bind_points(o, &centres, Some(&radii));
        self.spheres[i] = Some(Bound {
            centres,
            radii,
            binding,
        });
        Ok(())
    }

    /// Binds a self-visibility bake of object `i` (baked over its whole rest mesh, in its
    /// local frame); only rigid and static objects keep such a bake valid.
    pub fn bind_self_visibility(
        &mut self,
        i: usize,
        bake: SelfVisibilityBake,
    ) -> Result<(), ShexpError> {
        let o = self.object(i)?;
        let why = if !matches!(o.motion, Motion::Rigid(_) | Motion::Static) {
            Some("self-visibility bakes are valid for rigid and static objects only".into())
        } else if bake.first_vertex != 0
            || bake.logs.len() != o.mesh.n_vertices() * n_coeffs(bake.n_bands)
        {
            Some(format!(
                "the bake covers {} vertices from {}, the mesh has {}",
                bake.logs.len() / n_coeffs(bake.n_bands).max(1),
                bake.first_vertex,
                o.mesh.n_vertices()
            ))
        } else {
            None
        };
        if let Some(why) = why {
            return Err(ShexpError::Bind {
                object: i,
                name: o.name.clone(),
                why,
            });
        }
        self.selfvis[i] = Some(bake);
        Ok(())
    }

    /// Bakes object `i`'s self-visibility on `n_bands` over its rest mesh
    /// ([`crate::selfvis::bake_self_visibility`], `n_samples` rays per vertex, its
    /// [`TriangleMesh::ray_offset`]) and binds it.
    pub fn bake_self_visibility(
        &mut self,
        i: usize,
        n_bands: usize,
        n_samples: usize,
        seed: u64,
    ) -> Result<(), ShexpError> {
        let o = self.object(i)?;
        let accel = prt_accel::Bvh::build(
            &prt_accel::Geometry {
                positions: &o.mesh.positions,
                triangles: &o.mesh.triangles,
                spheres: &[],
            },
            prt_accel::Backend::Obvhs,
        )
        .map_err(|e| ShexpError::Accel(e.to_string()))?;
        let config = crate::selfvis::SelfVisibilityConfig {
            n_samples,
            seed,
            offset: o.mesh.ray_offset(),
            ..Default::default()
        };
        let bake = crate::selfvis::bake_self_visibility(
            &self.context(n_bands)?.shexp,
            &o.mesh.positions,
            &o.mesh.normals,
            &accel,
            &config,
            &|_, _| {},
        );
        self.bind_self_visibility(i, bake)
    }

    /// Whether object `i` has a self-visibility bake.
    pub fn has_self_visibility(&self, i: usize) -> bool {
        self.selfvis.get(i).is_some_and(Option::is_some)
    }

    /// Every object and its spheres posed at time `t`: meshes (unit normals), spheres and
    /// their owners.
    pub fn pose(&self, t: f32) -> (Vec<PosedMesh>, Vec<Sphere>, Vec<usize>) {
        let mut meshes: Vec<PosedMesh> = self.scene.objects.iter().map(|o| pose(o, t)).collect();
        for m in &mut meshes {
            m.normals
                .iter_mut()
                .for_each(|n| *n = n.normalize_or(Vec3::Y));
        }
        let mut spheres = Vec::new();
        let mut owners = Vec::new();
        for (i, (o, b)) in self.scene.objects.iter().zip(&self.spheres).enumerate() {
            let Some(b) = b else { continue };
            let centres = pose_points(o, t, &b.centres, &b.binding, Some(&meshes[i]));
            let s = radius_scale(o, t);
            spheres.extend(centres.iter().zip(&b.radii).map(|(&c, &r)| Sphere {
                center: c,
                radius: r * s,
            }));
            owners.extend(std::iter::repeat_n(i, b.radii.len()));
        }
        (meshes, spheres, owners)
    }

    /// The bake of object `i` rotated to its pose at `t`, if it has one.
    fn logs_at(&self, i: usize, t: f32) -> Option<Vec<f32>> {
        let bake = self.selfvis[i].as_ref()?;
        let xf = self.scene.objects[i].motion.rigid_transform(t)?;
        let mut out = Vec::new();
        let (_, rotation, _) = xf.to_scale_rotation_translation();
        bake.rotated(Mat3::from_quat(rotation), &mut out);
        Some(out)
    }

    /// Poses the scene at time `t` seconds and shades every vertex: the one entry point.
    pub fn shade(&self, t: f32, options: &ShadeOptions) -> Result<ShadedFrame, ShexpError> {
        options.check()?;
        let shared = self.context(options.n_bands)?;
        // Culling and the overlap remedy live in the frame context; a context with them
        // is a copy of the shared one (tables and `LH` map: about 1 MB at 4 bands).
        let own;
        let ctx = if options.cull.is_some() || options.overlap.is_some() {
            own = FrameContext {
                cull: options.cull,
                overlap: options.overlap,
                ..shared.clone()
            };
            &own
        } else {
            shared
        };
        if options.self_visibility
            && let Some((i, b)) = self
                .selfvis
                .iter()
                .enumerate()
                .find_map(|(i, b)| b.as_ref().map(|b| (i, b)))
                .filter(|(_, b)| b.n_bands != options.n_bands)
        {
            return Err(ShexpError::Options(format!(
                "the self-visibility bake of object {i} has {} bands, shading uses {}",
                b.n_bands, options.n_bands
            )));
        }
        let t0 = Instant::now();
        let (meshes, spheres, owners) = self.pose(t);
        let pose_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let shading = Shading {
            method: options.method,
            hierarchy: options.hierarchy.then(HierarchyConfig::default),
        };
        let radiance = if options.self_visibility && self.selfvis.iter().any(Option::is_some) {
            self.shade_with_self_visibility(ctx, &shading, t, &meshes, &spheres, &owners)
        } else {
            let positions: Vec<Vec3> = meshes.iter().flat_map(|m| m.positions.clone()).collect();
            let normals: Vec<Vec3> = meshes.iter().flat_map(|m| m.normals.clone()).collect();
            let mut all = vec![[0.0f32; 3]; positions.len()];
            // In the spatial order of `receiver_order` (computed on the first frame: any pose
            // keeps neighbours together), 1.3–1.5× faster on a mesh, and written back in
            // vertex order. The values are the same bits in any order (SIMD lanes are
            // independent), except where a block-level decision depends on the block's
            // receivers: hierarchical and distance culling, and the overlap remedy keep the
            // vertex order.
            let order =
                (shading.hierarchy.is_none() && ctx.cull.is_none() && ctx.overlap.is_none())
                    .then(|| {
                        self.order
                            .get_or_init(|| crate::receiver_order(&positions, &normals))
                    })
                    .filter(|o| o.len() == positions.len());
            match order {
                Some(order) => {
                    let p: Vec<Vec3> = order.iter().map(|&i| positions[i as usize]).collect();
                    let n: Vec<Vec3> = order.iter().map(|&i| normals[i as usize]).collect();
                    let mut shaded = vec![[0.0f32; 3]; positions.len()];
                    shade(ctx, &shading, &p, &n, &spheres, None, &mut shaded);
                    for (&i, v) in order.iter().zip(&shaded) {
                        all[i as usize] = *v;
                    }
                }
                None => {
                    shade(
                        ctx, &shading, &positions, &normals, &spheres, None, &mut all,
                    );
                }
            }
            let mut rest = all.as_slice();
            meshes
                .iter()
                .map(|m| {
                    let (a, b) = rest.split_at(m.positions.len());
                    rest = b;
                    a.to_vec()
                })
                .collect()
        };
        Ok(ShadedFrame {
            t,
            meshes,
            radiance,
            spheres,
            owners,
            pose_s,
            shade_s: t1.elapsed().as_secs_f64(),
        })
    }

    /// Object by object: one with a bake sees the other objects' spheres plus its own
    /// rotated log, every other object sees all spheres.
    fn shade_with_self_visibility(
        &self,
        ctx: &FrameContext,
        shading: &Shading,
        t: f32,
        meshes: &[PosedMesh],
        spheres: &[Sphere],
        owners: &[usize],
    ) -> Vec<Vec<[f32; 3]>> {
        meshes
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let mut out = vec![[0.0f32; 3]; m.positions.len()];
                match self.logs_at(i, t) {
                    Some(logs) => {
                        let others: Vec<Sphere> = spheres
                            .iter()
                            .zip(owners)
                            .filter(|(_, o)| **o != i)
                            .map(|(s, _)| *s)
                            .collect();
                        shade(
                            ctx,
                            shading,
                            &m.positions,
                            &m.normals,
                            &others,
                            Some(&logs),
                            &mut out,
                        );
                    }
                    None => {
                        shade(
                            ctx,
                            shading,
                            &m.positions,
                            &m.normals,
                            spheres,
                            None,
                            &mut out,
                        );
                    }
                }
                out
            })
            .collect()
    }

    /// Every method of [`accuracy_methods`] (plus the ray-cast sphere truth, the SH
    /// truncation of the sphere visibility, HYB with hierarchical culling, HYB with the
    /// overlap remedy ([`crate::overlap`]) and, where bakes are bound, HYB with
    /// self-visibility) against ray-cast ground truth at `frame`'s pose, on `n_bands`: rays
    /// against the true triangles of the moving objects and of every object with a sphere
    /// set (other static objects are receivers only) and against each receiver's culled
    /// spheres, with the same windowed SH light.
    pub fn accuracy(
        &self,
        frame: &ShadedFrame,
        n_bands: usize,
        truth: &TruthSettings,
    ) -> Result<Vec<AccuracyRow>, ShexpError> {
        let ctx = self.context(n_bands)?;
        if truth.receivers == 0 || truth.samples == 0 {
            return Err(ShexpError::Options(
                "the ground truth needs receivers and samples".into(),
            ));
        }
        let all_p: Vec<Vec3> = frame
            .meshes
            .iter()
            .flat_map(|m| m.positions.clone())
            .collect();
        let all_n: Vec<Vec3> = frame
            .meshes
            .iter()
            .flat_map(|m| m.normals.clone())
            .collect();
        let n = all_p.len();
        let stride = (n / truth.receivers).max(1);
        let idx: Vec<usize> = (0..n).step_by(stride).collect();
        let positions: Vec<Vec3> = idx.iter().map(|&i| all_p[i]).collect();
        let normals: Vec<Vec3> = idx.iter().map(|&i| all_n[i]).collect();
        // Blocker triangles: the moving objects, and every object with a sphere set (a
        // static ground with its proxy sphere blocks what is below it, so the truth
        // must see its triangles too).
        let mut blockers = TriangleMesh::default();
        for ((o, p), bound) in self
            .scene
            .objects
            .iter()
            .zip(&frame.meshes)
            .zip(&self.spheres)
        {
            if !o.motion.is_static() || bound.is_some() {
                blockers.append(&p.to_mesh(&o.mesh));
            }
        }
        let accel = prt_accel::Bvh::build(
            &prt_accel::Geometry {
                positions: &blockers.positions,
                triangles: &blockers.triangles,
                spheres: &[],
            },
            prt_accel::Backend::Obvhs,
        )
        .map_err(|e| ShexpError::Accel(e.to_string()))?;
        let offset = TriangleMesh {
            positions: all_p.clone(),
            ..TriangleMesh::default()
        }
        .ray_offset();
        let config = TruthConfig {
            n_samples: truth.samples,
            seed: truth.seed,
            offset,
        };
        let spheres = &frame.spheres;
        let truth_mesh = raytrace_mesh(&ctx.lighting, &accel, &positions, &normals, &config);
        let truth_spheres = raytrace_spheres(&ctx.lighting, &positions, &normals, spheres, &config);
        let lum = |c: [f32; 3]| f64::from(luminance(c));
        let stats = |a: &[[f32; 3]], b: &[[f32; 3]]| -> (f64, f64) {
            let mean_b = b.iter().map(|&x| lum(x)).sum::<f64>() / b.len() as f64;
            let mean_a = a.iter().map(|&x| lum(x)).sum::<f64>() / a.len() as f64;
            let mse = a
                .iter()
                .zip(b)
                .map(|(&x, &y)| (lum(x) - lum(y)).powi(2))
                .sum::<f64>()
                / b.len() as f64;
            (mse.sqrt() / mean_b, mean_a / mean_b)
        };
        // The residual of each deterministic rule: the same truth on the halved rule.
        let half = config.halved();
        let noise_mesh = stats(
            &raytrace_mesh(&ctx.lighting, &accel, &positions, &normals, &half),
            &truth_mesh,
        )
        .0;
        let noise_spheres = stats(
            &raytrace_spheres(&ctx.lighting, &positions, &normals, spheres, &half),
            &truth_spheres,
        )
        .0;
        let truncate = |c: &TruthConfig| -> Vec<[f32; 3]> {
            let projected = projected_visibility(n_bands, &positions, &normals, spheres, c);
            (0..positions.len())
                .map(|i| ctx.lh.shade(normals[i], &projected[i]))
                .collect()
        };
        let truncated = truncate(&config);
        let noise_truncation = stats(&truncate(&half), &truncated).0;
        let mut rows = Vec::new();
        let mut row = |label: String, values: &[[f32; 3]], own_noise: f64| {
            let (vs_mesh, ratio) = stats(values, &truth_mesh);
            let (vs_spheres, _) = stats(values, &truth_spheres);
            rows.push(AccuracyRow {
                method: label,
                rel_rms_vs_mesh: vs_mesh,
                rel_rms_vs_spheres: vs_spheres,
                mean_ratio_vs_mesh: ratio,
                noise_vs_mesh: noise_mesh.hypot(own_noise),
                noise_vs_spheres: noise_spheres.hypot(own_noise),
                n_receivers: positions.len(),
            });
        };
        row("raytrace-spheres".into(), &truth_spheres, noise_spheres);
        row("sh-truncation".into(), &truncated, noise_truncation);
        let hyb =
            ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::Hyb { threshold: 0.25 }));
        let mut v = vec![[0.0f32; 3]; positions.len()];
        for m in accuracy_methods() {
            shade(ctx, &m.into(), &positions, &normals, spheres, None, &mut v);
            row(m.label(), &v, 0.0);
            if m == hyb {
                let tree = Shading {
                    method: m,
                    hierarchy: Some(HierarchyConfig::default()),
                };
                shade(ctx, &tree, &positions, &normals, spheres, None, &mut v);
                row(format!("{}+tree", m.label()), &v, 0.0);
                let weighted = FrameContext {
                    overlap: Some(crate::overlap::OverlapMerge::default()),
                    ..ctx.clone()
                };
                shade(
                    &weighted,
                    &m.into(),
                    &positions,
                    &normals,
                    spheres,
                    None,
                    &mut v,
                );
                row(format!("{}+overlap", m.label()), &v, 0.0);
                if self.selfvis.iter().any(Option::is_some) {
                    self.shade_sampled_with_self_visibility(
                        ctx, m, frame, &idx, &positions, &normals, &mut v,
                    );
                    row(format!("{}+selfvis", m.label()), &v, 0.0);
                }
            }
        }
        Ok(rows)
    }

    /// [`ShexpScene::shade`]'s self-visibility rule on the sampled receivers `idx` (indices
    /// into all vertices in object order).
    #[allow(clippy::too_many_arguments)]
    fn shade_sampled_with_self_visibility(
        &self,
        ctx: &FrameContext,
        method: ShadeMethod,
        frame: &ShadedFrame,
        idx: &[usize],
        positions: &[Vec3],
        normals: &[Vec3],
        out: &mut [[f32; 3]],
    ) {
        let mut offsets = vec![0usize];
        for m in &frame.meshes {
            offsets.push(offsets.last().copied().unwrap_or(0) + m.positions.len());
        }
        let nc = n_coeffs(ctx.shexp.n_bands());
        for i in 0..frame.meshes.len() {
            let members: Vec<(usize, usize)> = idx
                .iter()
                .enumerate()
                .filter(|(_, v)| (offsets[i]..offsets[i + 1]).contains(v))
                .map(|(k, &v)| (k, v - offsets[i]))
                .collect();
            if members.is_empty() {
                continue;
            }
            let p: Vec<Vec3> = members.iter().map(|&(k, _)| positions[k]).collect();
            let n: Vec<Vec3> = members.iter().map(|&(k, _)| normals[k]).collect();
            let mut shaded = vec![[0.0f32; 3]; members.len()];
            match self.logs_at(i, frame.t) {
                Some(all) => {
                    let logs: Vec<f32> = members
                        .iter()
                        .flat_map(|&(_, v)| all[v * nc..(v + 1) * nc].iter().copied())
                        .collect();
                    let others: Vec<Sphere> = frame
                        .spheres
                        .iter()
                        .zip(&frame.owners)
                        .filter(|(_, o)| **o != i)
                        .map(|(s, _)| *s)
                        .collect();
                    shade(
                        ctx,
                        &method.into(),
                        &p,
                        &n,
                        &others,
                        Some(&logs),
                        &mut shaded,
                    );
                }
                None => {
                    shade(
                        ctx,
                        &method.into(),
                        &p,
                        &n,
                        &frame.spheres,
                        None,
                        &mut shaded,
                    );
                }
            }
            for (&(k, _), c) in members.iter().zip(shaded) {
                out[k] = c;
            }
        }
    }
}
