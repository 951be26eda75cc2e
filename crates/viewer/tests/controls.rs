//! Every control of the viewer driven through its state-update function
//! (`ViewerState::apply` with the action the widget produces), checking what it changes:
//! the shading (vertex colours), the image (the CPU reference of the viewport), the clock,
//! the camera and the overlay. No window or GPU is needed.

mod common;

use prt_viewer::reference::{render_reference, to_srgb8};
use prt_viewer::{Action, ViewerState};

const W: u32 = 160;
const H: u32 = 120;

/// Colours differing by less than this (relative mean absolute difference) count as
/// unchanged: the checks below expect changes of several per cent.
const TOL_SAME: f64 = 1e-6;

fn colors(s: &mut ViewerState) -> Vec<[f32; 3]> {
    s.frame().expect("frame").colors.clone()
}

fn image(s: &mut ViewerState) -> Vec<u8> {
    let camera = s.camera();
    let (rot, exposure) = (s.controls.env_rotation_deg, s.controls.exposure);
    let env = s.scene().env.clone();
    let frame = s.frame().expect("frame").clone();
    to_srgb8(&render_reference(
        &frame, &env, &camera, W, H, rot, exposure,
    ))
}

/// Mean |a − b| / mean |b| over all channels.
fn rel_diff(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for (x, y) in a.iter().zip(b) {
        for c in 0..3 {
            num += f64::from((x[c] - y[c]).abs());
            den += f64::from(y[c].abs());
        }
    }
    num / den.max(f64::MIN_POSITIVE)
}

fn mean(a: &[[f32; 3]]) -> f64 {
    a.iter().flatten().map(|&x| f64::from(x)).sum::<f64>() / (3 * a.len().max(1)) as f64
}

fn pixels_changed(a: &[u8], b: &[u8]) -> f64 {
    a.iter().zip(b).filter(|(x, y)| x != y).count() as f64 / a.len() as f64
}

#[test]
fn method_switch_changes_the_shading() {
    let mut s = common::quick_state();
    assert_eq!(s.method_name(), "hyb");
    let hyb = colors(&mut s);
    s.apply(Action::Method("unshadowed".into()));
    let unshadowed = colors(&mut s);
    s.apply(Action::Method("products".into()));
    let products = colors(&mut s);
    s.apply(Action::Method("ao".into()));
    let ao = colors(&mut s);
    s.apply(Action::Method("ol".into()));
    let ol = colors(&mut s);
    s.apply(Action::Method("ps2".into()));
    let ps2 = colors(&mut s);
    println!(
        "mean colour: unshadowed {:.4}, hyb {:.4}, products {:.4}, ao {:.4}, ol {:.4}, ps2 {:.4}",
        mean(&unshadowed),
        mean(&hyb),
        mean(&products),
        mean(&ao),
        mean(&ol),
        mean(&ps2)
    );
    // Shadows only darken: every shadowed method is darker on average than unshadowed.
    for (name, c) in [
        ("hyb", &hyb),
        ("products", &products),
        ("ao", &ao),
        ("ol", &ol),
    ] {
        assert!(
            mean(c) < mean(&unshadowed),
            "{name} not darker than unshadowed"
        );
        assert!(
            rel_diff(c, &unshadowed) > 0.01,
            "{name} too close to unshadowed"
        );
    }
    assert!(rel_diff(&ol, &hyb) > TOL_SAME, "OL and HYB identical");
    assert!(rel_diff(&ps2, &hyb) > TOL_SAME, "PS*-2 and HYB identical");
    s.apply(Action::Method("no-such-method".into()));
    assert!(s.message.is_some(), "an unknown method is reported");
    assert_eq!(s.method_name(), "ps2", "and ignored");
}

#[test]
fn band_count_changes_the_shading() {
    let mut s = common::quick_state();
    let four = colors(&mut s);
    s.apply(Action::Bands(2));
    assert_eq!(s.controls.bands, 2);
    let two = colors(&mut s);
    s.apply(Action::Bands(99));
    assert_eq!(
        s.controls.bands,
        prt_sh::MAX_BANDS,
        "clamped to the largest"
    );
    let d = rel_diff(&two, &four);
    println!("2 vs 4 bands: relative mean difference {d:.4}");
    assert!(d > 0.005, "{d}");
}

#[test]
fn env_rotation_changes_light_and_background() {
    let mut s = common::quick_state();
    let (c0, i0) = (colors(&mut s), image(&mut s));
    s.apply(Action::EnvRotation(120.0));
    let (c1, i1) = (colors(&mut s), image(&mut s));
    let (dc, di) = (rel_diff(&c1, &c0), pixels_changed(&i1, &i0));
    println!(
        "env rotation 120°: shading changes by {dc:.4}, {:.1} % of bytes change",
        100.0 * di
    );
    assert!(dc > 0.01, "{dc}");
    assert!(di > 0.3, "{di}");
    s.apply(Action::EnvRotation(480.0));
    assert!(
        (s.controls.env_rotation_deg - 120.0).abs() < 1e-3,
        "wrapped into [0, 360)"
    );
    assert_eq!(
        colors(&mut s),
        c1,
        "the same rotation gives the same shading"
    );
}

