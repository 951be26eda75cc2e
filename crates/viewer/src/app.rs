//! The eframe application: a control panel on the left, the 3D viewport in the centre
//! (drawn by [`crate::gpu`] through a paint callback), and the headless screenshot mode.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use eframe::egui;
use eframe::egui_wgpu;

use crate::gpu::{ColorSource, DrawData, Resources, ViewportCallback};
use crate::state::{Action, ViewerState, method_names};
use crate::{RunOptions, Screenshot, ViewerError};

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
    state: ViewerState,
    frame_index: usize,
    uploaded: Option<Uploaded>,
    last_instant: Option<Instant>,
    frame_ms: f64,
    fps: f64,
    headless: Option<Headless>,
    error: Option<String>,
}

impl ViewerApp {
    pub(crate) fn new(
        cc: &eframe::CreationContext<'_>,
        state: ViewerState,
        options: &RunOptions,
        result: Arc<Mutex<Option<Screenshot>>>,
    ) -> Result<Self, ViewerError> {
        let rs = cc
            .wgpu_render_state
            .as_ref()
            .ok_or_else(|| ViewerError::NoAdapter("eframe has no wgpu render state".into()))?;
        let resources = Resources::new(&rs.device, &rs.queue, rs.target_format, &state.scene().env);
        rs.renderer.write().callback_resources.insert(resources);
        let info = rs.adapter.get_info();
        eprintln!(
            "prt view: adapter {} ({:?}, {:?}), target {:?}",
            info.name, info.device_type, info.backend, rs.target_format
        );
        let mut state = state;
        // SHEXP through prt-gpu on the window's own device (same wgpu crate).
        state.attach_gpu(prt_gpu::GpuContext::from_device(
            info,
            rs.device.clone(),
            rs.queue.clone(),
        ));
        // GPU frames stay on the GPU: the raster pipeline draws prt-gpu's radiance buffer.
        state.set_readback(false);
        Ok(ViewerApp {
            state,
            frame_index: 0,
            uploaded: None,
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
            error: None,
        })
    }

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
        ui.horizontal(|ui| {
            if ui
                .button(if c.playing { "pause" } else { "play" })
                .clicked()
            {
                actions.push(if c.playing {
                    Action::Pause
                } else {
                    Action::Play
                });
            }
            ui.label(format!("t = {:.2} s", c.time));
        });
        let period = self.state.period();
        if period > 0.0 {
            let mut t = c.time;
            ui.add(egui::Slider::new(&mut t, 0.0..=period).text("time (s)"));
            if t != c.time {
                actions.push(Action::Scrub(t));
            }
        }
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

    fn stats(&mut self, ui: &mut egui::Ui) {
        let options = self.state.options();
        let Ok(frame) = self.state.frame() else {
            return;
        };
        let s = frame.stats;
        ui.separator();
        ui.label(format!(
            "frame time {:.1} ms · {:.1} FPS",
            self.frame_ms, self.fps
        ));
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
        let rect = ui.max_rect();
        let response = ui.allocate_rect(rect, egui::Sense::drag());
        let drag = response.drag_delta();
        if drag != egui::Vec2::ZERO {
            self.state.apply(Action::Orbit(drag.x, drag.y));
        }
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.state.apply(Action::Zoom(scroll));
            }
        }
        let ppp = ui.ctx().pixels_per_point();
        let screen = ui.ctx().content_rect();
        let screen_px = [
            (screen.width() * ppp).round() as u32,
            (screen.height() * ppp).round() as u32,
        ];
        let vp = egui::epaint::ViewportInPixels::from_points(&rect, ppp, screen_px);
        if vp.width_px <= 0 || vp.height_px <= 0 {
            return None;
        }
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
                self.state.advance(dt as f32);
            }
        }
        self.last_instant = Some(now);
        if let Some(h) = &self.headless {
            // Frame k shows time k · HEADLESS_DT; after the last one the state stays put.
            let k = self.frame_index.min(h.frames - 1);
            self.state.apply(Action::Scrub(k as f32 * HEADLESS_DT));
        }
        egui::Panel::left("controls")
            .exact_size(PANEL_WIDTH)
            .resizable(false)
            .show(ui, |ui| {
                self.controls(ui);
                self.stats(ui);
                if let Some(m) = self.state.message.clone().or(self.error.clone()) {
                    ui.colored_label(egui::Color32::LIGHT_RED, m);
                }
            });
        let vp = egui::CentralPanel::no_frame()
            .show(ui, |ui| self.viewport(ui))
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
        let (w, hgt) = (vp.width_px as u32, vp.height_px as u32);
        let camera = self.state.camera();
        let (rot, exposure) = (
            self.state.controls.env_rotation_deg,
            self.state.controls.exposure,
        );
        let reference = h.reference;
        let env = self.state.scene().env.clone();
        let frame = self.state.frame().ok().cloned();
        // The reference shades the same frame on the CPU (prt_shexp), the oracle of the
        // GPU shading the window shows.
        let cpu_frame = if reference {
            self.state.frame_on_cpu().ok()
        } else {
            None
        };
        let Some(h) = &mut self.headless else {
            return;
        };
        if let Some(f) = &frame {
            eprintln!("prt view: {}", f.shaded_on.label());
        }
        let reference = match (&cpu_frame, reference) {
            (Some(f), true) => Some(crate::reference::to_srgb8(
                &crate::reference::render_reference(f, &env, &camera, w, hgt, rot, exposure),
            )),
            _ => None,
        };
        h.pending = Some(Screenshot {
            width: 0,
            height: 0,
            rgba: Vec::new(),
            viewport: [vp.left_px as u32, vp.top_px as u32, w, hgt],
            time: frame.as_ref().map_or(0.0, |f| f.t),
            reference_rgb: reference,
        });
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
