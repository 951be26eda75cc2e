//! The eframe application: a control panel on the left, the 3D viewport in the centre
//! (drawn by [`crate::gpu`] through a paint callback), and the headless screenshot mode.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use eframe::egui;
use eframe::egui_wgpu;

use crate::biscale::{BiscaleAction, BiscaleState, display_rgb, display_rgba, render_size};
use crate::gpu::{ColorSource, DrawData, Resources, ViewportCallback};
use crate::state::{Action, ViewerState, method_names};
use crate::{RunOptions, Screenshot, ViewerContent, ViewerError};

/// Width of the control panel in points.
pub const PANEL_WIDTH: f32 = 270.0;

/// Seconds between headless frames: frame `k` shows time `k · HEADLESS_DT`.
pub const HEADLESS_DT: f32 = 1.0 / 30.0;

struct Headless {
    frames: usize,
    reference: bool,
    requested: bool,
    result: Arc<Mutex<Option<Screenshot>>>,
    arrived: Arc<Mutex<Option<Arc<egui::ColorImage>>>>,
    pending: Option<Screenshot>,
}

/// The geometry last handed to the GPU: (state generation, positions, colours, spheres).
type Uploaded = (
    u64,
    Arc<Vec<glam::Vec3>>,
    ColorSource,
    Arc<Vec<prt_geom::Sphere>>,
);

pub(crate) struct ViewerApp {
    mode: Box<dyn Mode>,
    frame_index: usize,
    last_instant: Option<Instant>,
    frame_ms: f64,
    fps: f64,
    headless: Option<Headless>,
}

/// What differs between the SHEXP and the bi-scale mode: their controls, stats, viewport
/// and screenshot content. The shell ([`ViewerApp`]) keeps the clock and the capture.
trait Mode {
    /// The controls of the left panel.
    fn controls(&mut self, ui: &mut egui::Ui);
    /// The stats under them.
    fn stats(&mut self, ui: &mut egui::Ui, frame_ms: f64, fps: f64);
    /// Draws the central viewport; its pixel rectangle, if it has one.
    fn viewport(&mut self, ui: &mut egui::Ui) -> Option<egui::epaint::ViewportInPixels>;
    /// Sets the animation time (headless frames).
    fn scrub(&mut self, t: f32);
    /// Moves the clock (interactive frames).
    fn advance(&mut self, dt: f32);
    /// The message or error to show, if any.
    fn message(&self) -> Option<String>;
    /// The screenshot of the current frame minus its pixels (filled when the capture
    /// arrives), with the CPU reference of the viewport when `reference` is set.
    fn pending_screenshot(
        &mut self,
        vp: egui::epaint::ViewportInPixels,
        reference: bool,
    ) -> Screenshot;
}

/// The SHEXP mode: per-vertex SHEXP through `prt-gpu` (or the CPU), drawn by [`crate::gpu`].
struct ShexpMode {
    state: ViewerState,
    uploaded: Option<Uploaded>,
    error: Option<String>,
}

impl ViewerApp {
    pub(crate) fn new(
        cc: &eframe::CreationContext<'_>,
        content: ViewerContent,
        options: &RunOptions,
        result: Arc<Mutex<Option<Screenshot>>>,
    ) -> Result<Self, ViewerError> {
        let rs = cc
            .wgpu_render_state
            .as_ref()
            .ok_or_else(|| ViewerError::NoAdapter("eframe has no wgpu render state".into()))?;
        let info = rs.adapter.get_info();
        eprintln!(
            "prt view: adapter {} ({:?}, {:?}), target {:?}",
            info.name, info.device_type, info.backend, rs.target_format
        );
        let mode: Box<dyn Mode> = match content {
            ViewerContent::Shexp(state) => {
                let mut state = *state;
                let resources =
                    Resources::new(&rs.device, &rs.queue, rs.target_format, &state.scene().env);
                rs.renderer.write().callback_resources.insert(resources);
                // SHEXP through prt-gpu on the window's own device (same wgpu crate).
                state.attach_gpu(prt_gpu::GpuContext::from_device(
                    info,
                    rs.device.clone(),
                    rs.queue.clone(),
                ));
                // GPU frames stay on the GPU: the raster pipeline draws prt-gpu's radiance
                // buffer.
                state.set_readback(false);
                Box::new(ShexpMode {
                    state,
                    uploaded: None,
                    error: None,
                })
            }
            ViewerContent::Biscale(state) => Box::new(BiscaleMode {
                state: *state,
                texture: None,
                error: None,
            }),
        };
        Ok(ViewerApp {
            mode,
            frame_index: 0,
            last_instant: None,
            frame_ms: 0.0,
            fps: 0.0,
            headless: options.screenshot_frames.map(|frames| Headless {
                frames: frames.max(1),
                reference: options.reference,
                requested: false,
                result,
                arrived: Arc::new(Mutex::new(None)),
                pending: None,
            }),
        })
    }
}

