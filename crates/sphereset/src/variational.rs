//! Variational sphere sets (Wang, Zhou, Snyder, Liu, Bao, Peng, Guo 2006, "Variational sphere
//! set approximation for solid objects", The Visual Computer 22:612–621).
//!
//! The loop, as in the paper and the public implementation 111116/sphere-set-approximation:
//! 1. **Assign** (paper §4.1): every sphere starts with radius 0 at its centre; repeatedly the
//!    (sphere, next nearest unassigned point) pair whose growth raises that sphere's outside
//!    volume least takes the point, until all points are assigned.
//! 2. **Fit** (paper §4.2): each sphere's centre moves to minimise its outside volume
//!    `V(S) − V(S ∩ O)` with the radius set to the distance of its farthest point (so it keeps
//!    covering its cluster); we use Nelder–Mead on the centre.
//! 3. **Teleport** (paper §4.3) when a Lloyd step no longer lowers the summed outside volume:
//!    the sphere whose volume is most covered by others is removed and the sphere with the
//!    largest outside volume is split in two along its cluster's farthest pair.
//!
//! Outside volume is estimated on a voxel grid ([`Solid::volume_in_sphere`]) instead of the
//! paper's integration over triangles, so the cost does not grow with the face count.

use glam::{DVec3, Vec3};
use prt_geom::{Rng, Sphere};
use prt_scene::TriangleMesh;
use rayon::prelude::*;

use crate::cover::{self, CoverPoints};
use crate::nelder_mead;
use crate::solid::{Solid, mesh_bounds, sample_surface};
use crate::{FitError, MAX_SPHERES, SphereSet};

/// Parameters of [`fit_variational`].
#[derive(Clone, Debug, PartialEq)]
pub struct VariationalConfig {
    /// Number of spheres N, `≥ 1`.
    pub n_spheres: usize,
    /// Most Lloyd / teleport iterations.
    pub iterations: usize,
    /// Seed of the surface samples and of the initial centres.
    pub seed: u64,
    /// Voxel grid cells along the longest axis of the mesh's box, for the fitting points and
    /// the outside-volume estimate.
    pub grid_resolution: usize,
    /// Surface samples used as fitting points (besides the inside cell centres).
    pub n_surface_samples: usize,
    /// Grid resolution of the inside points that the final covering pass must include.
    pub cover_resolution: usize,
    /// Lattice spacing of the final surface-covering pass, relative to the diagonal of the
    /// mesh's box (smaller: tighter growth margins, more points; see `cover_surface`).
    pub cover_spacing: f32,
    /// Lloyd steps (assign + fit) at most after the start and after each teleport.
    pub lloyd_steps: usize,
    /// Rounds of re-seeding the spheres that the final shrink empties.
    pub refill_rounds: usize,
    /// Consecutive teleports without a new best before the search returns to the best set
    /// (and tries the next-ranked remove/split candidates).
    pub patience: usize,
    /// Objective evaluations per sphere refit.
    pub fit_evals: usize,
}

impl Default for VariationalConfig {
    fn default() -> Self {
        Self {
            n_spheres: 32,
            iterations: 30,
            seed: 1,
            grid_resolution: 48,
            n_surface_samples: 6000,
            cover_resolution: 96,
            cover_spacing: 1e-3,
            lloyd_steps: 6,
            patience: 3,
            refill_rounds: 3,
            fit_evals: 90,
        }
    }
}

/// The fitting problem: points to cover (inside cell centres first, then surface samples)
/// and the solid used for outside volumes.
struct Problem {
    solid: Solid,
    points: Vec<Vec3>,
    n_inner: usize,
    fit_evals: usize,
}

#[derive(Clone)]
struct State {
    spheres: Vec<Sphere>,
    clusters: Vec<Vec<u32>>,
    losses: Vec<f64>,
    total: f64,
}

fn sphere_volume(r: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * r * r * r
}

