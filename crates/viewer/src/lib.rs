//! The interactive viewer of `prt` (`prt view`): SHEXP soft shadows (Ren et al. 2006,
//! dissertation chapter 3) on animated scenes in an eframe/egui window, with a headless
//! screenshot mode for tests.
//!
//! # Entry points
//!
//! - [`ViewerScene`]: what to show (an `AnimatedScene`, its blocker spheres, the
//!   environment map and its SH projection); the CLI builds it from its flags with the
//!   library crates (`prt_deform::scenes`, `prt_shexp::demo`, `prt_io`).
//! - [`ViewerState`]: the controls and the current frame without any window. Each widget
//!   becomes one [`Action`] ([`ViewerState::apply`]); [`ViewerState::advance`] runs the
//!   clock; [`ViewerState::frame`] poses and shades the scene with
//!   `prt_shexp::ShexpScene::shade`.
//! - [`run`]: opens the window ([`RunOptions`]); with `screenshot_frames = Some(K)` it
//!   renders `K` frames at the deterministic times `k · HEADLESS_DT` (`k` from 0), captures
//!   the last one, closes, and returns it as a [`Screenshot`] (optionally with the CPU
//!   reference of its viewport, [`reference::render_reference`]).
//!
//! # How a frame is made
//!
//! The scene is posed on the CPU (`ShexpScene::pose`) and shaded through `prt-gpu`'s
//! SHEXP compute passes (`GpuShexp`) on the window's own wgpu device, for the methods
//! with a GPU path (OL, HYB, PS*-2, PS*, products; without self-visibility or
//! hierarchical culling). Everything else, and every frame on a machine where the GPU
//! pipelines fail, is shaded on the CPU by `ShexpScene::shade`; the stats panel says
//! which ([`ShadedOn`]). The per-vertex radiance is read back and uploaded as vertex
//! colours to this crate's own wgpu raster pipeline ([`gpu`]): environment background,
//! meshes with depth test, optional sphere wireframes, tone mapping and sRGB in the
//! fragment shader.
//! The environment rotation rotates the SH light (`ShLight::rotated`, a new
//! `ShexpScene` with the same spheres) and the background lookup together.
//!
//! # Bi-scale mode
//!
//! [`biscale::BiscaleState`] (dissertation §4.2, SHEXP + LDPRT) shows a deforming receiver
//! with BTF materials, rendered per pixel on the CPU by `prt_biscale::pipeline::Pipeline`
//! (the frame driver of `prt biscale`), with a material switch, the lobe count, macro
//! shadows on and off and the shading path; [`run`] takes either mode
//! ([`ViewerContent`]).
//!
//! # What it does not do
//!
//! No per-pixel SHEXP in the SHEXP mode (per-vertex colours), no GPU path in the bi-scale
//! mode (`prt_gpu::GpuBiscale` exists but reads every frame back; the CPU path is faster
//! on lavapipe), no file IO (the CLI loads and writes).

pub mod biscale;
pub mod gpu;
pub mod reference;
pub mod state;

mod app;

use std::sync::{Arc, Mutex};

pub use app::{HEADLESS_DT, PANEL_WIDTH};
pub use biscale::{BiscaleAction, BiscaleState, BiscaleView};
pub use state::{
    Action, Controls, Frame, FrameStats, ShadedOn, ViewerScene, ViewerState, method_names,
};

/// What a window shows: the SHEXP viewer or the bi-scale viewer.
pub enum ViewerContent {
    /// SHEXP soft shadows on an animated scene ([`ViewerState`]).
    Shexp(Box<ViewerState>),
    /// Bi-scale radiance transfer on a deforming receiver ([`BiscaleState`]).
    Biscale(Box<BiscaleState>),
}

impl From<ViewerState> for ViewerContent {
    fn from(s: ViewerState) -> Self {
        ViewerContent::Shexp(Box::new(s))
    }
}

impl From<BiscaleState> for ViewerContent {
    fn from(s: BiscaleState) -> Self {
        ViewerContent::Biscale(Box::new(s))
    }
}

/// Why the viewer could not run.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// The scene or the options do not fit together.
    #[error("{0}")]
    Invalid(String),
    /// Shading refused the options or the scene.
    #[error("shading: {0}")]
    Shexp(#[from] prt_shexp::ShexpError),
    /// No window or no wgpu adapter (no display, no Vulkan/Metal/DX12/GL driver).
    #[error("no window or graphics adapter: {0}")]
    NoAdapter(String),
    /// The window closed before the screenshot was taken.
    #[error("the window closed before the screenshot was taken")]
    NoScreenshot,
}

/// How [`run`] opens the window.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOptions {
    /// Inner window size in points.
    pub window_size: [f32; 2],
    /// Headless mode: render this many frames, capture the last, close.
    pub screenshot_frames: Option<usize>,
    /// In headless mode, also render the captured viewport with the CPU reference.
    pub reference: bool,
    /// Start with the animation playing (interactive mode).
    pub playing: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            window_size: [1280.0, 720.0],
            screenshot_frames: None,
            reference: false,
            playing: true,
        }
    }
}

