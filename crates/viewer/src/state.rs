//! The viewer's state without any window: the scene, the controls, and the frame they
//! give. Every widget of the UI turns into one [`Action`] applied by [`ViewerState::apply`];
//! [`ViewerState::advance`] moves the animation clock; [`ViewerState::frame`] poses the
//! current time and shades it through `prt-gpu` when a device is attached
//! ([`ViewerState::attach_gpu`]) and the options have a GPU path, else with `prt_shexp`
//! on the CPU ([`Frame::shaded_on`] says which, and why), and returns what the raster
//! pipeline (or the CPU reference, [`crate::reference`]) draws. Tests drive it with
//! synthetic actions.

use std::collections::HashMap;
use std::sync::Arc;

use eframe::egui_wgpu::wgpu;
use glam::{Mat3, Vec3};
use prt_geom::Sphere;
use prt_scene::{AnimatedScene, Camera, EnvironmentMap, Motion};
use prt_sh::{MAX_BANDS, ShLight, ShRotation};
use prt_shexp::selfvis::{SelfVisibilityBake, SelfVisibilityConfig, bake_self_visibility};
use prt_shexp::{ShadeMethod, ShadeOptions, ShexpScene, VisibilityMethod};

use crate::ViewerError;

/// A frame shaded on the GPU: exit radiance per vertex (empty when it stayed on the GPU),
/// the radiance buffer when it stayed there, and the adapter's name.
type GpuShaded = (Vec<[f32; 3]>, Option<wgpu::Buffer>, String);

/// The shading methods the viewer offers: the names of [`prt_shexp::METHOD_NAMES`] (OL,
/// HYB, PS*-2, products, AO, unshadowed, …), in that order, then [`CLASSIC_PRT`].
pub fn method_names() -> Vec<&'static str> {
    let mut names: Vec<&'static str> = prt_shexp::METHOD_NAMES.iter().map(|(n, _)| *n).collect();
    names.push(CLASSIC_PRT);
    names
}

/// Classic PRT (Sloan, Kautz and Snyder 2002): each object's shadowed transfer, baked on
/// its rest mesh on first use ([`CLASSIC_PRT_SAMPLES`] rays per vertex), relit per frame
/// with the light rotated into the object's frame (rigid objects; others keep their rest
/// transfer). It shadows an object by itself only: moving blockers cast no shadow, which
/// is what SHEXP adds.
pub const CLASSIC_PRT: &str = "prt-shadowed";

/// Rays per vertex of the viewer's classic PRT bakes.
pub const CLASSIC_PRT_SAMPLES: u32 = 256;

/// Specular weight of the glossy term when a Phong exponent is set ([`Action::Glossy`]):
/// colour = albedo · diffuse + `GLOSSY_KS` · glossy.
pub const GLOSSY_KS: f32 = 0.3;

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
    /// Phong exponent of a glossy layer on every surface (dissertation eq. 3.49,
    /// `prt_shexp::GlossyCubeMap`); 0: diffuse only.
    pub glossy: f32,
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
    /// Set the Phong exponent of the glossy layer (0: none; clamped to 0..=256).
    Glossy(f32),
}

/// Where a frame was shaded.
#[derive(Clone, Debug, PartialEq)]
pub enum ShadedOn {
    /// On the GPU by `prt_gpu::GpuShexp` (the adapter's description).
    Gpu(String),
    /// On the CPU by `prt_shexp`, and why not on the GPU.
    Cpu(String),
}

impl ShadedOn {
    /// The stats panel's line.
    pub fn label(&self) -> String {
        match self {
            ShadedOn::Gpu(adapter) => format!("shading on the GPU (prt-gpu): {adapter}"),
            ShadedOn::Cpu(why) => format!("shading on the CPU (prt_shexp): {why}"),
        }
    }