/// The smallest `f32` radius `r` with `r² ≥ d2` (so `contains` agrees with the fit exactly).
fn radius_covering(d2: f32) -> f32 {
    let mut r = d2.sqrt();
    while r * r < d2 {
        r = r.next_up();
    }
    r
}

impl Problem {
    fn outside_volume(&self, c: Vec3, r: f32) -> f64 {
        sphere_volume(r as f64) - self.solid.volume_in_sphere(c, r)
    }

    /// Step 1: greedy growth of spheres from fixed centres (see the module docs).
    fn assign(&self, centers: &[Vec3]) -> (Vec<Sphere>, Vec<Vec<u32>>) {
        let n = centers.len();
        let n_pts = self.points.len();
        let h3 = self.solid.grid.cell_volume();
        let sorted: Vec<Vec<(f32, u32)>> = centers
            .par_iter()
            .map(|&c| {
                let mut v: Vec<(f32, u32)> = self
                    .points
                    .iter()
                    .enumerate()
                    .map(|(i, p)| ((*p - c).length_squared(), i as u32))
                    .collect();
                v.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                v
            })
            .collect();
        let is_inner = |i: u32| (i as usize) < self.n_inner;
        // Loss of sphere s grown to the point at position `pos` of its sorted list, with
        // `inner` inside cells within that radius.
        let loss_at = |s: usize, pos: usize, inner: u64| -> f64 {
            let d = (sorted[s][pos].0 as f64).sqrt();
            sphere_volume(d) - h3 * inner as f64
        };
        let mut pcur = vec![0usize; n];
        let mut inner_upto: Vec<u64> = (0..n).map(|s| is_inner(sorted[s][0].1) as u64).collect();
        let mut cur_loss = vec![0.0f64; n];
        let mut next_loss: Vec<f64> = (0..n).map(|s| loss_at(s, 0, inner_upto[s])).collect();
        let mut assigned = vec![false; n_pts];
        let mut clusters: Vec<Vec<u32>> = vec![Vec::new(); n];
        let mut radius2 = vec![0.0f32; n];
        for _ in 0..n_pts {
            let mut best = usize::MAX;
            let mut best_delta = f64::INFINITY;
            for s in 0..n {
                let delta = next_loss[s] - cur_loss[s];
                if delta < best_delta {
                    best_delta = delta;
                    best = s;
                }
            }
            if best == usize::MAX {
                break;
            }
            let (d2, q) = sorted[best][pcur[best]];
            clusters[best].push(q);
            radius2[best] = d2;
            cur_loss[best] = next_loss[best];
            assigned[q as usize] = true;
            for s in 0..n {
                let list = &sorted[s];
                if pcur[s] >= list.len() || !assigned[list[pcur[s]].1 as usize] {
                    continue;
                }
                while pcur[s] < list.len() && assigned[list[pcur[s]].1 as usize] {
                    pcur[s] += 1;
                    if pcur[s] < list.len() {
                        inner_upto[s] += is_inner(list[pcur[s]].1) as u64;
                    }
                }
                next_loss[s] = if pcur[s] < list.len() {
                    loss_at(s, pcur[s], inner_upto[s])
                } else {
                    f64::INFINITY
                };
            }
        }
        let spheres = centers
            .iter()
            .zip(&radius2)
            .map(|(&c, &d2)| Sphere::new(c, radius_covering(d2)))
            .collect();
        (spheres, clusters)
    }

