//! The viewer's state without any window: the scene, the controls, and the frame they
//! give. Every widget of the UI turns into one [`Action`] applied by [`ViewerState::apply`];
//! [`ViewerState::advance`] moves the animation clock; [`ViewerState::frame`] shades the
//! current time with `prt_shexp` on the CPU and returns what the GPU pipeline (or the
//! CPU reference, [`crate::reference`]) draws. Tests drive it with synthetic actions.

use std::collections::HashMap;
use std::sync::Arc;

use glam::{Mat3, Vec3};
use prt_geom::Sphere;
use prt_scene::{AnimatedScene, Camera, EnvironmentMap, Motion};
use prt_sh::{MAX_BANDS, ShLight, ShRotation};
use prt_shexp::selfvis::{SelfVisibilityBake, SelfVisibilityConfig, bake_self_visibility};
use prt_shexp::{ShadeMethod, ShadeOptions, ShexpScene, VisibilityMethod};

use crate::ViewerError;

/// The shading methods the viewer offers: the names of [`prt_shexp::METHOD_NAMES`] (OL,
/// HYB, PS*-2, products, AO, unshadowed, …), in that order.
pub fn method_names() -> Vec<&'static str> {
    prt_shexp::METHOD_NAMES.iter().map(|(n, _)| *n).collect()
}

/// Rays per vertex of the self-visibility bakes the viewer makes when the toggle is first
/// switched on (per band count; a few seconds on the demo scenes).
pub const SELF_VISIBILITY_SAMPLES: usize = 256;

/// Vertical field of view of the viewer's camera in degrees.
pub const VFOV_DEG: f32 = 40.0;

/// The viewport aspect (width / height) the initial camera frames the scene for.
pub const FRAMING_ASPECT: f32 = 0.85;

/// Smallest and largest camera distance relative to the initial one (zoom limits).
pub const ZOOM_RANGE: (f32, f32) = (0.2, 5.0);

/// A scene ready to view: what the CLI builds from its flags (scene, blockers, lighting).
#[derive(Clone, Debug)]
pub struct ViewerScene {
    /// The animated scene (objects, motions, period).
    pub scene: AnimatedScene,
    /// The environment map: the background and, projected, the light.
    pub env: EnvironmentMap,
    /// The environment's SH projection (unwindowed), at least as many bands as the viewer
    /// offers (`prt_sh::MAX_BANDS`).
    pub light: ShLight,
    /// The blocker spheres of each object (fitted to its rest mesh), `None` for an object
    /// that casts no shadow.
    pub spheres: Vec<Option<Vec<Sphere>>>,
    /// Diffuse albedo applied to the radiance of every surface.
    pub albedo: f32,
    /// A label for the window title and the stats panel.
    pub label: String,
}

impl ViewerScene {
    /// `scene` with the blockers of the `prt shexp` demo: `n_spheres` spheres fitted to each
    /// moving object ([`prt_shexp::demo::fit_blocker_spheres`]), a flat static object (a
    /// ground) blocking through its proxy sphere ([`prt_shexp::demo::ground_proxy`]), and a
    /// static object that is not flat (a mesh shown on its own) fitted like a moving one.
    pub fn with_demo_blockers(
        scene: AnimatedScene,
        env: EnvironmentMap,
        light: ShLight,
        n_spheres: usize,
        albedo: f32,
        label: String,
    ) -> Result<Self, ViewerError> {
        let mut spheres = Vec::with_capacity(scene.objects.len());
        for o in &scene.objects {
            let proxy = o
                .motion
                .is_static()
                .then(|| {
                    prt_shexp::demo::ground_proxy(&o.mesh, prt_shexp::demo::GROUND_PROXY_RADIUS_REL)
                })
                .flatten();
            spheres.push(match proxy {
                Some(s) => Some(vec![s]),
                None if o.mesh.triangles.is_empty() => None,
                None => Some(prt_shexp::demo::fit_blocker_spheres(&o.mesh, n_spheres)?.0),
            });
        }
        Ok(ViewerScene {
            scene,
            env,
            light,
            spheres,
            albedo,
            label,
        })
    }
}

