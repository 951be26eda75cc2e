//! Overlap-remedy rows of `prt bench shexp`: HYB with and without
//! [`prt_shexp::overlap::OverlapMerge`], timed side by side (interleaved frames) on the
//! same posed scene, with seen caps per receiver before and after merging and the
//! radiance change. The accuracy effect is measured against ray tracing in
//! `prt shexp`'s accuracy table and in `crates/shexp/tests/overlap_remedy.rs`.

use super::bench_cull::{PoseReceivers, PoseSpheres};
use super::common::sort_median;
use glam::Vec3;
use prt_sh::ExpMethod;
use prt_shexp::{
    FrameContext, ShadeMethod, VisibilityMethod,
    cull::seen_cap,
    overlap::{OverlapMerge, merged_caps},
};
use std::time::Instant;

/// Prints the overlap table (nothing if `frames == 0`).
pub fn report(
    ctx: &FrameContext,
    frames: usize,
    positions: &[Vec3],
    normals: &[Vec3],
    pose: PoseSpheres,
    pose_receivers: PoseReceivers,
) {
    if frames == 0 {
        return;
    }
    let merge = OverlapMerge::default();
    let mut mctx = ctx.clone();
    mctx.overlap = Some(merge);
    let method =
        ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::Hyb { threshold: 0.25 }));
    let n = positions.len();
    let (mut plain, mut merged) = (vec![[0.0f32; 3]; n], vec![[0.0f32; 3]; n]);
    let (mut t_plain, mut t_merged) = (Vec::new(), Vec::new());
    for frame in 0..frames {
        for (c, times, out) in [
            (ctx, &mut t_plain, &mut plain),
            (&mctx, &mut t_merged, &mut merged),
        ] {
            let t = Instant::now();
            let spheres = pose(frame);
            let posed = pose_receivers(frame);
            let (p, nrm) = posed
                .as_ref()
                .map_or((positions, normals), |(p, n)| (p.as_slice(), n.as_slice()));
            prt_shexp::shade(c, &method.into(), p, nrm, &spheres, None, out);
            times.push(t.elapsed().as_secs_f64());
        }
    }
    // Caps per receiver at frame 0 on every 16th receiver (the count is a mean).
    let spheres = pose(0);
    let posed = pose_receivers(0);
    let (p, nrm) = posed
        .as_ref()
        .map_or((positions, normals), |(p, n)| (p.as_slice(), n.as_slice()));
    let (mut seen, mut kept, mut sampled) = (0usize, 0usize, 0usize);
    for (&q, &m) in p.iter().zip(nrm).step_by(16) {
        seen += spheres
            .iter()
            .filter(|s| seen_cap(q, m, s.center, s.radius).is_some())
            .count();
        kept += merged_caps(q, m, &spheres, merge).len();
        sampled += 1;
    }
    let lum = |c: [f32; 3]| f64::from((c[0] + c[1] + c[2]) / 3.0);
    let (mut diff, mut sum) = (0.0f64, 0.0f64);
    for (a, b) in plain.iter().zip(&merged) {
        diff += (lum(*a) - lum(*b)).abs();
        sum += lum(*a).abs();
    }
    let (tp, tm) = (sort_median(&mut t_plain), sort_median(&mut t_merged));
    println!(
        "\nOverlap remedy (prt_shexp::overlap, ours): per receiver, seen caps sharing more than τ = {} \
         of the smaller one merge into one cap of their union's solid angle before the log sum; \
         timed side by side with plain HYB, interleaved, median of {frames} frames",
        merge.tau
    );
    println!(
        "\n| method | caps / receiver seen | after merging | ms / frame | ms plain | slow-down | mean |ΔR| / R |"
    );
    println!("|---|---|---|---|---|---|---|");
    println!(
        "| {}+overlap | {:.1} | {:.1} | {:.2} | {:.2} | {:.2}× | {:.2e} |",
        method.label(),
        seen as f64 / sampled.max(1) as f64,
        kept as f64 / sampled.max(1) as f64,
        tm * 1e3,
        tp * 1e3,
        tm / tp,
        diff / sum.max(1e-30)
    );
}