    /// Step 2: per-sphere Nelder–Mead on the centre, radius = farthest cluster point.
    fn fit(&self, spheres: &[Sphere], clusters: &[Vec<u32>]) -> State {
        let fitted: Vec<(Sphere, f64)> = spheres
            .par_iter()
            .zip(clusters.par_iter())
            .map(|(s, cluster)| {
                if cluster.is_empty() {
                    return (Sphere::new(s.center, 0.0), 0.0);
                }
                let pts: Vec<Vec3> = cluster.iter().map(|&i| self.points[i as usize]).collect();
                let max_d2 = |c: Vec3| {
                    pts.iter()
                        .map(|p| (*p - c).length_squared())
                        .fold(0.0f32, f32::max)
                };
                let mut objective = |c: DVec3| {
                    let c = c.as_vec3();
                    self.outside_volume(c, max_d2(c).sqrt())
                };
                let step = (0.25 * s.radius).max(self.solid.grid.cell) as f64;
                let (c, _) = nelder_mead::minimize(
                    &mut objective,
                    s.center.as_dvec3(),
                    step,
                    self.fit_evals,
                );
                let start = objective(s.center.as_dvec3());
                let mut c = c.as_vec3();
                if self.outside_volume(c, max_d2(c).sqrt()) > start {
                    c = s.center;
                }
                let r = radius_covering(max_d2(c));
                (Sphere::new(c, r), self.outside_volume(c, r))
            })
            .collect();
        let spheres: Vec<Sphere> = fitted.iter().map(|f| f.0).collect();
        let losses: Vec<f64> = fitted.iter().map(|f| f.1).collect();
        let total = losses.iter().sum();
        State {
            spheres,
            clusters: clusters.to_vec(),
            losses,
            total,
        }
    }

    fn assign_fit(&self, centers: &[Vec3]) -> State {
        let (spheres, clusters) = self.assign(centers);
        self.fit(&spheres, &clusters)
    }

    /// Step 3: new centres after removing the most overlapped sphere and splitting the one
    /// with the largest outside volume; `None` when no useful teleport exists.
    ///
    /// `rank` picks lower-ranked candidates when the first choice failed: the `rank % 3`-th
    /// most overlapped sphere is removed when none is redundant, and the splits start at the
    /// `rank`-th largest outside volume.
    fn teleport(&self, state: &State, rank: usize) -> Option<Vec<Vec3>> {
        let n = state.spheres.len();
        if n < 2 {
            return None;
        }
        let inside = |s: &Sphere, p: &Vec3| (*p - s.center).length_squared() <= s.radius * s.radius;
        let mut cover: Vec<u16> = self
            .points
            .par_iter()
            .map(|p| {
                state
                    .spheres
                    .iter()
                    .filter(|s| inside(s, p))
                    .count()
                    .min(u16::MAX as usize) as u16
            })
            .collect();
        let overlap: Vec<f64> = state
            .spheres
            .par_iter()
            .map(|s| {
                if s.radius <= 0.0 {
                    return f64::INFINITY;
                }
                let (mut n_in, mut shared) = (0u64, 0u64);
                for (p, c) in self.points.iter().zip(&cover) {
                    if inside(s, p) {
                        n_in += 1;
                        shared += (*c >= 2) as u64;
                    }
                }
                if n_in == 0 {
                    f64::INFINITY
                } else {
                    shared as f64 / n_in as f64
                }
            })
            .collect();
        // Every sphere that the others make redundant goes (most overlapped first, keeping
        // the union's cover of the points); if none is redundant, the most overlapped goes.
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| overlap[b].total_cmp(&overlap[a]).then(a.cmp(&b)));
        let mut removed = Vec::new();
        for &i in &order {
            let s = state.spheres[i];
            let redundant = s.radius <= 0.0
                || self
                    .points
                    .iter()
                    .zip(&cover)
                    .all(|(p, c)| !inside(&s, p) || *c >= 2);
            if redundant && removed.len() + 1 < n {
                for (p, c) in self.points.iter().zip(cover.iter_mut()) {
                    if inside(&s, p) {
                        *c -= 1;
                    }
                }
                removed.push(i);
            }
        }
        if removed.is_empty() {
            removed.push(ranked(&overlap, usize::MAX, rank % 3)?);
        }
        // Split the spheres with the largest outside volume, one per removed sphere.
        let mut losses = state.losses.clone();
        for &r in &removed {
            losses[r] = f64::NAN;
        }
        let mut by_loss: Vec<usize> = (0..n).filter(|&i| !losses[i].is_nan()).collect();
        by_loss.sort_by(|&a, &b| losses[b].total_cmp(&losses[a]).then(a.cmp(&b)));
        let skip = rank % n;
        let mut centers: Vec<Vec3> = state.spheres.iter().map(|s| s.center).collect();
        let mut changed = false;
        for (k, &r) in removed.iter().enumerate() {
            let Some(&split) = by_loss.get(k + skip) else {
                break;
            };
            if let Some((c1, c2)) =
                self.split_cluster(&state.clusters[split], state.spheres[split].center)
            {
                centers[r] = c1;
                centers[split] = c2;
                changed = true;
            }
        }
        changed.then_some(centers)
    }

    /// Two centres for a cluster: the centroids of its halves nearer to each point of its
    /// farthest pair (found from `c` outwards); `None` for fewer than two distinct points.
    fn split_cluster(&self, cluster: &[u32], c: Vec3) -> Option<(Vec3, Vec3)> {
        let pts: Vec<Vec3> = cluster.iter().map(|&i| self.points[i as usize]).collect();
        let farthest = |from: Vec3| {
            pts.iter()
                .copied()
                .max_by(|a, b| {
                    (*a - from)
                        .length_squared()
                        .total_cmp(&(*b - from).length_squared())
                })
                .unwrap_or(from)
        };
        let a = farthest(c);
        let b = farthest(a);
        let (mut sa, mut sb) = ((DVec3::ZERO, 0u64), (DVec3::ZERO, 0u64));
        for p in &pts {
            if (*p - a).length_squared() <= (*p - b).length_squared() {
                sa = (sa.0 + p.as_dvec3(), sa.1 + 1);
            } else {
                sb = (sb.0 + p.as_dvec3(), sb.1 + 1);
            }
        }
        if sa.1 == 0 || sb.1 == 0 {
            return None;
        }
        Some((
            (sa.0 / sa.1 as f64).as_vec3(),
            (sb.0 / sb.1 as f64).as_vec3(),
        ))
    }
}

