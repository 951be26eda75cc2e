//! Distance culling rows of `prt bench shexp`: HYB and OL with and without
//! [`prt_shexp::cull::DistanceCull`], timed side by side (interleaved frames) on the same
//! posed scene, with blockers per receiver, the measured radiance change and its bound.

use glam::Vec3;
use prt_geom::Sphere;
use prt_sh::ExpMethod;
use prt_shexp::{FrameContext, ShadeMethod, VisibilityMethod, cull::DistanceCull};
use std::time::Instant;

use super::common::sort_median;

/// Posed spheres of a frame.
pub type PoseSpheres<'a> = &'a dyn Fn(usize) -> Vec<Sphere>;
/// Posed receivers of a frame (`None`: the rest positions).
pub type PoseReceivers<'a> = &'a dyn Fn(usize) -> Option<(Vec<Vec3>, Vec<Vec3>)>;

/// Prints the culling table for each threshold angle in `angles_deg` (nothing if empty).
pub fn report(
    ctx: &FrameContext,
    angles_deg: &[f32],
    frames: usize,
    positions: &[Vec3],
    normals: &[Vec3],
    pose: PoseSpheres,
    pose_receivers: PoseReceivers,
) {
    if angles_deg.is_empty() {
        return;
    }
    let n = positions.len();
    // L_max: the brightest direction of the (windowed) SH light, luminance = mean of RGB.
    let mut l_max = 0.0f32;
    for i in 0..4096 {
        let z = 1.0 - 2.0 * (i as f32 + 0.5) / 4096.0;
        let phi = i as f32 * 2.399_963;
        let s = (1.0 - z * z).sqrt();
        let l = ctx.lighting.eval([s * phi.cos(), s * phi.sin(), z]);
        l_max = l_max.max((l[0] + l[1] + l[2]) / 3.0);
    }
    println!(
        "\nDistance culling (prt_shexp::cull): a blocker is skipped when w = min(sin²α, 2(1−cos α)·max cos⁺ over its cap) \
         < sin²α₀, which bounds the binary visibility's diffuse radiance change of a receiver by L_max·Σ_dropped w (L_max = {l_max:.3}; the SH methods add their own error: OL can exceed it); \
         timed side by side with the unculled frame, interleaved, median of {frames} frames"
    );
    println!(
        "\n| method | α₀ | blockers / receiver (kernel, per block) | alone | unculled | ms / frame | ms unculled | speed-up | max ΔR / L_max | bound max Σw | mean ΔR / R |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let mut full = vec![[0.0f32; 3]; n];
    let mut culled = vec![[0.0f32; 3]; n];
    for exp in [ExpMethod::Hyb { threshold: 0.25 }, ExpMethod::Ol] {
        let method = ShadeMethod::Visibility(VisibilityMethod::Shexp(exp));
        for &deg in angles_deg {
            let cull = DistanceCull::from_angle(deg);
            let mut cctx = ctx.clone();
            cctx.cull = Some(cull);
            let (mut t_full, mut t_cull) = (Vec::new(), Vec::new());
            let (mut max_err, mut mean_rel, mut stats) =
                (0.0f64, 0.0f64, prt_shexp::cull::CullStats::default());
            for frame in 0..frames.max(1) {
                for (c, times, out) in [
                    (ctx, &mut t_full, &mut full),
                    (&cctx, &mut t_cull, &mut culled),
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
                if frame == 0 {
                    let spheres = pose(0);
                    let posed = pose_receivers(0);
                    let (p, nrm) = posed
                        .as_ref()
                        .map_or((positions, normals), |(p, n)| (p.as_slice(), n.as_slice()));
                    stats = prt_shexp::cull::cull_stats(&cull, p, nrm, &spheres);
                    let lum = |c: [f32; 3]| ((c[0] + c[1] + c[2]) / 3.0) as f64;
                    let mut sum_full = 0.0;
                    for (a, b) in full.iter().zip(&culled) {
                        let d = (lum(*a) - lum(*b)).abs();
                        max_err = max_err.max(d);
                        mean_rel += d;
                        sum_full += lum(*a).abs();
                    }
                    mean_rel /= sum_full.max(1e-30);
                }
            }
            let (tf, tc) = (sort_median(&mut t_full), sort_median(&mut t_cull));
            println!(
                "| {} | {deg}° | {:.1} | {:.1} | {:.1} | {:.2} | {:.2} | {:.2}× | {:.2e} | {:.2e} | {:.2e} |",
                method.label(),
                stats.per_receiver_block,
                stats.per_receiver_alone,
                stats.per_receiver_uncull,
                tc * 1e3,
                tf * 1e3,
                tf / tc,
                max_err / l_max as f64,
                stats.max_dropped_weight,
                mean_rel
            );
        }
    }
}
