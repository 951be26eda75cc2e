//! The viewer's GPU shading (`prt-gpu`, attached with `ViewerState::attach_gpu`) against
//! its CPU shading of the same frame (`ViewerState::frame_on_cpu`, `prt_shexp` and
//! `prt_transfer`: the oracle), for every path the GPU takes, and the visible fallback for
//! methods without one. Skips visibly without an adapter (fails with `PRT_REQUIRE_GPU=1`).

mod common;

use prt_viewer::{Action, ShadedOn};

/// Vertex colours relative to the frame's mean: the prt-gpu parity bounds (1e-3 of the
/// mean radiance for the SHEXP, product and glossy passes; 1e-5 for classic PRT).
const TOL_COLORS: f64 = 1e-3;

fn worst(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    let mean = b.iter().flatten().map(|&x| f64::from(x)).sum::<f64>() / (3 * b.len()) as f64;
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| f64::from((x - y).abs()) / mean)
        .fold(0.0, f64::max)
}

#[test]
fn gpu_frames_match_the_cpu_frames() {
    let Some(gpu) = prt_gpu::context_or_skip("gpu_frames_match_the_cpu_frames") else {
        return;
    };
    let mut s = common::quick_state();
    s.attach_gpu(gpu);
    s.apply(Action::Scrub(0.4));
    let cases: [(&str, f32); 5] = [
        ("hyb", 0.0),
        ("ol", 0.0),
        ("products", 0.0),
        ("hyb", 8.0),
        (prt_viewer::state::CLASSIC_PRT, 0.0),
    ];
    for (method, glossy) in cases {
        s.apply(Action::Method(method.into()));
        s.apply(Action::Glossy(glossy));
        let f = s.frame().expect("gpu frame").clone();
        assert!(
            f.shaded_on.is_gpu(),
            "{method} glossy {glossy}: {}",
            f.shaded_on.label()
        );
        let cpu = s.frame_on_cpu().expect("cpu frame");
        assert!(!cpu.shaded_on.is_gpu());
        let e = worst(&f.colors, &cpu.colors);
        eprintln!("{method} glossy {glossy}: GPU vs CPU colours {e:.2e} of the mean");
        assert!(e < TOL_COLORS, "{method} glossy {glossy}: {e}");
    }
    // A method without a GPU path falls back to the CPU and says why.
    s.apply(Action::Glossy(0.0));
    s.apply(Action::Method("ao".into()));
    let f = s.frame().expect("frame");
    match &f.shaded_on {
        ShadedOn::Cpu(why) => assert!(why.contains("no GPU path"), "{why}"),
        other => panic!("ao on the GPU? {other:?}"),
    }
    assert!(f.shaded_on.label().contains("CPU"));
}
