//! The viewer's bi-scale mode without a window (`prt_viewer::BiscaleState`): each control
//! changes the frame it should and nothing else re-renders; the frame the window shows
//! (the fast path of `prt_biscale::render`) equals the general-purpose path of
//! `prt_biscale` (its reference) at the same controls; macro shadows off lighten the
//! receiver; bad inputs give a message, not a panic.

mod common;

use prt_biscale::frame::ShadePath;
use prt_viewer::biscale::{MAX_RENDER_PIXELS, render_size};
use prt_viewer::{BiscaleAction, BiscaleState};

const W: u32 = 96;
const H: u32 = 72;

fn state() -> BiscaleState {
    BiscaleState::new(common::biscale_view_quick(), false).expect("bi-scale state")
}

fn image(s: &mut BiscaleState) -> Vec<[f32; 3]> {
    s.frame(W, H).expect("frame").image.texels.clone()
}

/// Sum of the luminance over the image (the receiver fills most of it).
fn brightness(px: &[[f32; 3]]) -> f64 {
    px.iter().map(|c| f64::from(prt_scene::luminance(*c))).sum()
}

#[test]
fn defaults_and_caching() {
    let mut s = state();
    let c = s.controls.clone();
    assert_eq!((c.material, c.lobes, c.macro_shadows), (None, 3, true));
    assert_eq!(c.path, ShadePath::Lobes);
    assert!(c.exposure.is_finite());
    let a = image(&mut s);
    let g = s.generation();
    assert_eq!(image(&mut s), a);
    assert_eq!(
        s.generation(),
        g,
        "an unchanged frame is not rendered again"
    );
    s.apply(BiscaleAction::Exposure(c.exposure + 1.0));
    image(&mut s);
    assert_eq!(
        s.generation(),
        g,
        "exposure is applied at display, no re-render"
    );
}

#[test]
fn each_control_changes_the_frame() {
    let mut s = state();
    let base = image(&mut s);
    for (action, what) in [
        (
            BiscaleAction::Material(Some(1)),
            "material 1 on the whole cloth",
        ),
        (BiscaleAction::Lobes(1), "one lobe"),
        (BiscaleAction::Path(ShadePath::NormalMap), "normal-map path"),
        (BiscaleAction::Scrub(1.0), "time"),
        (BiscaleAction::Orbit(40.0, 10.0), "orbit"),
        (BiscaleAction::MacroShadows(false), "macro shadows off"),
    ] {
        let mut t = state();
        t.apply(action.clone());
        assert_ne!(
            image(&mut t),
            base,
            "{what} ({action:?}) did not change the frame"
        );
    }
    // Back to the defaults: the same frame, bit for bit (lobes restored from the fit).
    s.apply(BiscaleAction::Lobes(1));
    image(&mut s);
    s.apply(BiscaleAction::Lobes(3));
    s.apply(BiscaleAction::Material(Some(0)));
    image(&mut s);
    s.apply(BiscaleAction::Material(None));
    assert_eq!(image(&mut s), base);
}

#[test]
fn macro_shadows_off_lightens_the_receiver() {
    let mut s = state();
    let on = brightness(&image(&mut s));
    s.apply(BiscaleAction::MacroShadows(false));
    let off = brightness(&image(&mut s));
    assert_eq!(s.last_frame().map(|f| f.n_spheres), Some(0));
    // The sphere hides sky from the receivers under it: removing it can only add light
    // (visibility ≤ 1), and on this cloth it adds a visible amount.
    assert!(off > on * 1.01, "shadows off {off} vs on {on}");
}

#[test]
fn the_window_frame_is_the_reference_path() {
    for action in [
        None,
        Some(BiscaleAction::Material(Some(1))),
        Some(BiscaleAction::Lobes(2)),
        Some(BiscaleAction::MacroShadows(false)),
        Some(BiscaleAction::Path(ShadePath::NormalMap)),
    ] {
        let mut s = state();
        if let Some(a) = action.clone() {
            s.apply(a);
        }
        let fast = image(&mut s);
        let reference = s.frame_reference(W, H).expect("reference").image.texels;
        assert_eq!(
            fast, reference,
            "{action:?}: the fast path is bit for bit the reference"
        );
    }
}

#[test]
fn bad_inputs_are_clamped_or_refused() {
    let mut s = state();
    s.apply(BiscaleAction::Material(Some(7)));
    assert!(s.message.is_some());
    assert_eq!(s.controls.material, None);
    s.apply(BiscaleAction::Lobes(0));
    assert_eq!(s.controls.lobes, 1);
    s.apply(BiscaleAction::Lobes(99));
    assert_eq!(s.controls.lobes, 3);
    s.apply(BiscaleAction::Scrub(f32::NAN));
    assert_eq!(s.controls.time, 0.0);
    s.apply(BiscaleAction::Exposure(f32::INFINITY));
    assert!(s.controls.exposure.is_finite());
    s.apply(BiscaleAction::Zoom(1e9));
    assert!(s.controls.zoom >= prt_viewer::state::ZOOM_RANGE.0);
    assert!(s.frame(W, H).is_ok());
}

#[test]
fn render_size_keeps_the_aspect_under_the_cap() {
    assert_eq!(render_size(530, 600), (530, 600));
    let (w, h) = render_size(1920, 1080);
    assert!(u64::from(w) * u64::from(h) <= MAX_RENDER_PIXELS);
    assert!((w as f32 / h as f32 - 1920.0 / 1080.0).abs() < 0.01);
    assert_eq!(render_size(0, 0), (1, 1));
}
