//! The viewer's bi-scale mode (dissertation §4.2, SHEXP + LDPRT) without any window: a
//! deforming receiver with BTF materials, shaded per pixel by `prt_biscale`'s frame driver
//! ([`prt_biscale::pipeline::Pipeline`], the same one `prt biscale` and `prt bench biscale`
//! run), and the controls the issue asks for: the material (one of them on the whole
//! receiver, or all in bands), the lobe count (the first `N` ZH lobes of each fit, their
//! coefficients re-solved), macro-scale SHEXP shadows on or off, and the shading path
//! (eq. 4.5 lobes, eq. 4.6 normal map, full RTT rotation). Orbit, zoom, play, scrub and
//! exposure work as in the SHEXP mode.
//!
//! Each frame is rendered on the CPU by `prt_biscale::render` (per-vertex SHEXP on SIMD
//! lanes, the fast rasteriser, eq. 4.5 on 8-pixel packets) at the viewport's size, capped
//! at [`MAX_RENDER_PIXELS`], tone-mapped like `prt biscale`'s PNGs and drawn as a texture.
//! [`BiscaleState::frame_reference`] renders the same frame by the general-purpose path
//! (`prt_render::rasterize` and `frame::shade_pixel` per pixel): the oracle of the
//! screenshot test.

use glam::Vec3;
use prt_biscale::frame::ShadePath;
use prt_biscale::pipeline::{MaterialLayout, Pipeline, StageMs, auto_exposure};
use prt_scene::{Camera, RgbImage};

use crate::ViewerError;
use crate::state::{orbit, orbit_camera, wrap_time, zoomed};

/// The largest frame rendered, in pixels (800 × 600: 1.6 times the 640 × 480 of the
/// dissertation's frame rates, so the default window's viewport is rendered at its own
/// size); a larger viewport shows the frame scaled up.
pub const MAX_RENDER_PIXELS: u64 = 800 * 600;

/// White point of the tone curve, as in `prt biscale`.
pub const WHITE: f32 = 4.0;

/// A bi-scale scene ready to view: the frame driver and the names of its materials.
pub struct BiscaleView {
    /// The frame driver (scene, materials with their full lobe fits, lighting).
    pub pipeline: Pipeline,
    /// One label per material of the pipeline.
    pub material_labels: Vec<String>,
    /// A label for the window title and the stats panel.
    pub label: String,
}

/// The controls' values in bi-scale mode.
#[derive(Clone, Debug, PartialEq)]
pub struct BiscaleControls {
    /// `None`: every material, in bands across the receiver; `Some(k)`: material `k` only.
    pub material: Option<usize>,
    /// ZH lobes per texel, 1 to the fits' count.
    pub lobes: usize,
    /// SHEXP shadows of the blocker spheres.
    pub macro_shadows: bool,
    /// The per-pixel shading path.
    pub path: ShadePath,
    /// Camera azimuth about the target, radians.
    pub yaw: f32,
    /// Camera elevation, radians, within ±85°.
    pub pitch: f32,
    /// Camera distance relative to the initial framing distance
    /// ([`crate::state::ZOOM_RANGE`]).
    pub zoom: f32,
    /// Whether the animation clock runs.
    pub playing: bool,
    /// Animation time, seconds in `[0, period)`.
    pub time: f32,
    /// Exposure in stops before tone mapping.
    pub exposure: f32,
}

/// One user input in bi-scale mode.
#[derive(Clone, Debug, PartialEq)]
pub enum BiscaleAction {
    /// Show one material on the whole receiver (`Some(k)`) or all of them in bands.
    Material(Option<usize>),
    /// Shade with this many lobes (clamped to 1..=the fits' count).
    Lobes(usize),
    /// Macro-scale SHEXP shadows on or off.
    MacroShadows(bool),
    /// Select the shading path.
    Path(ShadePath),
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
    /// Set the exposure in stops.
    Exposure(f32),
}

/// What a bi-scale frame depends on.
#[derive(Clone, Debug, PartialEq)]
struct FrameKey {
    t: f32,
    material: Option<usize>,
    lobes: usize,
    macro_shadows: bool,
    path: ShadePath,
    camera: Camera,
    size: (u32, u32),
}

/// One rendered bi-scale frame.
#[derive(Clone, Debug)]
pub struct BiscaleFrame {
    /// Animation time, seconds.
    pub t: f32,
    /// Linear radiance, `width × height`, top row first.
    pub image: RgbImage,
    /// The camera it was rendered with.
    pub camera: Camera,
    /// Stage timings (pose, per-vertex SHEXP, raster, shade), milliseconds.
    pub ms: StageMs,
    /// Receiver vertices lit per vertex.
    pub n_vertices: usize,
    /// Blocker spheres (0 with macro shadows off).
    pub n_spheres: usize,
}