impl Mode for ShexpMode {
    fn controls(&mut self, ui: &mut egui::Ui) {
        let mut actions = Vec::new();
        let c = self.state.controls.clone();
        ui.heading("prt view");
        ui.label(&self.state.scene().label);
        ui.separator();
        let names = method_names();
        let mut method = c.method;
        egui::ComboBox::from_label("method")
            .selected_text(names[method.min(names.len() - 1)])
            .show_ui(ui, |ui| {
                for (i, n) in names.iter().enumerate() {
                    ui.selectable_value(&mut method, i, *n);
                }
            });
        if method != c.method {
            actions.push(Action::Method(names[method].to_string()));
        }
        let mut bands = c.bands;
        ui.add(egui::Slider::new(&mut bands, 2..=prt_sh::MAX_BANDS).text("bands"));
        if bands != c.bands {
            actions.push(Action::Bands(bands));
        }
        let mut rot = c.env_rotation_deg;
        ui.add(egui::Slider::new(&mut rot, 0.0..=359.0).text("env rotation °"));
        if rot != c.env_rotation_deg {
            actions.push(Action::EnvRotation(rot));
        }
        let mut glossy = c.glossy;
        ui.add(egui::Slider::new(&mut glossy, 0.0..=64.0).text("glossy exponent (0: diffuse)"));
        if glossy != c.glossy {
            actions.push(Action::Glossy(glossy));
        }
        let mut exposure = c.exposure;
        ui.add(egui::Slider::new(&mut exposure, -10.0..=10.0).text("exposure"));
        if exposure != c.exposure {
            actions.push(Action::Exposure(exposure));
        }
        ui.separator();
        let (play, scrub) = clock_controls(ui, c.playing, c.time, self.state.period());
        actions.extend(play.map(|on| if on { Action::Play } else { Action::Pause }));
        actions.extend(scrub.map(Action::Scrub));
        ui.separator();
        for (label, value, make) in [
            (
                "sphere set overlay",
                c.show_spheres,
                Action::ShowSpheres as fn(bool) -> Action,
            ),
            (
                "self-visibility (rigid)",
                c.self_visibility,
                Action::SelfVisibility,
            ),
            ("hierarchical culling", c.hierarchy, Action::Hierarchy),
        ] {
            let mut v = value;
            ui.checkbox(&mut v, label);
            if v != value {
                actions.push(make(v));
            }
        }
        ui.separator();
        ui.label("drag: orbit · scroll: zoom");
        for a in actions {
            self.state.apply(a);
        }
    }

    fn stats(&mut self, ui: &mut egui::Ui, frame_ms: f64, fps: f64) {
        let options = self.state.options();
        let Ok(frame) = self.state.frame() else {
            return;
        };
        let s = frame.stats;
        ui.separator();
        ui.label(format!("frame time {:.1} ms · {:.1} FPS", frame_ms, fps));
        ui.label(format!(
            "shade {:.1} ms · pose {:.1} ms",
            s.shade_s * 1e3,
            s.pose_s * 1e3
        ));
        ui.label(format!(
            "{} receivers · {} spheres",
            s.n_receivers, s.n_spheres
        ));
        ui.label(format!(
            "blockers per receiver {:.1}",
            s.blockers_per_receiver
        ));
        ui.label(format!("shading: {}", options.method.label()));
        let on = frame.shaded_on.clone();
        if on.is_gpu() {
            ui.label(on.label());
        } else {
            ui.colored_label(egui::Color32::from_rgb(255, 190, 90), on.label());
        }
    }

