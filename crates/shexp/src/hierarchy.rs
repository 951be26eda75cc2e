//! Hierarchical culling with per-band ratio vectors (`shexp.md` step 7; the
//! shexp-demo implementation of Ren et al. 2006).
//!
//! Receivers are grouped into spatially compact clusters (Morton order, then runs of
//! `cluster_size`). For each cluster the sphere tree is cut where a node subtends less
//! than `θ_max = theta_max_deg / n` from every point of the cluster's bounding ball;
//! each cut node then stands for all the spheres below it. So that a node's log
//! matches the sum of its children's logs, each band `l` is scaled by the ratio
//! `w_l = ⟨f_node,l , f_fine,l⟩ / ⟨f_node,l , f_node,l⟩`, where `f_fine` sums the logs
//! of a finer cut (`θ_min = theta_min_deg / n`) below the node, both seen from the
//! cluster's centre (`0/0` is replaced by 1).
//!
//! The tree and the cuts depend on the current positions of blockers and receivers, so
//! they are rebuilt every frame ([`plan`]); that cost is included in every timing.

use crate::frame::{FrameContext, LANES, accumulate_log_block_weighted};
use glam::Vec3;
use prt_geom::Sphere;
use prt_sh::{MAX_COEFFS, n_coeffs};
use prt_sphereset::{SphereSet, SphereTree, subtended_angle};
use rayon::prelude::*;

/// Parameters of the hierarchy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HierarchyConfig {
    /// Cut where a node subtends less than `theta_max_deg / n_bands` degrees (80 in shexp-demo).
    pub theta_max_deg: f32,
    /// The finer cut of the ratio vectors: `theta_min_deg / n_bands` degrees (20).
    pub theta_min_deg: f32,
    /// Receivers per cluster.
    pub cluster_size: usize,
}

impl Default for HierarchyConfig {
    fn default() -> Self {
        HierarchyConfig {
            theta_max_deg: 80.0,
            theta_min_deg: 20.0,
            cluster_size: 64,
        }
    }
}

/// One cluster's receivers and the blockers that stand in for all spheres.
#[derive(Clone, Debug)]
pub struct ClusterCut {
    /// Receiver indices.
    pub receivers: Vec<u32>,
    /// The cut's spheres (leaves and internal-node bounds).
    pub spheres: Vec<Sphere>,
    /// Per sphere, `n_bands` band weights (1 for leaves).
    pub band_weights: Vec<f32>,
}

/// Clusters receivers and cuts the sphere tree for each cluster.
pub fn plan(
    ctx: &FrameContext,
    positions: &[Vec3],
    spheres: &[Sphere],
    config: &HierarchyConfig,
) -> Vec<ClusterCut> {
    let n = ctx.shexp.n_bands();
    let set = SphereSet {
        spheres: spheres
            .iter()
            .copied()
            .filter(|s| s.radius > 0.0 && s.center.is_finite())
            .collect(),
    };
    let tree = SphereTree::build(&set);
    let theta_max = (config.theta_max_deg / n as f32).to_radians();
    let theta_min = (config.theta_min_deg / n as f32).to_radians();
    clusters(positions, config.cluster_size.max(1))
        .into_par_iter()
        .map(|receivers| {
            let ball = bounding_ball(positions, &receivers);
            let cut = tree.cut_cluster(&ball, theta_max);
            let mut cut_spheres = Vec::with_capacity(cut.len());
            let mut band_weights = Vec::with_capacity(cut.len() * n);
            for node_idx in cut {
                let node = &tree.nodes[node_idx as usize];
                cut_spheres.push(node.sphere);
                if node.is_leaf() {
                    band_weights.extend(std::iter::repeat_n(1.0, n));
                } else {
                    let fine = finer_cut(&tree, node_idx, &ball, theta_min);
                    band_weights.extend(ratio_vector(ctx, ball.center, &node.sphere, &fine));
                }
            }
            ClusterCut {
                receivers,
                spheres: cut_spheres,
                band_weights,
            }
        })
        .collect()
}

/// The nodes below `root` where they subtend less than `theta_min` from the ball.
fn finer_cut(tree: &SphereTree, root: u32, ball: &Sphere, theta_min: f32) -> Vec<Sphere> {
    let mut out = Vec::new();
    let mut stack = vec![root];
    while let Some(i) = stack.pop() {
        let node = &tree.nodes[i as usize];
        if !node.is_leaf() && subtended_angle(&node.sphere, ball.center, ball.radius) > theta_min {
            stack.extend(node.first_child..node.first_child + node.n_children);
        } else {
            out.push(node.sphere);
        }
    }
    out
}