/// The window's content after the last headless frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Screenshot {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// RGBA bytes (sRGB), top row first.
    pub rgba: Vec<u8>,
    /// The 3D viewport inside it: `[left, top, width, height]` in pixels.
    pub viewport: [u32; 4],
    /// Animation time of the frame, seconds.
    pub time: f32,
    /// The CPU reference of the viewport ([`reference::render_reference`]): RGB sRGB bytes,
    /// `viewport[2] × viewport[3]`, when asked for.
    pub reference_rgb: Option<Vec<u8>>,
}

impl Screenshot {
    /// The RGB bytes of the viewport region (`viewport[2] × viewport[3]`).
    pub fn viewport_rgb(&self) -> Vec<u8> {
        let [x0, y0, w, h] = self.viewport;
        let mut out = Vec::with_capacity((w * h * 3) as usize);
        for y in y0..(y0 + h).min(self.height) {
            for x in x0..(x0 + w).min(self.width) {
                let k = ((y * self.width + x) * 4) as usize;
                out.extend_from_slice(&self.rgba[k..k + 3]);
            }
        }
        out
    }
}

/// The PNG encoding (8-bit RGB, sRGB) of `rgb` (`width × height × 3` bytes, top row
/// first), in memory: the CLI writes it with `prt_io::write_atomically`.
pub fn encode_png_rgb8(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, ViewerError> {
    if rgb.len() as u64 != u64::from(width) * u64::from(height) * 3 {
        return Err(ViewerError::Invalid(format!(
            "{} bytes for a {width}×{height} RGB image",
            rgb.len()
        )));
    }
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    let mut w = enc
        .write_header()
        .map_err(|e| ViewerError::Invalid(format!("png header: {e}")))?;
    w.write_image_data(rgb)
        .map_err(|e| ViewerError::Invalid(format!("png data: {e}")))?;
    w.finish()
        .map_err(|e| ViewerError::Invalid(format!("png end: {e}")))?;
    Ok(out)
}

/// Opens the viewer on `content` (a [`ViewerState`] or a [`BiscaleState`]); returns when
/// the window closes (with the screenshot in headless mode).
pub fn run(
    content: impl Into<ViewerContent>,
    options: &RunOptions,
) -> Result<Option<Screenshot>, ViewerError> {
    let mut content = content.into();
    // Headless: paused (the frames are scrubbed); interactive: playing if asked.
    let clock = if options.screenshot_frames.is_some() {
        Some(false)
    } else {
        options.playing.then_some(true)
    };
    let label = match &mut content {
        ViewerContent::Shexp(s) => {
            if let Some(play) = clock {
                s.apply(if play { Action::Play } else { Action::Pause });
            }
            s.scene().label.clone()
        }
        ViewerContent::Biscale(s) => {
            if let Some(play) = clock {
                s.apply(if play {
                    BiscaleAction::Play
                } else {
                    BiscaleAction::Pause
                });
            }
            s.view().label.clone()
        }
    };
    let title = format!("prt view: {label}");
    let native = eframe::NativeOptions {
        viewport: eframe::egui::ViewportBuilder::default()
            .with_inner_size(options.window_size)
            .with_resizable(options.screenshot_frames.is_none())
            .with_title(title.clone()),
        renderer: eframe::Renderer::Wgpu,
        depth_buffer: 32,
        multisampling: 0,
        run_and_return: true,
        // Tests start the viewer from a test thread; X11 allows that.
        #[cfg(target_os = "linux")]
        event_loop_builder: Some(Box::new(|b| {
            use winit::platform::x11::EventLoopBuilderExtX11 as _;
            b.with_any_thread(true);
        })),
        ..Default::default()
    };
    let result: Arc<Mutex<Option<Screenshot>>> = Arc::new(Mutex::new(None));
    let result2 = result.clone();
    let opts = options.clone();
    let failed: Arc<Mutex<Option<ViewerError>>> = Arc::new(Mutex::new(None));
    let failed2 = failed.clone();
    let mut content = Some(content);
    let r = eframe::run_native(
        &title,
        native,
        Box::new(move |cc| {
            // Headless frames must not depend on the monitor: one pixel per point.
            if opts.screenshot_frames.is_some() {
                cc.egui_ctx.set_pixels_per_point(1.0);
            }
            let content = content.take().ok_or("the viewer started twice")?;
            match app::ViewerApp::new(cc, content, &opts, result2) {
                Ok(app) => Ok(Box::new(app) as Box<dyn eframe::App>),
                Err(e) => {
                    let msg = e.to_string();
                    if let Ok(mut f) = failed2.lock() {
                        *f = Some(e);
                    }
                    Err(msg.into())
                }
            }
        }),
    );
    if let Some(e) = failed.lock().ok().and_then(|mut f| f.take()) {
        return Err(e);
    }
    r.map_err(|e| ViewerError::NoAdapter(e.to_string()))?;
    let shot = result.lock().ok().and_then(|mut r| r.take());
    match (options.screenshot_frames, shot) {
        (Some(_), None) => Err(ViewerError::NoScreenshot),
        (_, shot) => Ok(shot),
    }
}