    fn viewport(&mut self, ui: &mut egui::Ui) -> Option<egui::epaint::ViewportInPixels> {
        let (rect, input) = viewport_input(ui);
        if let Some((dx, dy)) = input.drag {
            self.state.apply(Action::Orbit(dx, dy));
        }
        if let Some(scroll) = input.scroll {
            self.state.apply(Action::Zoom(scroll));
        }
        let vp = input.pixels?;
        let aspect = vp.width_px as f32 / vp.height_px as f32;
        let camera = self.state.camera();
        let (rot, exposure) = (
            self.state.controls.env_rotation_deg,
            self.state.controls.exposure,
        );
        let frame = match self.state.frame() {
            Ok(f) => f.clone(),
            Err(e) => {
                self.error = Some(e.to_string());
                return None;
            }
        };
        let generation = self.state.generation();
        if self.uploaded.as_ref().is_none_or(|u| u.0 != generation) {
            let colors = match frame.gpu_radiance {
                Some(buffer) => ColorSource::Gpu {
                    buffer,
                    scale: self.state.scene().albedo,
                },
                None => ColorSource::Host(Arc::new(frame.colors)),
            };
            self.uploaded = Some((
                generation,
                Arc::new(frame.positions),
                colors,
                Arc::new(frame.spheres.unwrap_or_default()),
            ));
        }
        let (version, positions, colors, spheres) = self.uploaded.clone()?;
        let data = DrawData {
            version,
            positions,
            colors,
            triangles: frame.triangles.clone(),
            spheres,
            camera,
            aspect,
            env_rotation_deg: rot,
            exposure,
        };
        ui.painter().add(egui_wgpu::Callback::new_paint_callback(
            rect,
            ViewportCallback(data),
        ));
        Some(vp)
    }

    fn scrub(&mut self, t: f32) {
        self.state.apply(Action::Scrub(t));
    }

    fn advance(&mut self, dt: f32) {
        self.state.advance(dt);
    }

    fn message(&self) -> Option<String> {
        self.state.message.clone().or(self.error.clone())
    }

    fn pending_screenshot(
        &mut self,
        vp: egui::epaint::ViewportInPixels,
        reference: bool,
    ) -> Screenshot {
        let (w, hgt) = (vp.width_px as u32, vp.height_px as u32);
        let camera = self.state.camera();
        let (rot, exposure) = (
            self.state.controls.env_rotation_deg,
            self.state.controls.exposure,
        );
        let env = self.state.scene().env.clone();
        let frame = self.state.frame().ok().cloned();
        // The reference shades the same frame on the CPU (prt_shexp), the oracle of the
        // GPU shading the window shows.
        let cpu_frame = if reference {
            self.state.frame_on_cpu().ok()
        } else {
            None
        };
        if let Some(f) = &frame {
            eprintln!("prt view: {}", f.shaded_on.label());
        }
        let reference = cpu_frame.map(|f| {
            crate::reference::to_srgb8(&crate::reference::render_reference(
                &f, &env, &camera, w, hgt, rot, exposure,
            ))
        });
        Screenshot {
            width: 0,
            height: 0,
            rgba: Vec::new(),
            viewport: [vp.left_px as u32, vp.top_px as u32, w, hgt],
            time: frame.as_ref().map_or(0.0, |f| f.t),
            reference_rgb: reference,
        }
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let now = Instant::now();
        if let Some(prev) = self.last_instant {
            let dt = now.duration_since(prev).as_secs_f64();
            self.frame_ms = 1e3 * dt;
            self.fps = if self.fps == 0.0 {
                1.0 / dt.max(1e-6)
            } else {
                0.9 * self.fps + 0.1 / dt.max(1e-6)
            };
            if self.headless.is_none() {
                self.mode.advance(dt as f32);
            }
        }
        self.last_instant = Some(now);
        if let Some(h) = &self.headless {
            // Frame k shows time k · HEADLESS_DT; after the last one the state stays put.
            let k = self.frame_index.min(h.frames - 1);
            self.mode.scrub(k as f32 * HEADLESS_DT);
        }
        let (frame_ms, fps) = (self.frame_ms, self.fps);
        egui::Panel::left("controls")
            .exact_size(PANEL_WIDTH)
            .resizable(false)
            .show(ui, |ui| {
                self.mode.controls(ui);
                self.mode.stats(ui, frame_ms, fps);
                if let Some(m) = self.mode.message() {
                    ui.colored_label(egui::Color32::LIGHT_RED, m);
                }
            });
        let vp = egui::CentralPanel::no_frame()
            .show(ui, |ui| self.mode.viewport(ui))
            .inner;
        let ctx = ui.ctx().clone();
        self.headless_step(&ctx, vp);
        self.frame_index += 1;
        ctx.request_repaint();
    }
}