    /// Whether the GPU shaded the frame.
    pub fn is_gpu(&self) -> bool {
        matches!(self, ShadedOn::Gpu(_))
    }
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
    /// Linear RGB colour of each vertex (empty when [`Frame::gpu_radiance`] holds them).
    pub colors: Vec<[f32; 3]>,
    /// The GPU buffer holding this frame's radiance (`vec4` per vertex; colour =
    /// radiance × albedo), when it was shaded on the GPU and not read back
    /// ([`ViewerState::set_readback`]): the raster pipeline draws it directly.
    pub gpu_radiance: Option<wgpu::Buffer>,
    /// Triangles (indices into `positions`), constant over the animation.
    pub triangles: Arc<Vec<[u32; 3]>>,
    /// The posed blocker spheres of moving objects (for the overlay; `None` when hidden).
    pub spheres: Option<Vec<Sphere>>,
    /// The shading options used.
    pub options: ShadeOptions,
    /// Where it was shaded.
    pub shaded_on: ShadedOn,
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
    gpu: bool,
    classic: bool,
    glossy: f32,
    /// The eye, for glossy frames only (they depend on it).
    eye: Option<[f32; 3]>,
}

/// The GPU shading backend: a device and one SHEXP pipeline per band count, with the
/// environment rotation its tables were uploaded for.
struct GpuBackend {
    ctx: prt_gpu::GpuContext,
    pipes: HashMap<usize, (prt_gpu::GpuShexp, f32)>,
    /// The glossy map each band count's pipeline holds: (exponent, env rotation).
    glossy: HashMap<usize, (f32, f32)>,
    /// Classic PRT relighting per (band count, object).
    transfer: HashMap<(usize, usize), prt_gpu::GpuTransfer>,
}

