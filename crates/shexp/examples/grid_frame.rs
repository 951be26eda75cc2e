//! Times SHEXP frames on the grid scene of `prt bench shexp` (about 40,000 receivers on the
//! ground of `[-2, 2]²` under 100 spheres that bob and drift; the same seed and motion) and
//! prints a checksum of the shaded frames, for profiling the kernel alone (`perf record`) and
//! checking that an optimisation leaves the output bit for bit unchanged.
//!
//! `cargo run --release -p prt-shexp --example grid_frame -- [RECEIVERS] [SPHERES] [FRAMES] [METHOD]`
//! (METHOD: `ol` or `hyb`; default 40000 100 30 ol).

use prt_sh::{ExpMethod, Window, n_coeffs};
use prt_shexp::bench_scene::BenchScene;
use prt_shexp::{FrameContext, ShLight, ShadeMethod, VisibilityMethod};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let receivers: usize = args
        .get(1)
        .map_or(40_000, |s| s.parse().expect("receivers"));
    let blockers: usize = args.get(2).map_or(100, |s| s.parse().expect("spheres"));
    let frames: usize = args.get(3).map_or(30, |s| s.parse().expect("frames"));
    let exp = match args.get(4).map_or("ol", |s| s.as_str()) {
        "hyb" => ExpMethod::Hyb { threshold: 0.25 },
        _ => ExpMethod::Ol,
    };
    // The grid of `prt bench shexp` (seed 1, its default).
    let scene = BenchScene::grid(receivers, blockers, 1);
    let (positions, normals) = (&scene.positions, &scene.normals);
    let bands = 4;
    let mut rgb = vec![[0.0f32; 3]; n_coeffs(bands)];
    rgb[0] = [3.5, 3.3, 3.0];
    rgb[1] = [1.5, 1.4, 1.2];
    let ctx = FrameContext::new(ShLight::from_rgb(&rgb).windowed(Window::shexp_default(bands)));
    let method = ShadeMethod::Visibility(VisibilityMethod::Shexp(exp));
    let mut out = vec![[0.0f32; 3]; positions.len()];
    let mut times = Vec::new();
    let mut sum = 0u64;
    for frame in 0..=frames {
        let t = Instant::now();
        let s = scene.spheres(frame.saturating_sub(1));
        prt_shexp::shade(&ctx, &method.into(), positions, normals, &s, None, &mut out);
        let dt = t.elapsed().as_secs_f64();
        if frame > 0 {
            times.push(dt);
        }
        for c in &out {
            for v in c {
                sum = sum
                    .wrapping_mul(0x100000001b3)
                    .wrapping_add(v.to_bits() as u64);
            }
        }
    }
    times.sort_by(f64::total_cmp);
    let med = times[times.len() / 2];
    println!(
        "{} {} receivers x {blockers} spheres, ISA {}: median {:.3} ms, {:.1} fps, checksum {sum:016x}",
        exp.label(),
        positions.len(),
        ctx.isa.name(),
        med * 1e3,
        1.0 / med
    );
}