/// Index of the `k`-th largest value (0 = largest, clamped to the last), skipping `skip` and
/// NaNs; ties go to the lower index.
fn ranked(v: &[f64], skip: usize, k: usize) -> Option<usize> {
    let mut idx: Vec<usize> = (0..v.len())
        .filter(|&i| i != skip && !v[i].is_nan())
        .collect();
    idx.sort_by(|&a, &b| v[b].total_cmp(&v[a]).then(a.cmp(&b)));
    idx.get(k.min(idx.len().saturating_sub(1))).copied()
}

/// `n` initial centres by farthest-point sampling of `pts`, from a seeded random start.
fn initial_centers(pts: &[Vec3], n: usize, seed: u64) -> Vec<Vec3> {
    let mut rng = Rng::new(seed);
    let first = rng.below(pts.len() as u32) as usize;
    let mut centers = vec![pts[first]];
    let mut d2: Vec<f32> = pts
        .iter()
        .map(|p| (*p - pts[first]).length_squared())
        .collect();
    while centers.len() < n {
        let (i, _) = d2.iter().enumerate().fold(
            (0, -1.0f32),
            |acc, (i, &d)| if d > acc.1 { (i, d) } else { acc },
        );
        let c = pts[i];
        centers.push(c);
        d2.par_iter_mut()
            .zip(pts.par_iter())
            .for_each(|(d, p)| *d = d.min((*p - c).length_squared()));
    }
    centers
}