/// The per-band ratio `⟨f_node,l, f_fine,l⟩ / ⟨f_node,l, f_node,l⟩` seen from `p`.
fn ratio_vector(ctx: &FrameContext, p: Vec3, node: &Sphere, fine: &[Sphere]) -> Vec<f32> {
    let n = ctx.shexp.n_bands();
    let nc = n_coeffs(n);
    let log_of = |spheres: &[Sphere], acc: &mut [f32]| {
        for s in spheres {
            let v = s.center - p;
            let d = v.length();
            if d <= 0.0 {
                continue;
            }
            let alpha = prt_sh::zonal::sphere_cap_angle(s.radius, d);
            ctx.shexp
                .log_table
                .accumulate((v / d).to_array(), alpha, None, acc);
        }
    };
    let mut f_node = [0.0f32; MAX_COEFFS];
    let mut f_fine = [0.0f32; MAX_COEFFS];
    log_of(std::slice::from_ref(node), &mut f_node[..nc]);
    log_of(fine, &mut f_fine[..nc]);
    (0..n)
        .map(|l| {
            let band = l * l..(l + 1) * (l + 1);
            let num: f32 = band.clone().map(|i| f_node[i] * f_fine[i]).sum();
            let den: f32 = band.map(|i| f_node[i] * f_node[i]).sum();
            let w = num / den;
            if w.is_finite() { w } else { 1.0 }
        })
        .collect()
}

/// Receiver indices in Morton order of their positions, cut into runs of `size`.
fn clusters(positions: &[Vec3], size: usize) -> Vec<Vec<u32>> {
    let (lo, hi) = positions.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    );
    let scale = 1023.0 / (hi - lo).max_element().max(f32::MIN_POSITIVE);
    let spread = |v: u32| -> u64 {
        let mut x = v as u64 & 0x3ff;
        x = (x | (x << 16)) & 0x30000ff;
        x = (x | (x << 8)) & 0x300f00f;
        x = (x | (x << 4)) & 0x30c30c3;
        (x | (x << 2)) & 0x9249249
    };
    let mut keyed: Vec<(u64, u32)> = positions
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let q = ((p - lo) * scale).max(Vec3::ZERO);
            (
                spread(q.x as u32) | (spread(q.y as u32) << 1) | (spread(q.z as u32) << 2),
                i as u32,
            )
        })
        .collect();
    keyed.sort_unstable();
    keyed
        .chunks(size)
        .map(|c| c.iter().map(|&(_, i)| i).collect())
        .collect()
}

fn bounding_ball(positions: &[Vec3], idx: &[u32]) -> Sphere {
    let c = idx.iter().map(|&i| positions[i as usize]).sum::<Vec3>() / idx.len() as f32;
    let r = idx
        .iter()
        .map(|&i| (positions[i as usize] - c).length())
        .fold(0.0, f32::max);
    Sphere {
        center: c,
        radius: r,
    }
}

/// SHEXP with hierarchical culling ([`crate::shade`] with a hierarchy): exit radiance for albedo 1
/// at each receiver. Returns the mean number of blockers a receiver processed.
pub(crate) fn shade_frame_hierarchical(
    ctx: &FrameContext,
    method: prt_sh::ExpMethod,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    config: &HierarchyConfig,
    out: &mut [[f32; 3]],
) -> f64 {
    assert_eq!(positions.len(), normals.len());
    assert_eq!(positions.len(), out.len());
    let nc = n_coeffs(ctx.shexp.n_bands());
    let cuts = plan(ctx, positions, spheres, config);
    let results: Vec<(Vec<u32>, Vec<[f32; 3]>, usize)> = cuts
        .par_iter()
        .map(|cut| {
            let p: Vec<Vec3> = cut
                .receivers
                .iter()
                .map(|&i| positions[i as usize])
                .collect();
            let nrm: Vec<Vec3> = cut.receivers.iter().map(|&i| normals[i as usize]).collect();
            let mut f = vec![0.0f32; LANES * nc];
            let mut g = [0.0f32; MAX_COEFFS];
            let mut shaded = Vec::with_capacity(p.len());
            for (pb, nb) in p.chunks(LANES).zip(nrm.chunks(LANES)) {
                accumulate_log_block_weighted(
                    &ctx.shexp,
                    pb,
                    nb,
                    &cut.spheres,
                    Some(&cut.band_weights),
                    &mut f,
                );
                for lane in 0..pb.len() {
                    ctx.shexp
                        .exp(method, &f[lane * nc..(lane + 1) * nc], &mut g[..nc]);
                    shaded.push(ctx.lh.shade(nb[lane], &g[..nc]));
                }
            }
            (cut.receivers.clone(), shaded, cut.spheres.len() * p.len())
        })
        .collect();
    let mut pairs = 0usize;
    for (idx, shaded, n_pairs) in results {
        pairs += n_pairs;
        for (i, c) in idx.into_iter().zip(shaded) {
            out[i as usize] = c;
        }
    }
    pairs as f64 / positions.len().max(1) as f64
}