/// The controls' values (what the UI shows).
#[derive(Clone, Debug, PartialEq)]
pub struct Controls {
    /// Index into [`method_names`].
    pub method: usize,
    /// SH bands, 2 to `prt_sh::MAX_BANDS`.
    pub bands: usize,
    /// Rotation of the environment about +Y, degrees (light and background together).
    pub env_rotation_deg: f32,
    /// Camera azimuth about the target, radians (0: looking along −Z).
    pub yaw: f32,
    /// Camera elevation, radians, within ±85°.
    pub pitch: f32,
    /// Camera distance relative to the initial framing distance ([`ZOOM_RANGE`]).
    pub zoom: f32,
    /// Whether the animation clock runs.
    pub playing: bool,
    /// Animation time, seconds in `[0, period)`.
    pub time: f32,
    /// Draw the blocker spheres as wireframes.
    pub show_spheres: bool,
    /// Shade rigid objects with their baked self-visibility (SHEXP methods only).
    pub self_visibility: bool,
    /// Hierarchical culling (SHEXP methods only; not with self-visibility).
    pub hierarchy: bool,
    /// Exposure in stops before tone mapping.
    pub exposure: f32,
}

/// One user input, as the UI produces it.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Select a method by name ([`method_names`]).
    Method(String),
    /// Set the band count (clamped to 2..=MAX_BANDS).
    Bands(usize),
    /// Set the environment rotation in degrees.
    EnvRotation(f32),
    /// Orbit by a mouse drag of `(dx, dy)` pixels.
    Orbit(f32, f32),
    /// Zoom by a scroll of `delta` (positive: closer).
    Zoom(f32),
    /// Start the animation clock.
    Play,
    /// Stop the animation clock.
    Pause,
    /// Set the animation time (seconds; wrapped into the period).
    Scrub(f32),
    /// Show or hide the sphere-set overlay.
    ShowSpheres(bool),
    /// Switch self-visibility on or off.
    SelfVisibility(bool),
    /// Switch hierarchical culling on or off.
    Hierarchy(bool),
    /// Set the exposure in stops.
    Exposure(f32),
}

/// Statistics of the current frame (the stats panel).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameStats {
    /// Seconds spent posing (meshes and spheres).
    pub pose_s: f64,
    /// Seconds spent shading on the CPU.
    pub shade_s: f64,
    /// Receivers (vertices) shaded.
    pub n_receivers: usize,
    /// Blocker spheres posed.
    pub n_spheres: usize,
    /// Mean spheres above a receiver's tangent plane (what the kernel processes; measured
    /// on every 8th receiver).
    pub blockers_per_receiver: f64,
}

/// What one frame draws: the posed, merged mesh with its per-vertex colours (linear
/// radiance × albedo), the spheres, the camera and the display settings.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Animation time, seconds.
    pub t: f32,
    /// Vertex positions of every object, in object order.
    pub positions: Vec<Vec3>,
    /// Unit vertex normals.
    pub normals: Vec<Vec3>,
    /// Linear RGB colour of each vertex.
    pub colors: Vec<[f32; 3]>,
    /// Triangles (indices into `positions`), constant over the animation.
    pub triangles: Arc<Vec<[u32; 3]>>,
    /// The posed blocker spheres of moving objects (for the overlay; `None` when hidden).
    pub spheres: Option<Vec<Sphere>>,
    /// The shading options used.
    pub options: ShadeOptions,
    /// Statistics.
    pub stats: FrameStats,
}

/// What a frame depends on; a frame is shaded again only when this changes.
#[derive(Clone, Debug, PartialEq)]
struct FrameKey {
    t: f32,
    options: ShadeOptions,
    env_rotation_deg: f32,
    show_spheres: bool,
}

/// The scene, the controls and the cached current frame.
pub struct ViewerState {
    setup: ViewerScene,
    /// The SHEXP scene of the current environment rotation.
    shexp: ShexpScene,
    shexp_rotation_deg: f32,
    /// Self-visibility bakes by band count, one entry per object (rigid objects only).
    selfvis: HashMap<usize, Vec<Option<SelfVisibilityBake>>>,
    /// The controls.
    pub controls: Controls,
    target: Vec3,
    base_distance: f32,
    triangles: Arc<Vec<[u32; 3]>>,
    cached: Option<(FrameKey, Frame)>,
    generation: u64,
    /// Messages for the UI (e.g. an option that cannot be combined).
    pub message: Option<String>,
}