/// The scene, the controls and the cached current frame.
pub struct ViewerState {
    setup: ViewerScene,
    /// The SHEXP scene of the current environment rotation.
    shexp: ShexpScene,
    shexp_rotation_deg: f32,
    /// Self-visibility bakes by band count, one entry per object (rigid objects only).
    selfvis: HashMap<usize, Vec<Option<SelfVisibilityBake>>>,
    /// Classic PRT bakes by band count, one per object (`None`: no triangles).
    transfer: HashMap<usize, Vec<Option<prt_transfer::TransferBake>>>,
    /// Glossy cube maps on the CPU by band count: (exponent, env rotation, map).
    glossy_maps: HashMap<usize, (f32, f32, prt_shexp::GlossyCubeMap)>,
    /// The controls.
    pub controls: Controls,
    target: Vec3,
    base_distance: f32,
    triangles: Arc<Vec<[u32; 3]>>,
    cached: Option<(FrameKey, Frame)>,
    generation: u64,
    gpu: Option<GpuBackend>,
    readback: bool,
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
            glossy: 0.0,
        };
        Ok(ViewerState {
            target: cam.target,
            base_distance: (cam.eye - cam.target).length(),
            setup,
            shexp,
            shexp_rotation_deg: 0.0,
            selfvis: HashMap::new(),
            transfer: HashMap::new(),
            glossy_maps: HashMap::new(),
            controls,
            triangles,
            cached: None,
            generation: 0,
            gpu: None,
            readback: true,
            message: None,
        })
    }

    /// Shades through `prt-gpu` on `gpu` from now on, where the options have a GPU path
    /// (SHEXP by OL, HYB, PS*-2 or PS* and the per-blocker products, without
    /// self-visibility or hierarchical culling); everything else stays on the CPU.
    pub fn attach_gpu(&mut self, gpu: prt_gpu::GpuContext) {
        self.gpu = Some(GpuBackend {
            ctx: gpu,
            pipes: HashMap::new(),
            glossy: HashMap::new(),
            transfer: HashMap::new(),
        });
    }

    /// Whether GPU-shaded frames are read back into [`Frame::colors`] (the default) or
    /// left on the GPU ([`Frame::gpu_radiance`], for the window's raster pipeline; frames
    /// whose shading mixes terms on the host, glossy and classic PRT, are still read back).
    pub fn set_readback(&mut self, readback: bool) {
        if self.readback != readback {
            self.readback = readback;
            self.cached = None;
        }
    }

    /// Shades on the CPU only from now on.
    pub fn detach_gpu(&mut self) {
        self.gpu = None;
    }

    /// The attached GPU device, if any.
    pub fn gpu(&self) -> Option<&prt_gpu::GpuContext> {
        self.gpu.as_ref().map(|g| &g.ctx)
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
            Action::Orbit(dx, dy) => orbit(&mut c.yaw, &mut c.pitch, dx, dy),
            Action::Zoom(delta) => c.zoom = zoomed(c.zoom, delta),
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
            Action::Glossy(s) => {
                c.glossy = if s.is_finite() {
                    s.clamp(0.0, 256.0)
                } else {
                    0.0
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
        orbit_camera(
            self.target,
            self.base_distance * c.zoom,
            VFOV_DEG,
            c.yaw,
            c.pitch,
        )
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
        let key = self.key(self.gpu.is_some());
        if self.cached.as_ref().is_none_or(|(k, _)| *k != key) {
            let frame = self.shade(&key)?;
            self.cached = Some((key, frame));
            self.generation += 1;
        }
        Ok(&self.cached.as_ref().expect("just set").1)
    }

    /// The current frame shaded on the CPU (`prt_shexp`) whatever the backend, not
    /// cached: the oracle the GPU frame is compared with (the headless reference).
    pub fn frame_on_cpu(&mut self) -> Result<Frame, ViewerError> {
        let key = self.key(false);
        self.shade(&key)
    }

    fn key(&self, gpu: bool) -> FrameKey {
        let classic = self.method_name() == CLASSIC_PRT;
        let glossy = if classic { 0.0 } else { self.controls.glossy };
        FrameKey {
            t: self.controls.time,
            options: self.options(),
            env_rotation_deg: self.controls.env_rotation_deg,
            show_spheres: self.controls.show_spheres,
            gpu,
            classic,
            glossy,
            eye: (glossy > 0.0).then(|| self.camera().eye.to_array()),
        }
    }

    /// Why `options` have no GPU path, if they have none.
    fn no_gpu_path(options: &ShadeOptions) -> Option<String> {
        let ok = match options.method {
            ShadeMethod::Visibility(VisibilityMethod::Shexp(prt_sh::ExpMethod::Exact)) => {
                return Some("the exact exponentiation has no GPU path".into());
            }
            ShadeMethod::Visibility(VisibilityMethod::Shexp(_))
            | ShadeMethod::Visibility(VisibilityMethod::Products) => true,
            _ => false,
        };
        if !ok {
            Some(format!("{} has no GPU path", options.method.label()))
        } else if options.self_visibility {
            Some("self-visibility has no GPU path".into())
        } else if options.hierarchy {
            Some("hierarchical culling has no GPU path".into())
        } else {
            None
        }
    }

    /// Exit radiance per vertex (object order) on the GPU, or why not.
    fn shade_gpu(
        &mut self,
        key: &FrameKey,
        positions: &[Vec3],
        normals: &[Vec3],
        spheres: &[Sphere],
    ) -> Result<GpuShaded, String> {
        if let Some(why) = Self::no_gpu_path(&key.options) {
            return Err(why);
        }
        let glossy_map = if key.glossy > 0.0 {
            Some(self.glossy_map(key)?.clone())
        } else {
            None
        };
        let ctx = self
            .shexp
            .context(key.options.n_bands)
            .map_err(|e| e.to_string())?;
        let gpu = self.gpu.as_mut().ok_or("no GPU device attached")?;
        let bands = key.options.n_bands;
        let pipe = match gpu.pipes.entry(bands) {
            std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::hash_map::Entry::Vacant(e) => e.insert((
                prt_gpu::GpuShexp::new(&gpu.ctx, ctx).map_err(|e| e.to_string())?,
                key.env_rotation_deg,
            )),
        };
        if pipe.1 != key.env_rotation_deg {
            pipe.0
                .set_lighting(&gpu.ctx, ctx)
                .map_err(|e| e.to_string())?;
            pipe.1 = key.env_rotation_deg;
        }
        if let Some(map) = &glossy_map {
            let want = (key.glossy, key.env_rotation_deg);
            if gpu.glossy.get(&bands) != Some(&want) {
                pipe.0
                    .set_glossy(&gpu.ctx, map, prt_shexp::frame::LH_FACE_SIZE)
                    .map_err(|e| e.to_string())?;
                gpu.glossy.insert(bands, want);
            }
        }
        let (method, products) = match key.options.method {
            ShadeMethod::Visibility(VisibilityMethod::Shexp(m)) => (m, false),
            _ => (prt_sh::ExpMethod::Ol, true),
        };
        // Left on the GPU when nothing is mixed on the host and one chunk holds the frame
        // (the radiance buffer keeps the last chunk only).
        let keep = !self.readback && glossy_map.is_none() && positions.len() <= pipe.0.max_chunk();
        let options = prt_gpu::FrameOptions {
            products,
            cull: key.options.cull,
            glossy_eye: key
                .eye
                .filter(|_| glossy_map.is_some())
                .map(Vec3::from_array),
            read_radiance: !keep,
            ..prt_gpu::FrameOptions::new(method)
        };
        let frame = pipe
            .0
            .shade(&gpu.ctx, &options, positions, normals, spheres)
            .map_err(|e| e.to_string())?;
        let albedo = self.setup.albedo;
        let radiance = if glossy_map.is_some() {
            mix_glossy(&frame.radiance, &frame.glossy, albedo)
        } else {
            frame.radiance
        };
        let buffer = keep.then(|| pipe.0.radiance_buffer().cloned()).flatten();
        Ok((radiance, buffer, gpu.ctx.info.name.clone()))
    }

    /// The CPU glossy cube map of the key's band count, exponent and rotation.
    fn glossy_map(&mut self, key: &FrameKey) -> Result<&prt_shexp::GlossyCubeMap, String> {
        let bands = key.options.n_bands;
        let want = (key.glossy, key.env_rotation_deg);
        let stale = self
            .glossy_maps
            .get(&bands)
            .is_none_or(|(s, r, _)| (*s, *r) != want);
        if stale {
            let ctx = self.shexp.context(bands).map_err(|e| e.to_string())?;
            let map = prt_shexp::GlossyCubeMap::for_frame(ctx, key.glossy);
            self.glossy_maps.insert(bands, (want.0, want.1, map));
        }
        Ok(&self.glossy_maps.get(&bands).expect("just made").2)
    }

    /// Glossy frames on the CPU: `prt_shexp::glossy::shade_glossy` on the posed scene.
    fn shade_glossy_cpu(
        &mut self,
        key: &FrameKey,
        positions: &[Vec3],
        normals: &[Vec3],
        spheres: &[Sphere],
    ) -> Result<Vec<[f32; 3]>, ViewerError> {
        let method = match key.options.method {
            ShadeMethod::Visibility(v) => v,
            m => {
                return Err(ViewerError::Invalid(format!(
                    "the glossy layer needs a visibility method, not {}",
                    m.label()
                )));
            }
        };
        let map = self.glossy_map(key).map_err(ViewerError::Invalid)?.clone();
        let ctx = self.shexp.context(key.options.n_bands)?;
        let own;
        let ctx = if key.options.cull.is_some() {
            own = prt_shexp::FrameContext {
                cull: key.options.cull,
                ..ctx.clone()
            };
            &own
        } else {
            ctx
        };
        let mut diffuse = vec![[0.0f32; 3]; positions.len()];
        let mut glossy = vec![[0.0f32; 3]; positions.len()];
        let eye = key.eye.map_or(Vec3::ZERO, Vec3::from_array);
        prt_shexp::glossy::shade_glossy(
            ctx,
            method,
            &map,
            eye,
            positions,
            normals,
            spheres,
            None,
            &mut diffuse,
            &mut glossy,
        );
        Ok(mix_glossy(&diffuse, &glossy, self.setup.albedo))
    }

    /// Classic PRT radiance (albedo 1) per vertex in object order, and where it ran.
    fn shade_classic(&mut self, key: &FrameKey) -> Result<(Vec<[f32; 3]>, ShadedOn), ViewerError> {
        let bands = key.options.n_bands;
        self.ensure_transfer(bands)?;
        let light = self.shexp.context(bands)?.lighting.clone();
        let bakes = self.transfer.get(&bands).expect("just baked");
        let mut out = Vec::new();
        let mut on_gpu = None;
        let mut why = String::from("no GPU device");
        for (i, (o, bake)) in self.setup.scene.objects.iter().zip(bakes).enumerate() {
            let Some(bake) = bake else {
                out.extend(std::iter::repeat_n([0.0; 3], o.mesh.n_vertices()));
                continue;
            };
            // The light in the object's rest frame: R_obj⁻¹ applied to the environment.
            let rotation = o
                .motion
                .rigid_transform(key.t)
                .map(|xf| Mat3::from_quat(xf.to_scale_rotation_translation().1).transpose());
            let local = match rotation {
                Some(r) => prt_transfer::rotate_light(&light, r),
                None => light.clone(),
            };
            let gpu_result = match (&mut self.gpu, key.gpu) {
                (Some(g), true) => {
                    let relit = match g.transfer.entry((bands, i)) {
                        std::collections::hash_map::Entry::Occupied(e) => Ok(e.into_mut()),
                        std::collections::hash_map::Entry::Vacant(e) => {
                            prt_gpu::GpuTransfer::new(&g.ctx, bake).map(|t| e.insert(t))
                        }
                    }
                    .and_then(|t| t.relight(&g.ctx, &local, 1.0));
                    match relit {
                        Ok(r) => {
                            on_gpu = Some(g.ctx.info.name.clone());
                            Some(r)
                        }
                        Err(e) => {
                            why = format!("the GPU failed: {e}");
                            None
                        }
                    }
                }
                (Some(_), false) => {
                    why = "asked for the CPU".into();
                    None
                }
                _ => None,
            };
            out.extend(gpu_result.unwrap_or_else(|| prt_transfer::relight(bake, &local)));
        }
        let on = match on_gpu {
            Some(adapter) if !why.starts_with("the GPU failed") => ShadedOn::Gpu(adapter),
            _ => ShadedOn::Cpu(why),
        };
        Ok((out, on))
    }

    /// Bakes (once per band count) every object's shadowed transfer on its rest mesh.
    fn ensure_transfer(&mut self, n_bands: usize) -> Result<(), ViewerError> {
        if self.transfer.contains_key(&n_bands) {
            return Ok(());
        }
        let mut bakes = Vec::new();
        for o in &self.setup.scene.objects {
            if o.mesh.triangles.is_empty() {
                bakes.push(None);
                continue;
            }
            let accel = prt_accel_for(&o.mesh)?;
            let config = prt_transfer::TransferConfig {
                n_bands,
                kind: prt_transfer::TransferKind::Shadowed,
                n_samples: CLASSIC_PRT_SAMPLES,
                seed: 5,
                albedo: self.setup.albedo,
                ..Default::default()
            };
            bakes.push(Some(prt_transfer::bake_transfer(
                &o.mesh,
                &accel,
                &config,
                &|_, _| {},
            )));
        }
        self.transfer.insert(n_bands, bakes);
        Ok(())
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
        let gpu_path = match (key.gpu, Self::no_gpu_path(&key.options)) {
            (false, _) => Err(if self.gpu.is_some() {
                "asked for the CPU".to_string()
            } else {
                "no GPU device".to_string()
            }),
            (true, Some(why)) => Err(why),
            (true, None) => Ok(()),
        };
        let mut gpu_radiance = None;
        let (shaded, radiance, shaded_on) = if key.classic || key.glossy > 0.0 {
            let t0 = std::time::Instant::now();
            let (meshes, spheres, owners) = self.shexp.pose(key.t);
            let pose_s = t0.elapsed().as_secs_f64();
            let positions: Vec<Vec3> = meshes.iter().flat_map(|m| m.positions.clone()).collect();
            let normals: Vec<Vec3> = meshes.iter().flat_map(|m| m.normals.clone()).collect();
            let t1 = std::time::Instant::now();
            let (radiance, on) = if key.classic {
                self.shade_classic(key)?
            } else {
                match gpu_path {
                    Ok(()) => match self.shade_gpu(key, &positions, &normals, &spheres) {
                        Ok((r, _, adapter)) => (r, ShadedOn::Gpu(adapter)),
                        Err(why) => (
                            self.shade_glossy_cpu(key, &positions, &normals, &spheres)?,
                            ShadedOn::Cpu(format!("the GPU failed: {why}")),
                        ),
                    },
                    Err(why) => (
                        self.shade_glossy_cpu(key, &positions, &normals, &spheres)?,
                        ShadedOn::Cpu(why),
                    ),
                }
            };
            // Glossy colours already carry the albedo; classic PRT radiance is for albedo 1.
            let radiance = if key.classic {
                radiance
            } else {
                radiance
                    .iter()
                    .map(|c| c.map(|x| x / self.setup.albedo.max(1e-6)))
                    .collect()
            };
            let shaded = prt_shexp::ShadedFrame {
                t: key.t,
                meshes,
                radiance: Vec::new(),
                spheres,
                owners,
                pose_s,
                shade_s: t1.elapsed().as_secs_f64(),
            };
            (shaded, radiance, on)
        } else {
            match gpu_path {
                Ok(()) => {
                    let t0 = std::time::Instant::now();
                    let (meshes, spheres, owners) = self.shexp.pose(key.t);
                    let pose_s = t0.elapsed().as_secs_f64();
                    let positions: Vec<Vec3> =
                        meshes.iter().flat_map(|m| m.positions.clone()).collect();
                    let normals: Vec<Vec3> =
                        meshes.iter().flat_map(|m| m.normals.clone()).collect();
                    let t1 = std::time::Instant::now();
                    match self.shade_gpu(key, &positions, &normals, &spheres) {
                        Ok((radiance, buffer, adapter)) => {
                            gpu_radiance = buffer;
                            let shaded = prt_shexp::ShadedFrame {
                                t: key.t,
                                meshes,
                                radiance: Vec::new(),
                                spheres,
                                owners,
                                pose_s,
                                shade_s: t1.elapsed().as_secs_f64(),
                            };
                            (shaded, radiance, ShadedOn::Gpu(adapter))
                        }
                        Err(why) => {
                            let shaded = self.shexp.shade(key.t, &key.options)?;
                            let r = shaded.radiance.iter().flatten().copied().collect();
                            (shaded, r, ShadedOn::Cpu(format!("the GPU failed: {why}")))
                        }
                    }
                }
                Err(why) => {
                    let shaded = self.shexp.shade(key.t, &key.options)?;
                    let r = shaded.radiance.iter().flatten().copied().collect();
                    (shaded, r, ShadedOn::Cpu(why))
                }
            }
        };
        let colors: Vec<[f32; 3]> = radiance
            .iter()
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
            shaded_on,
            gpu_radiance,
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

/// Turns the orbit by a mouse drag of `(dx, dy)` pixels (elevation kept within ±85°).
pub(crate) fn orbit(yaw: &mut f32, pitch: &mut f32, dx: f32, dy: f32) {
    *yaw -= 0.01 * dx;
    *pitch = (*pitch + 0.01 * dy).clamp(-85f32.to_radians(), 85f32.to_radians());
}

/// The zoom after a scroll of `delta` (positive: closer), within [`ZOOM_RANGE`].
pub(crate) fn zoomed(zoom: f32, delta: f32) -> f32 {
    (zoom * (-0.002 * delta).exp()).clamp(ZOOM_RANGE.0, ZOOM_RANGE.1)
}

/// The camera `distance` from `target` at azimuth `yaw` (0: looking along −Z) and
/// elevation `pitch`, +Y up.
pub(crate) fn orbit_camera(
    target: Vec3,
    distance: f32,
    vfov_deg: f32,
    yaw: f32,
    pitch: f32,
) -> Camera {
    let dir = Vec3::new(
        pitch.cos() * yaw.sin(),
        pitch.sin(),
        pitch.cos() * yaw.cos(),
    );
    Camera {
        eye: target + dir * distance,
        target,
        up: Vec3::Y,
        vfov_deg,
    }
}

/// `t` wrapped into `[0, period)` (0 for a still scene or a non-finite time).
pub(crate) fn wrap_time(t: f32, period: f32) -> f32 {
    if !t.is_finite() {
        return 0.0;
    }
    if period > 0.0 {
        t.rem_euclid(period)
    } else {
        0.0
    }
}

/// `albedo · diffuse + GLOSSY_KS · glossy` per receiver.
fn mix_glossy(diffuse: &[[f32; 3]], glossy: &[[f32; 3]], albedo: f32) -> Vec<[f32; 3]> {
    diffuse
        .iter()
        .zip(glossy)
        .map(|(d, g)| std::array::from_fn(|c| albedo * d[c] + GLOSSY_KS * g[c]))
        .collect()
}