/// The bi-scale scene, its controls and the cached current frame.
pub struct BiscaleState {
    view: BiscaleView,
    /// The controls.
    pub controls: BiscaleControls,
    target: Vec3,
    base_distance: f32,
    vfov_deg: f32,
    cached: Option<(FrameKey, BiscaleFrame)>,
    generation: u64,
    /// Messages for the UI.
    pub message: Option<String>,
}

impl std::fmt::Debug for BiscaleState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BiscaleState")
            .field("label", &self.view.label)
            .field("controls", &self.controls)
            .finish_non_exhaustive()
    }
}

/// The render size for a `width × height` viewport: the same aspect, at most
/// [`MAX_RENDER_PIXELS`], at least 1 × 1.
pub fn render_size(width: u32, height: u32) -> (u32, u32) {
    let (w, h) = (width.max(1), height.max(1));
    let area = u64::from(w) * u64::from(h);
    if area <= MAX_RENDER_PIXELS {
        return (w, h);
    }
    let s = (MAX_RENDER_PIXELS as f64 / area as f64).sqrt();
    (
        ((f64::from(w) * s).floor() as u32).max(1),
        ((f64::from(h) * s).floor() as u32).max(1),
    )
}

/// The tone-mapped 8-bit sRGB RGB bytes of a linear image, as `prt biscale` writes its
/// PNGs.
pub fn display_rgb(image: &RgbImage, exposure: f32) -> Vec<u8> {
    prt_render::to_srgb8(&prt_render::tone_map(image, exposure, WHITE), 0.0)
}

/// [`display_rgb`] with an opaque alpha channel (what the window's texture holds).
pub fn display_rgba(image: &RgbImage, exposure: f32) -> Vec<u8> {
    let rgb = display_rgb(image, exposure);
    let mut out = Vec::with_capacity(rgb.len() / 3 * 4);
    for p in rgb.chunks_exact(3) {
        out.extend_from_slice(&[p[0], p[1], p[2], 255]);
    }
    out
}

impl BiscaleState {
    /// A freshly opened bi-scale view: every material in bands, all lobes, macro shadows
    /// on, the lobe path, the camera of `prt biscale` (framing frame 0), the exposure of
    /// `prt biscale` (95th percentile of frame 0 at 0.9).
    pub fn new(view: BiscaleView, playing: bool) -> Result<Self, ViewerError> {
        if view.material_labels.len() != view.pipeline.materials.len() {
            return Err(ViewerError::Invalid(format!(
                "{} material labels for {} materials",
                view.material_labels.len(),
                view.pipeline.materials.len()
            )));
        }
        let (w, h) = (320, 240);
        let mut lit = view.pipeline.light_frame(0.0);
        let camera = view.pipeline.camera(&lit, w, h);
        let image = view
            .pipeline
            .render(&mut lit, ShadePath::Lobes, &camera, w, h);
        let exposure = auto_exposure(&image.texels);
        let offset = camera.eye - camera.target;
        let base_distance = offset.length().max(1e-6);
        let dir = offset / base_distance;
        let controls = BiscaleControls {
            material: None,
            lobes: view.pipeline.lobes(),
            macro_shadows: true,
            path: ShadePath::Lobes,
            yaw: dir.x.atan2(dir.z),
            pitch: dir.y.clamp(-1.0, 1.0).asin(),
            zoom: 1.0,
            playing,
            time: 0.0,
            exposure,
        };
        Ok(BiscaleState {
            target: camera.target,
            base_distance,
            vfov_deg: camera.vfov_deg,
            view,
            controls,
            cached: None,
            generation: 0,
            message: None,
        })
    }

    /// The scene.
    pub fn view(&self) -> &BiscaleView {
        &self.view
    }

    /// The animation period in seconds.
    pub fn period(&self) -> f32 {
        self.view.pipeline.scene.period()
    }

    /// The most lobes the materials offer.
    pub fn max_lobes(&self) -> usize {
        self.view.pipeline.max_lobes()
    }