/// Fits `config.n_spheres` spheres that cover the closed mesh `mesh` (its whole surface and its
/// inside cell centres at `cover_resolution` lie in the union) while minimising the summed
/// outside volume Σ Vol(S_s \ O).
///
/// `progress(done, total)` is called after each iteration with `total = config.iterations`.
/// The set holds exactly N spheres (N capped by the number of fitting points): the final
/// shrink empties spheres that the others make redundant (the summed objective does not
/// penalise spheres deep inside the object); they are re-seeded by splitting the sphere whose
/// split lowers the outside volume most (see `fill_to`).
///
/// Errors: no triangles, `n_spheres` of 0 or above [`MAX_SPHERES`], or no cell centre inside
/// the mesh at `grid_resolution` (an open mesh, or one thinner than a cell).
pub fn fit_variational(
    mesh: &TriangleMesh,
    config: &VariationalConfig,
    progress: &dyn Fn(usize, usize),
) -> Result<SphereSet, FitError> {
    if config.n_spheres == 0 || config.n_spheres > MAX_SPHERES {
        return Err(FitError::Invalid(format!(
            "sphere count {} is outside 1..={MAX_SPHERES}",
            config.n_spheres
        )));
    }
    let (lo, hi) = mesh_bounds(mesh)
        .ok_or_else(|| FitError::Invalid("mesh has no triangles with finite vertices".into()))?;
    let solid = Solid::new(mesh, lo, hi, config.grid_resolution.max(4));
    let mut points = solid.inside_centers();
    let n_inner = points.len();
    if n_inner == 0 {
        return Err(FitError::Invalid(format!(
            "no cell centre lies inside the mesh at grid resolution {}: the mesh is open or \
             thinner than a cell",
            config.grid_resolution
        )));
    }
    points.extend(sample_surface(mesh, config.n_surface_samples, config.seed));
    let problem = Problem {
        solid,
        points,
        n_inner,
        fit_evals: config.fit_evals.max(8),
    };
    let n = config.n_spheres.min(problem.points.len());

    // Lloyd steps (assign + fit) until the summed outside volume stops falling.
    let settle = |mut s: State| {
        for _ in 0..config.lloyd_steps.max(1) {
            let centers: Vec<Vec3> = s.spheres.iter().map(|s| s.center).collect();
            let next = problem.assign_fit(&centers);
            if next.total < s.total * (1.0 - 1e-4) {
                s = next;
            } else {
                break;
            }
        }
        s
    };
    let mut state =
        settle(problem.assign_fit(&initial_centers(&problem.points[..n_inner], n, config.seed)));
    let mut best = state.clone();
    let mut stale = 0;
    let mut rank = 0;
    for it in 0..config.iterations {
        progress(it, config.iterations);
        // Teleport, then settle. A worse result is kept for a few iterations (the paper's
        // escape from local minima); after `patience` of them the search returns to the best
        // set and tries the next-ranked teleport candidates.
        let Some(centers) = problem.teleport(&state, rank) else {
            break;
        };
        let moved = settle(problem.assign_fit(&centers));
        if moved.total < best.total * (1.0 - 1e-6) {
            best = moved.clone();
            state = moved;
            stale = 0;
            rank = 0;
        } else {
            state = moved;
            stale += 1;
            if stale >= config.patience.max(1) {
                state = best.clone();
                stale = 0;
                rank += 1;
            }
        }
    }
    progress(config.iterations, config.iterations);

    // Final covering pass (as 111116's "final expanding", but provable for the surface):
    // inside cell centres of a finer grid and the whole surface (see `cover`), then each sphere
    // shrinks to what only it covers. Spheres that the shrink empties are re-seeded by
    // splitting the worst ones, the set is settled again and covered again (a few rounds; the
    // best covered set is kept).
    let cover_solid = Solid::new(mesh, lo, hi, config.cover_resolution.max(4));
    let mut cover_pts = CoverPoints::bare(cover_solid.inside_centers());
    cover_pts.extend(CoverPoints::surface_lattice(
        mesh,
        config.cover_spacing * (hi - lo).length(),
    ));
    let finish = |state: &State| {
        let mut spheres = state.spheres.clone();
        cover::grow(&mut spheres, &cover_pts);
        let priority: Vec<f64> = spheres
            .iter()
            .map(|s| problem.outside_volume(s.center, s.radius))
            .collect();
        cover::shrink(&mut spheres, &cover_pts, &priority);
        let total: f64 = spheres
            .iter()
            .filter(|s| s.radius > 0.0)
            .map(|s| problem.outside_volume(s.center, s.radius))
            .sum();
        (spheres, total)
    };
    let (mut spheres, mut total) = finish(&best);
    for _ in 0..config.refill_rounds {
        let n_empty = spheres.iter().filter(|s| s.radius <= 0.0).count();
        if n_empty == 0 {
            break;
        }
        let kept: Vec<Vec3> = spheres
            .iter()
            .filter(|s| s.radius > 0.0)
            .map(|s| s.center)
            .collect();
        let mut state = problem.assign_fit(&kept);
        let mut centers: Vec<Vec3> = state.spheres.iter().map(|s| s.center).collect();
        let mut by_loss: Vec<usize> = (0..state.spheres.len()).collect();
        by_loss.sort_by(|&a, &b| state.losses[b].total_cmp(&state.losses[a]).then(a.cmp(&b)));
        for &i in by_loss.iter().take(n_empty) {
            if let Some((c1, c2)) =
                problem.split_cluster(&state.clusters[i], state.spheres[i].center)
            {
                centers[i] = c1;
                centers.push(c2);
            }
        }
        state = settle(problem.assign_fit(&centers));
        let (s2, t2) = finish(&state);
        if t2 < total {
            (spheres, total) = (s2, t2);
        } else {
            break;
        }
    }
    spheres.retain(|s| s.radius > 0.0);
    fill_to(&mut spheres, n, &cover_pts, &problem);
    Ok(SphereSet { spheres })
}