impl std::fmt::Debug for ViewerState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ViewerState")
            .field("label", &self.setup.label)
            .field("controls", &self.controls)
            .finish_non_exhaustive()
    }
}

fn shexp_scene(setup: &ViewerScene, rotation_deg: f32) -> Result<ShexpScene, ViewerError> {
    let light = if rotation_deg == 0.0 {
        setup.light.clone()
    } else {
        let r = env_rotation(rotation_deg);
        let m: [[f64; 3]; 3] =
            std::array::from_fn(|i| std::array::from_fn(|j| f64::from(r.col(j)[i])));
        setup
            .light
            .rotated(&ShRotation::from_matrix(setup.light.n_bands(), m))
    };
    let mut shexp = ShexpScene::new(setup.scene.clone(), light);
    for (i, s) in setup.spheres.iter().enumerate() {
        if let Some(s) = s {
            shexp.bind_spheres(i, s)?;
        }
    }
    Ok(shexp)
}

/// The rotation of the environment by `deg` degrees about +Y (`world_from_env`): radiance
/// from direction `d` in the map arrives from `R d`, the light is `L(Rᵀ ω)`.
pub fn env_rotation(deg: f32) -> Mat3 {
    Mat3::from_rotation_y(deg.to_radians())
}

impl ViewerState {
    /// The state of a freshly opened viewer: HYB on 4 bands, paused at t = 0 when
    /// `playing` is false, the camera framing the moving objects from the front and above,
    /// the exposure chosen on the first frame ([`prt_shexp::demo::auto_exposure`]).
    pub fn new(setup: ViewerScene, playing: bool) -> Result<Self, ViewerError> {
        if setup.scene.objects.is_empty() {
            return Err(ViewerError::Invalid("the scene has no objects".into()));
        }
        if setup.spheres.len() != setup.scene.objects.len() {
            return Err(ViewerError::Invalid(format!(
                "{} sphere sets for {} objects",
                setup.spheres.len(),
                setup.scene.objects.len()
            )));
        }
        let shexp = shexp_scene(&setup, 0.0)?;
        let triangles = Arc::new(
            shexp_frame_triangles(&setup.scene)
                .ok_or_else(|| ViewerError::Invalid("the scene has too many vertices".into()))?,
        );
        let method = method_names().iter().position(|n| *n == "hyb").unwrap_or(0);
        let options = ShadeOptions::new(ShadeMethod::Visibility(VisibilityMethod::Unshadowed), 4);
        let first = shexp.shade(0.0, &options)?;
        let (lo, hi) = prt_shexp::demo::framing_bounds(&first, &setup.scene);
        let from = Vec3::new(0.0, 0.6, 1.0).normalize();
        // Framed for a viewport a little narrower than square (the window minus the panel).
        let cam = prt_render::frame_bounds_from((lo, hi), VFOV_DEG, FRAMING_ASPECT, from);
        let colors: Vec<[f32; 3]> = first
            .merged_radiance()
            .iter()
            .map(|c| c.map(|x| x * setup.albedo))
            .collect();
        let exposure = prt_shexp::demo::auto_exposure(&colors);
        let controls = Controls {
            method,
            bands: 4.min(setup.light.n_bands()),
            env_rotation_deg: 0.0,
            yaw: from.x.atan2(from.z),
            pitch: from.y.asin(),
            zoom: 1.0,
            playing,
            time: 0.0,
            show_spheres: false,
            self_visibility: false,
            hierarchy: false,
            exposure,
        };
        Ok(ViewerState {
            target: cam.target,
            base_distance: (cam.eye - cam.target).length(),
            setup,
            shexp,
            shexp_rotation_deg: 0.0,
            selfvis: HashMap::new(),
            controls,
            triangles,
            cached: None,
            generation: 0,
            message: None,
        })
    }

    /// The scene being viewed.
    pub fn scene(&self) -> &ViewerScene {
        &self.setup
    }

    /// The animation period in seconds (0 for a still scene).
    pub fn period(&self) -> f32 {
        self.setup.scene.period
    }