#[test]
fn pause_freezes_time_play_and_scrub_move_it() {
    let mut s = common::quick_state();
    assert!(!s.controls.playing);
    let p0 = s.frame().expect("frame").positions.clone();
    s.advance(1.0);
    assert_eq!(s.controls.time, 0.0, "paused: the clock stands still");
    assert_eq!(s.frame().expect("frame").positions, p0);
    s.apply(Action::Play);
    s.advance(0.5);
    assert!((s.controls.time - 0.5).abs() < 1e-6);
    let p1 = s.frame().expect("frame").positions.clone();
    assert_ne!(p1, p0, "playing: the objects moved");
    s.apply(Action::Pause);
    s.advance(3.0);
    assert!((s.controls.time - 0.5).abs() < 1e-6, "paused again");
    let period = s.period();
    assert!(period > 0.0);
    s.apply(Action::Scrub(period + 2.0));
    assert!(
        (s.controls.time - 2.0).abs() < 1e-4,
        "scrub wraps over the period"
    );
    let p2 = s.frame().expect("frame").positions.clone();
    assert_ne!(p2, p1);
    s.apply(Action::Scrub(0.0));
    assert_eq!(s.frame().expect("frame").positions, p0, "back to t = 0");
}

#[test]
fn orbit_and_zoom_move_the_camera() {
    let mut s = common::quick_state();
    let c0 = s.camera();
    let i0 = image(&mut s);
    s.apply(Action::Orbit(100.0, 0.0));
    let c1 = s.camera();
    assert_eq!(c1.target, c0.target, "orbit keeps the target");
    let (d0, d1) = ((c0.eye - c0.target).length(), (c1.eye - c1.target).length());
    assert!((d0 - d1).abs() < 1e-4 * d0, "and the distance");
    assert!((c1.eye - c0.eye).length() > 0.1 * d0, "the eye moved");
    assert!(pixels_changed(&image(&mut s), &i0) > 0.3);
    s.apply(Action::Orbit(0.0, 1e6));
    assert!(
        s.controls.pitch <= 85f32.to_radians() + 1e-6,
        "pitch clamped"
    );
    s.apply(Action::Zoom(200.0));
    let c2 = s.camera();
    assert!((c2.eye - c2.target).length() < d0, "scrolling up zooms in");
    s.apply(Action::Zoom(-1e9));
    let c3 = s.camera();
    let d3 = (c3.eye - c3.target).length();
    assert!(
        (d3 - prt_viewer::state::ZOOM_RANGE.1 * d0).abs() < 1e-3 * d0,
        "zoom clamped"
    );
}

#[test]
fn overlay_toggle_and_stats() {
    let mut s = common::quick_state();
    let f = s.frame().expect("frame");
    assert!(f.spheres.is_none(), "hidden by default");
    assert!(f.stats.blockers_per_receiver > 0.0);
    assert_eq!(f.stats.n_receivers, f.positions.len());
    println!(
        "stats: {} receivers, {} spheres, {:.2} blockers per receiver, shade {:.1} ms",
        f.stats.n_receivers,
        f.stats.n_spheres,
        f.stats.blockers_per_receiver,
        f.stats.shade_s * 1e3
    );
    s.apply(Action::ShowSpheres(true));
    let f = s.frame().expect("frame");
    // One sphere per moving object (the ground's proxy is not drawn).
    assert_eq!(f.spheres.as_ref().map(Vec::len), Some(3));
}

#[test]
fn self_visibility_and_hierarchy_change_the_shading() {
    let mut s = common::quick_state();
    let base = colors(&mut s);
    s.apply(Action::SelfVisibility(true));
    assert!(s.options().self_visibility);
    let sv = colors(&mut s);
    let d = rel_diff(&sv, &base);
    println!("self-visibility: relative mean difference {d:.4}");
    assert!(d > 0.005, "{d}");
    s.apply(Action::Hierarchy(true));
    assert!(
        s.options().hierarchy && !s.options().self_visibility,
        "exclusive"
    );
    let _ = colors(&mut s);
    s.apply(Action::Method("unshadowed".into()));
    assert!(!s.options().hierarchy, "hierarchy only with a SHEXP method");
}

#[test]
fn exposure_changes_the_image_not_the_shading() {
    let mut s = common::quick_state();
    let (c0, i0) = (colors(&mut s), image(&mut s));
    s.apply(Action::Exposure(s.controls.exposure + 1.0));
    let (c1, i1) = (colors(&mut s), image(&mut s));
    assert_eq!(c0, c1);
    let brighter = i1.iter().zip(&i0).filter(|(a, b)| a > b).count();
    assert!(brighter as f64 > 0.5 * i0.len() as f64);
}

#[test]
fn classic_prt_and_glossy_change_the_shading() {
    let mut s = common::quick_state();
    let hyb = colors(&mut s);
    s.apply(Action::Method(prt_viewer::state::CLASSIC_PRT.into()));
    let classic = colors(&mut s);
    let f = s.frame().expect("frame");
    assert!(!f.shaded_on.is_gpu(), "no GPU attached: {:?}", f.shaded_on);
    let d = rel_diff(&classic, &hyb);
    eprintln!("classic PRT vs HYB: {d:.3}");
    // Classic PRT keeps only self-shadowing: the moving objects' shadows on the ground go.
    assert!(d > 0.01, "classic PRT {d}");
    s.apply(Action::Method("hyb".into()));
    s.apply(Action::Glossy(8.0));
    let glossy = colors(&mut s);
    let d = rel_diff(&glossy, &hyb);
    eprintln!("glossy s = 8 vs diffuse HYB: {d:.3}");
    assert!(d > 0.01, "glossy {d}");
    // Glossy frames depend on the eye.
    s.apply(Action::Orbit(80.0, 0.0));
    assert!(rel_diff(&colors(&mut s), &glossy) > TOL_SAME);
    s.apply(Action::Glossy(f32::NAN));
    assert_eq!(s.controls.glossy, 0.0);
}