    /// Applies one user input.
    pub fn apply(&mut self, action: BiscaleAction) {
        self.message = None;
        let max_lobes = self.max_lobes();
        let n_materials = self.view.pipeline.materials.len();
        let period = self.period();
        let c = &mut self.controls;
        match action {
            BiscaleAction::Material(m) => match m {
                Some(k) if k >= n_materials => {
                    self.message = Some(format!("material {k}: there are {n_materials}"))
                }
                _ => c.material = m,
            },
            BiscaleAction::Lobes(n) => c.lobes = n.clamp(1, max_lobes),
            BiscaleAction::MacroShadows(on) => c.macro_shadows = on,
            BiscaleAction::Path(p) => c.path = p,
            BiscaleAction::Orbit(dx, dy) => orbit(&mut c.yaw, &mut c.pitch, dx, dy),
            BiscaleAction::Zoom(delta) => c.zoom = zoomed(c.zoom, delta),
            BiscaleAction::Play => c.playing = true,
            BiscaleAction::Pause => c.playing = false,
            BiscaleAction::Scrub(t) => c.time = wrap_time(t, period),
            BiscaleAction::Exposure(e) => {
                if e.is_finite() {
                    c.exposure = e.clamp(-20.0, 20.0)
                }
            }
        }
    }

    /// Moves the clock by `dt` seconds if playing.
    pub fn advance(&mut self, dt: f32) {
        if self.controls.playing && dt.is_finite() {
            self.controls.time = wrap_time(self.controls.time + dt, self.period());
        }
    }

    /// The orbit camera.
    pub fn camera(&self) -> Camera {
        let c = &self.controls;
        orbit_camera(
            self.target,
            self.base_distance * c.zoom,
            self.vfov_deg,
            c.yaw,
            c.pitch,
        )
    }

    /// Counts the frames rendered so far: changes exactly when [`BiscaleState::frame`]
    /// returns a new frame.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    fn key(&self, width: u32, height: u32) -> FrameKey {
        let c = &self.controls;
        FrameKey {
            t: c.time,
            material: c.material,
            lobes: c.lobes,
            macro_shadows: c.macro_shadows,
            path: c.path,
            camera: self.camera(),
            size: render_size(width, height),
        }
    }

    /// Sets the pipeline's switches to the key's.
    fn configure(&mut self, key: &FrameKey) -> Result<(), ViewerError> {
        let p = &mut self.view.pipeline;
        let invalid = |e: prt_biscale::pipeline::PipelineError| ViewerError::Invalid(e.to_string());
        p.assign_materials(match key.material {
            None => MaterialLayout::Bands,
            Some(k) => MaterialLayout::Single(k),
        })
        .map_err(invalid)?;
        if p.lobes() != key.lobes {
            p.set_lobes(key.lobes).map_err(invalid)?;
        }
        p.macro_shadows = key.macro_shadows;
        Ok(())
    }

    fn render(&mut self, key: &FrameKey, reference: bool) -> Result<BiscaleFrame, ViewerError> {
        self.configure(key)?;
        let p = &self.view.pipeline;
        let (w, h) = key.size;
        let mut lit = p.light_frame_with(key.t, reference);
        let image = if reference {
            p.render_reference(&mut lit, key.path, &key.camera, w, h)
        } else {
            p.render(&mut lit, key.path, &key.camera, w, h)
        };
        Ok(BiscaleFrame {
            t: key.t,
            image,
            camera: key.camera,
            ms: lit.ms,
            n_vertices: lit.posed.receiver.positions.len(),
            n_spheres: if key.macro_shadows {
                lit.posed.spheres.len()
            } else {
                0
            },
        })
    }

    /// The frame of the current controls for a `width × height` viewport (rendered at
    /// [`render_size`]), rendered again only when something it depends on changed.
    pub fn frame(&mut self, width: u32, height: u32) -> Result<&BiscaleFrame, ViewerError> {
        let key = self.key(width, height);
        if self.cached.as_ref().is_none_or(|(k, _)| *k != key) {
            let frame = self.render(&key, false)?;
            self.cached = Some((key, frame));
            self.generation += 1;
        }
        Ok(&self.cached.as_ref().expect("just set").1)
    }

    /// The frame [`BiscaleState::frame`] returned last, if any.
    pub fn last_frame(&self) -> Option<&BiscaleFrame> {
        self.cached.as_ref().map(|(_, f)| f)
    }

    /// The current frame by the general-purpose path (per-vertex SHEXP by
    /// `frame::shexp_visibility`, `prt_render::rasterize`, `frame::shade_pixel` per pixel),
    /// not cached: the oracle the window's frame is compared with.
    pub fn frame_reference(
        &mut self,
        width: u32,
        height: u32,
    ) -> Result<BiscaleFrame, ViewerError> {
        let key = self.key(width, height);
        self.render(&key, true)
    }

    /// The name of material `k` (or of the banded layout).
    pub fn material_label(&self, material: Option<usize>) -> String {
        match material {
            None => "all, in bands".into(),
            Some(k) => self
                .view
                .material_labels
                .get(k)
                .cloned()
                .unwrap_or_else(|| format!("material {k}")),
        }
    }
}