    /// The current method's name.
    pub fn method_name(&self) -> &'static str {
        method_names()[self.controls.method.min(method_names().len() - 1)]
    }

    /// Applies one user input.
    pub fn apply(&mut self, action: Action) {
        self.message = None;
        let c = &mut self.controls;
        match action {
            Action::Method(name) => match method_names().iter().position(|n| *n == name) {
                Some(i) => c.method = i,
                None => self.message = Some(format!("unknown method {name}")),
            },
            Action::Bands(n) => c.bands = n.clamp(2, MAX_BANDS.min(self.setup.light.n_bands())),
            Action::EnvRotation(deg) => {
                c.env_rotation_deg = if deg.is_finite() {
                    deg.rem_euclid(360.0)
                } else {
                    0.0
                }
            }
            Action::Orbit(dx, dy) => {
                c.yaw -= 0.01 * dx;
                c.pitch = (c.pitch + 0.01 * dy).clamp(-85f32.to_radians(), 85f32.to_radians());
            }
            Action::Zoom(delta) => {
                c.zoom = (c.zoom * (-0.002 * delta).exp()).clamp(ZOOM_RANGE.0, ZOOM_RANGE.1)
            }
            Action::Play => c.playing = true,
            Action::Pause => c.playing = false,
            Action::Scrub(t) => c.time = wrap_time(t, self.setup.scene.period),
            Action::ShowSpheres(on) => c.show_spheres = on,
            Action::SelfVisibility(on) => {
                c.self_visibility = on;
                if on {
                    c.hierarchy = false;
                }
            }
            Action::Hierarchy(on) => {
                c.hierarchy = on;
                if on {
                    c.self_visibility = false;
                }
            }
            Action::Exposure(e) => {
                if e.is_finite() {
                    c.exposure = e.clamp(-20.0, 20.0)
                }
            }
        }
    }

    /// Moves the clock by `dt` seconds if playing (wrapping over the period).
    pub fn advance(&mut self, dt: f32) {
        if self.controls.playing && dt.is_finite() {
            self.controls.time = wrap_time(self.controls.time + dt, self.setup.scene.period);
        }
    }

    /// The orbit camera (vertical field of view [`VFOV_DEG`]; the viewport's aspect sets
    /// the horizontal one).
    pub fn camera(&self) -> Camera {
        let c = &self.controls;
        let dir = Vec3::new(
            c.pitch.cos() * c.yaw.sin(),
            c.pitch.sin(),
            c.pitch.cos() * c.yaw.cos(),
        );
        Camera {
            eye: self.target + dir * self.base_distance * c.zoom,
            target: self.target,
            up: Vec3::Y,
            vfov_deg: VFOV_DEG,
        }
    }

    /// The shading options the controls select (self-visibility and hierarchy only with a
    /// SHEXP method).
    pub fn options(&self) -> ShadeOptions {
        let method = prt_shexp::method_by_name(self.method_name())
            .unwrap_or(ShadeMethod::Visibility(VisibilityMethod::Unshadowed));
        let is_shexp = matches!(method, ShadeMethod::Visibility(VisibilityMethod::Shexp(_)));
        ShadeOptions {
            hierarchy: self.controls.hierarchy && is_shexp,
            self_visibility: self.controls.self_visibility && is_shexp,
            ..ShadeOptions::new(method, self.controls.bands)
        }
    }

    /// Counts the frames shaded so far: changes exactly when [`ViewerState::frame`] returns
    /// a new frame.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// The frame of the current controls (shaded again only when they changed).
    pub fn frame(&mut self) -> Result<&Frame, ViewerError> {
        let key = FrameKey {
            t: self.controls.time,
            options: self.options(),
            env_rotation_deg: self.controls.env_rotation_deg,
            show_spheres: self.controls.show_spheres,
        };
        if self.cached.as_ref().is_none_or(|(k, _)| *k != key) {
            let frame = self.shade(&key)?;
            self.cached = Some((key, frame));
            self.generation += 1;
        }
        Ok(&self.cached.as_ref().expect("just set").1)
    }

    fn shade(&mut self, key: &FrameKey) -> Result<Frame, ViewerError> {
        if self.shexp_rotation_deg != key.env_rotation_deg {
            self.shexp = shexp_scene(&self.setup, key.env_rotation_deg)?;
            self.shexp_rotation_deg = key.env_rotation_deg;
            self.bind_bakes(key.options.n_bands)?;
        }
        if key.options.self_visibility {
            self.ensure_bakes(key.options.n_bands)?;
        }
        let shaded = self.shexp.shade(key.t, &key.options)?;
        let colors: Vec<[f32; 3]> = shaded
            .radiance
            .iter()
            .flatten()
            .map(|c| c.map(|x| (x * self.setup.albedo).max(0.0)))
            .collect();
        let positions: Vec<Vec3> = shaded
            .meshes
            .iter()
            .flat_map(|m| m.positions.iter().copied())
            .collect();
        let normals: Vec<Vec3> = shaded
            .meshes
            .iter()
            .flat_map(|m| m.normals.iter().copied())
            .collect();
        let every = |v: &[Vec3]| -> Vec<Vec3> { v.iter().step_by(8).copied().collect() };
        let cull = prt_shexp::cull::cull_stats(
            &prt_shexp::cull::DistanceCull::standard(),
            &every(&positions),
            &every(&normals),
            &shaded.spheres,
        );
        let moving: Vec<Sphere> = shaded
            .spheres
            .iter()
            .zip(&shaded.owners)
            .filter(|(_, o)| !self.setup.scene.objects[**o].motion.is_static())
            .map(|(s, _)| *s)
            .collect();
        Ok(Frame {
            t: key.t,
            stats: FrameStats {
                pose_s: shaded.pose_s,
                shade_s: shaded.shade_s,
                n_receivers: positions.len(),
                n_spheres: shaded.spheres.len(),
                blockers_per_receiver: cull.per_receiver_uncull,
            },
            positions,
            normals,
            colors,
            triangles: self.triangles.clone(),
            spheres: key.show_spheres.then_some(moving),
            options: key.options,
        })
    }

    /// Bakes (once per band count) the self-visibility of every rigid object and binds it.
    fn ensure_bakes(&mut self, n_bands: usize) -> Result<(), ViewerError> {
        if !self.selfvis.contains_key(&n_bands) {
            let ctx = self.shexp.context(n_bands)?;
            let mut bakes = Vec::new();
            for o in &self.setup.scene.objects {
                if !matches!(o.motion, Motion::Rigid(_)) {
                    bakes.push(None);
                    continue;
                }
                let accel = prt_accel_for(&o.mesh)?;
                let config = SelfVisibilityConfig {
                    n_samples: SELF_VISIBILITY_SAMPLES,
                    seed: 11,
                    offset: o.mesh.ray_offset(),
                    ..Default::default()
                };
                bakes.push(Some(bake_self_visibility(
                    &ctx.shexp,
                    &o.mesh.positions,
                    &o.mesh.normals,
                    &accel,
                    &config,
                    &|_, _| {},
                )));
            }
            self.selfvis.insert(n_bands, bakes);
        }
        self.bind_bakes(n_bands)
    }

    fn bind_bakes(&mut self, n_bands: usize) -> Result<(), ViewerError> {
        if let Some(bakes) = self.selfvis.get(&n_bands) {
            for (i, b) in bakes.iter().enumerate() {
                if let Some(b) = b {
                    self.shexp.bind_self_visibility(i, b.clone())?;
                }
            }
        }
        Ok(())
    }
}

fn prt_accel_for(mesh: &prt_scene::TriangleMesh) -> Result<prt_accel::Bvh, ViewerError> {
    prt_accel::Bvh::build(
        &prt_accel::Geometry {
            positions: &mesh.positions,
            triangles: &mesh.triangles,
            spheres: &[],
        },
        prt_accel::Backend::Obvhs,
    )
    .map_err(|e| ViewerError::Invalid(format!("building the self-visibility rays: {e}")))
}

/// The triangles of all objects in object order, offset into the merged vertex list (as
/// `ShadedFrame::merged_mesh`), or `None` past `u32` indices.
fn shexp_frame_triangles(scene: &AnimatedScene) -> Option<Vec<[u32; 3]>> {
    let mut out = Vec::new();
    let mut base: u32 = 0;
    for o in &scene.objects {
        out.extend(o.mesh.triangles.iter().map(|t| t.map(|i| i + base)));
        base = base.checked_add(u32::try_from(o.mesh.positions.len()).ok()?)?;
    }
    Some(out)
}

fn wrap_time(t: f32, period: f32) -> f32 {
    if !t.is_finite() {
        return 0.0;
    }
    if period > 0.0 {
        t.rem_euclid(period)
    } else {
        0.0
    }
}