impl ViewerApp {
    fn headless_step(&mut self, ctx: &egui::Context, vp: Option<egui::epaint::ViewportInPixels>) {
        let Some(h) = &mut self.headless else {
            return;
        };
        let arrived = h.arrived.lock().map(|mut a| a.take()).unwrap_or(None);
        if let Some(image) = arrived {
            if let Some(mut shot) = h.pending.take() {
                shot.width = image.size[0] as u32;
                shot.height = image.size[1] as u32;
                shot.rgba = image.as_raw().to_vec();
                if let Ok(mut r) = h.result.lock() {
                    *r = Some(shot);
                }
            }
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            return;
        }
        if h.requested || self.frame_index + 1 < h.frames {
            return;
        }
        let Some(vp) = vp else {
            return;
        };
        h.requested = true;
        let reference = h.reference;
        let shot = self.mode.pending_screenshot(vp, reference);
        let Some(h) = &mut self.headless else {
            return;
        };
        h.pending = Some(shot);
        let arrived = h.arrived.clone();
        let ctx2 = ctx.clone();
        ctx.request_screenshot(move |image| {
            if let Ok(mut a) = arrived.lock() {
                *a = Some(image);
            }
            ctx2.request_repaint();
        });
    }
}

/// The bi-scale mode: per-pixel bi-scale frames from `prt_biscale` on the CPU, shown as a
/// texture (nearest filtering when the frame has the viewport's size, as in headless mode).
struct BiscaleMode {
    state: BiscaleState,
    /// The texture shown: (frame generation, exposure it was tone-mapped with, texture).
    texture: Option<(u64, f32, egui::TextureHandle)>,
    error: Option<String>,
}

/// The shading paths in the order the panel offers them, with their labels.
const PATHS: [(prt_biscale::frame::ShadePath, &str); 3] = [
    (prt_biscale::frame::ShadePath::Lobes, "ZH lobes (eq. 4.5)"),
    (
        prt_biscale::frame::ShadePath::NormalMap,
        "normal map (eq. 4.6)",
    ),
    (
        prt_biscale::frame::ShadePath::RttRotation,
        "full RTT rotation (slow)",
    ),
];