/// How many spheres of `spheres` hold each ball of `cover`.
fn hold_counts(spheres: &[Sphere], cover: &CoverPoints) -> Vec<u16> {
    cover
        .points
        .par_iter()
        .zip(cover.margins.par_iter())
        .map(|(p, m)| {
            spheres
                .iter()
                .filter(|s| cover::holds(s, *p, *m))
                .count()
                .min(u16::MAX as usize) as u16
        })
        .collect()
}

/// Spheres ranked for a split in [`fill_to`]: the largest outside volumes.
const SPLIT_CANDIDATES: usize = 8;

/// Re-seeds the spheres that the final shrink emptied, so that the set holds exactly `n`
/// (issue 8, item 7): while it holds fewer, the sphere whose split lowers the summed outside
/// volume most (among the [`SPLIT_CANDIDATES`] with the largest outside volume) is replaced by
/// two spheres that together hold every ball of `cover` that it alone held, so the union keeps
/// covering `cover`; the other spheres then shrink again (which may empty one, refilled by the
/// next round). When no split lowers the outside volume, a sphere of one grid cell around the
/// deepest inside fitting point is added instead (no outside volume, E unchanged).
fn fill_to(spheres: &mut Vec<Sphere>, n: usize, cover: &CoverPoints, problem: &Problem) {
    let ov = |s: &Sphere| problem.outside_volume(s.center, s.radius);
    for _ in 0..4 * n {
        spheres.retain(|s| s.radius > 0.0);
        if spheres.len() >= n {
            return;
        }
        let count = hold_counts(spheres, cover);
        let mut order: Vec<usize> = (0..spheres.len()).collect();
        let losses: Vec<f64> = spheres.iter().map(ov).collect();
        order.sort_by(|&a, &b| losses[b].total_cmp(&losses[a]).then(a.cmp(&b)));
        let best = order
            .iter()
            .take(SPLIT_CANDIDATES)
            .par_bridge()
            .filter_map(|&i| {
                let (a, b) = split_exclusive(&spheres[i], &count, cover, problem)?;
                Some((ov(&a) + ov(&b) - losses[i], i, a, b))
            })
            .collect::<Vec<_>>()
            .into_iter()
            .min_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        match best {
            Some((delta, i, a, b)) if delta < 0.0 => {
                spheres[i] = a;
                spheres.push(b);
                let priority: Vec<f64> = spheres.iter().map(ov).collect();
                cover::shrink(spheres, cover, &priority);
            }
            _ => break,
        }
    }
    spheres.retain(|s| s.radius > 0.0);
    // Fillers: spheres of one cell around the inside points farthest from every sphere centre
    // that hold no outside volume (these only happen when no split helps).
    let cell = problem.solid.grid.cell;
    let inner = &problem.points[..problem.n_inner];
    while spheres.len() < n {
        let far = inner
            .iter()
            .copied()
            .filter(|p| problem.outside_volume(*p, cell) <= 1e-3 * sphere_volume(cell as f64))
            .max_by(|a, b| {
                let d = |p: &Vec3| {
                    spheres
                        .iter()
                        .map(|s| (*p - s.center).length_squared())
                        .fold(f32::INFINITY, f32::min)
                };
                d(a).total_cmp(&d(b))
            });
        let Some(c) = far.or_else(|| inner.first().copied()) else {
            return;
        };
        spheres.push(Sphere::new(c, 0.5 * cell));
    }
}

/// Two spheres that hold every ball of `cover` held by `s` alone (`count == 1`): the balls
/// split by 2-means seeded with their farthest pair, each half held by a sphere whose centre
/// minimises its outside volume (Nelder–Mead, radius = the farthest ball); `None` when fewer
/// than two balls are exclusive to `s`.
fn split_exclusive(
    s: &Sphere,
    count: &[u16],
    cover: &CoverPoints,
    problem: &Problem,
) -> Option<(Sphere, Sphere)> {
    let own: Vec<(Vec3, f32)> = cover
        .points
        .par_iter()
        .zip(cover.margins.par_iter())
        .zip(count.par_iter())
        .filter(|((p, m), c)| **c == 1 && cover::holds(s, **p, **m))
        .map(|((p, m), _)| (*p, *m))
        .collect();
    if own.len() < 2 {
        return None;
    }
    let farthest = |from: Vec3| {
        own.iter()
            .map(|o| o.0)
            .max_by(|a, b| {
                (*a - from)
                    .length_squared()
                    .total_cmp(&(*b - from).length_squared())
            })
            .unwrap_or(from)
    };
    let mut ca = farthest(s.center);
    let mut cb = farthest(ca);
    let mut side = vec![false; own.len()];
    for _ in 0..8 {
        let (mut sa, mut sb) = ((DVec3::ZERO, 0u64), (DVec3::ZERO, 0u64));
        for (o, b) in own.iter().zip(side.iter_mut()) {
            *b = (o.0 - cb).length_squared() < (o.0 - ca).length_squared();
            let acc = if *b { &mut sb } else { &mut sa };
            *acc = (acc.0 + o.0.as_dvec3(), acc.1 + 1);
        }
        if sa.1 == 0 || sb.1 == 0 {
            return None;
        }
        ca = (sa.0 / sa.1 as f64).as_vec3();
        cb = (sb.0 / sb.1 as f64).as_vec3();
    }
    let fit_half = |which: bool, start: Vec3| {
        let half: Vec<(Vec3, f32)> = own
            .iter()
            .zip(&side)
            .filter(|(_, b)| **b == which)
            .map(|(o, _)| *o)
            .collect();
        let radius = |c: Vec3| {
            half.iter()
                .map(|(p, m)| cover::needed_exact(c, *p, *m))
                .fold(0.0f32, f32::max)
        };
        let mut objective = |c: DVec3| {
            let c = c.as_vec3();
            problem.outside_volume(c, radius(c))
        };
        let step = (0.25 * radius(start)).max(problem.solid.grid.cell) as f64;
        let (c, _) =
            nelder_mead::minimize(&mut objective, start.as_dvec3(), step, problem.fit_evals);
        let c = c.as_vec3();
        Sphere::new(c, radius(c))
    };
    Some((fit_half(false, ca), fit_half(true, cb)))
}