impl Mode for BiscaleMode {
    fn controls(&mut self, ui: &mut egui::Ui) {
        let mut actions = Vec::new();
        let c = self.state.controls.clone();
        ui.heading("prt view: bi-scale");
        ui.label(&self.state.view().label);
        ui.separator();
        let mut material = c.material;
        egui::ComboBox::from_label("material")
            .selected_text(self.state.material_label(material))
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut material, None, self.state.material_label(None));
                for k in 0..self.state.view().material_labels.len() {
                    ui.selectable_value(&mut material, Some(k), self.state.material_label(Some(k)));
                }
            });
        if material != c.material {
            actions.push(BiscaleAction::Material(material));
        }
        let mut lobes = c.lobes;
        ui.add(egui::Slider::new(&mut lobes, 1..=self.state.max_lobes()).text("ZH lobes"));
        if lobes != c.lobes {
            actions.push(BiscaleAction::Lobes(lobes));
        }
        let mut shadows = c.macro_shadows;
        ui.checkbox(&mut shadows, "macro shadows (SHEXP)");
        if shadows != c.macro_shadows {
            actions.push(BiscaleAction::MacroShadows(shadows));
        }
        let mut path = c.path;
        let label = PATHS
            .iter()
            .find(|(p, _)| *p == path)
            .map_or("", |(_, l)| *l);
        egui::ComboBox::from_label("shading")
            .selected_text(label)
            .show_ui(ui, |ui| {
                for (p, l) in PATHS {
                    ui.selectable_value(&mut path, p, l);
                }
            });
        if path != c.path {
            actions.push(BiscaleAction::Path(path));
        }
        let mut exposure = c.exposure;
        ui.add(egui::Slider::new(&mut exposure, -10.0..=10.0).text("exposure"));
        if exposure != c.exposure {
            actions.push(BiscaleAction::Exposure(exposure));
        }
        ui.separator();
        let (play, scrub) = clock_controls(ui, c.playing, c.time, self.state.period());
        actions.extend(play.map(|on| {
            if on {
                BiscaleAction::Play
            } else {
                BiscaleAction::Pause
            }
        }));
        actions.extend(scrub.map(BiscaleAction::Scrub));
        ui.separator();
        ui.label("drag: orbit · scroll: zoom");
        for a in actions {
            self.state.apply(a);
        }
    }

    fn stats(&mut self, ui: &mut egui::Ui, frame_ms: f64, fps: f64) {
        let Some((_, _, tex)) = &self.texture else {
            return;
        };
        let size = tex.size();
        // The frame the texture shows is the cached one (same generation).
        let ms = self
            .state
            .last_frame()
            .map(|f| (f.ms, f.n_vertices, f.n_spheres));
        ui.separator();
        ui.label(format!("frame time {frame_ms:.1} ms · {fps:.1} FPS"));
        if let Some((ms, nv, ns)) = ms {
            ui.label(format!(
                "pose {:.1} · vertex {:.1} · raster {:.1} · shade {:.1} ms",
                ms.pose, ms.vertex, ms.raster, ms.shade
            ));
            ui.label(format!("{nv} vertices · {ns} blocker spheres"));
        }
        ui.label(format!("{} × {} pixels", size[0], size[1]));
        ui.label(format!(
            "shading on the CPU (prt_biscale::render, {} threads)",
            cpu_threads()
        ));
    }

    fn viewport(&mut self, ui: &mut egui::Ui) -> Option<egui::epaint::ViewportInPixels> {
        let (rect, input) = viewport_input(ui);
        if let Some((dx, dy)) = input.drag {
            self.state.apply(BiscaleAction::Orbit(dx, dy));
        }
        if let Some(scroll) = input.scroll {
            self.state.apply(BiscaleAction::Zoom(scroll));
        }
        let vp = input.pixels?;
        let (w, h) = (vp.width_px as u32, vp.height_px as u32);
        let exposure = self.state.controls.exposure;
        if let Err(e) = self.state.frame(w, h) {
            self.error = Some(e.to_string());
            return None;
        }
        let generation = self.state.generation();
        let frame = self.state.last_frame()?;
        let stale = self
            .texture
            .as_ref()
            .is_none_or(|(g, e, _)| *g != generation || *e != exposure);
        if stale {
            let (fw, fh) = (frame.image.width as usize, frame.image.height as usize);
            let image = egui::ColorImage::from_rgba_unmultiplied(
                [fw, fh],
                &display_rgba(&frame.image, exposure),
            );
            let options = if render_size(w, h) == (w, h) {
                egui::TextureOptions::NEAREST
            } else {
                egui::TextureOptions::LINEAR
            };
            match &mut self.texture {
                Some((g, e, tex)) => {
                    tex.set(image, options);
                    (*g, *e) = (generation, exposure);
                }
                None => {
                    let tex = ui.ctx().load_texture("biscale-frame", image, options);
                    self.texture = Some((generation, exposure, tex));
                }
            }
        }
        let (_, _, tex) = self.texture.as_ref()?;
        let uv = egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0));
        ui.painter().image(tex.id(), rect, uv, egui::Color32::WHITE);
        Some(vp)
    }

    fn scrub(&mut self, t: f32) {
        self.state.apply(BiscaleAction::Scrub(t));
    }

    fn advance(&mut self, dt: f32) {
        self.state.advance(dt);
    }

    fn message(&self) -> Option<String> {
        self.state.message.clone().or(self.error.clone())
    }

    fn pending_screenshot(
        &mut self,
        vp: egui::epaint::ViewportInPixels,
        reference: bool,
    ) -> Screenshot {
        let (w, h) = (vp.width_px as u32, vp.height_px as u32);
        let exposure = self.state.controls.exposure;
        let t = self.state.controls.time;
        // The reference renders the same frame by the general-purpose path of
        // prt_biscale (prt_render's rasterizer, shade_pixel per pixel), at the same size.
        // Only at the viewport's own size (a larger viewport shows the frame scaled up).
        let reference_rgb = if reference && render_size(w, h) == (w, h) {
            self.state
                .frame_reference(w, h)
                .ok()
                .map(|f| display_rgb(&f.image, exposure))
        } else {
            None
        };
        eprintln!("prt view: bi-scale frame shaded on the CPU (prt_biscale::render)");
        Screenshot {
            width: 0,
            height: 0,
            rgba: Vec::new(),
            viewport: [vp.left_px as u32, vp.top_px as u32, w, h],
            time: t,
            reference_rgb,
        }
    }
}

/// Hardware threads: the size of rayon's global pool, which the CPU frames run on.
fn cpu_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The panel's clock row: play / pause and, for an animated scene, the time slider.
/// Returns the new playing state if the button was pressed, the new time if scrubbed.
fn clock_controls(
    ui: &mut egui::Ui,
    playing: bool,
    time: f32,
    period: f32,
) -> (Option<bool>, Option<f32>) {
    let mut play = None;
    ui.horizontal(|ui| {
        if ui.button(if playing { "pause" } else { "play" }).clicked() {
            play = Some(!playing);
        }
        ui.label(format!("t = {time:.2} s"));
    });
    let mut scrub = None;
    if period > 0.0 {
        let mut t = time;
        ui.add(egui::Slider::new(&mut t, 0.0..=period).text("time (s)"));
        if t != time {
            scrub = Some(t);
        }
    }
    (play, scrub)
}

/// What the mouse did over the viewport this frame, and where it lies in pixels.
struct ViewportInput {
    /// A drag of `(dx, dy)` points (orbit).
    drag: Option<(f32, f32)>,
    /// A scroll while hovered (zoom).
    scroll: Option<f32>,
    /// The viewport in pixels; `None` when it is empty.
    pixels: Option<egui::epaint::ViewportInPixels>,
}

/// Claims the whole central area for the 3D viewport and reads its mouse input.
fn viewport_input(ui: &mut egui::Ui) -> (egui::Rect, ViewportInput) {
    let rect = ui.max_rect();
    let response = ui.allocate_rect(rect, egui::Sense::drag());
    let d = response.drag_delta();
    let drag = (d != egui::Vec2::ZERO).then_some((d.x, d.y));
    let scroll = response
        .hovered()
        .then(|| ui.input(|i| i.smooth_scroll_delta.y))
        .filter(|s| *s != 0.0);
    let ppp = ui.ctx().pixels_per_point();
    let screen = ui.ctx().content_rect();
    let screen_px = [
        (screen.width() * ppp).round() as u32,
        (screen.height() * ppp).round() as u32,
    ];
    let vp = egui::epaint::ViewportInPixels::from_points(&rect, ppp, screen_px);
    let pixels = (vp.width_px > 0 && vp.height_px > 0).then_some(vp);
    (
        rect,
        ViewportInput {
            drag,
            scroll,
            pixels,
        },
    )
}
