//! How well a sphere set bounds a solid.

use prt_scene::TriangleMesh;
use rayon::prelude::*;

use crate::SphereSet;
use crate::solid::{Grid, mesh_bounds, mesh_volume, sample_surface, voxelize};

/// Parameters of [`evaluate`].
#[derive(Clone, Debug, PartialEq)]
pub struct EvalConfig {
    /// Grid cells along the longest axis of the box around the union and the mesh.
    pub resolution: usize,
    /// Surface samples for the coverage check.
    pub n_surface_samples: usize,
    /// Seed of those samples (use one the fit did not use, for an independent check).
    pub seed: u64,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            resolution: 160,
            n_surface_samples: 100_000,
            seed: 0xe7a1,
        }
    }
}

/// The quality of a sphere set S for a solid O.
#[derive(Clone, Debug, PartialEq)]
pub struct FitQuality {
    /// E = Vol((∪S) \ O) / Vol(O): the volume of the union outside the object relative to the
    /// object's volume (overlaps count once). This is the number `prt bake spheres` reports.
    pub error_union: f64,
    /// Σ_s Vol(S_s \ O) / Vol(O): summed per-sphere outside volume (the paper's objective;
    /// overlapping outside regions count once per sphere), ≥ `error_union`.
    pub error_summed: f64,
    /// Vol(O) from the divergence theorem over the triangles.
    pub object_volume: f64,
    /// Fraction of surface samples inside at least one sphere (1 for a bounding set).
    pub surface_coverage: f64,
    /// Fraction of the object's inside cell centres inside at least one sphere.
    pub interior_coverage: f64,
    /// Edge of the evaluation grid's cells.
    pub cell: f32,
}

/// Measures `set` against the closed mesh `mesh`: both volumes on a midpoint-rule grid of
/// `config.resolution` cells along the longest axis (a cell counts as inside the object by ray
/// parity at its centre, inside the union when its centre is in a sphere), divided by the
/// exact mesh volume; coverage on fresh surface samples.
///
/// An empty set gives E = 0 with zero coverage; a mesh of zero volume gives infinite errors.
pub fn evaluate(mesh: &TriangleMesh, set: &SphereSet, config: &EvalConfig) -> FitQuality {
    let Some((mut lo, mut hi)) = mesh_bounds(mesh) else {
        return FitQuality {
            error_union: 0.0,
            error_summed: 0.0,
            object_volume: 0.0,
            surface_coverage: 0.0,
            interior_coverage: 0.0,
            cell: 0.0,
        };
    };
    if let Some((a, b)) = set.bounds() {
        lo = lo.min(a);
        hi = hi.max(b);
    }
    let grid = Grid::covering(lo, hi, config.resolution.max(4));
    let inside = voxelize(mesh, &grid);
    let [nx, ny, _] = grid.dims;
    let slab = nx * ny;
    let n_spheres = set.spheres.len();
    // Per z-slab: (union cells outside O, O cells in the union, O cells per sphere).
    let per_slab: Vec<(u64, u64, u64, Vec<u64>)> = inside
        .par_chunks(slab)
        .enumerate()
        .map(|(k, slab_inside)| {
            let mut in_union = vec![false; slab];
            let mut per_sphere = vec![0u64; n_spheres];
            let z = grid.origin.z + (k as f32 + 0.5) * grid.cell;
            for (s_idx, s) in set.spheres.iter().enumerate() {
                let dz = z - s.center.z;
                if dz.abs() > s.radius {
                    continue;
                }
                let rr = s.radius * s.radius - dz * dz;
                let yr = rr.sqrt();
                let Some((j0, j1)) = grid.centre_range(1, s.center.y - yr, s.center.y + yr) else {
                    continue;
                };
                for j in j0..=j1 {
                    let dy = grid.origin.y + (j as f32 + 0.5) * grid.cell - s.center.y;
                    let xx = rr - dy * dy;
                    if xx < 0.0 {
                        continue;
                    }
                    let xr = xx.sqrt();
                    let Some((i0, i1)) = grid.centre_range(0, s.center.x - xr, s.center.x + xr)
                    else {
                        continue;
                    };
                    for i in i0..=i1 {
                        let p = grid.center(i, j, k);
                        if (p - s.center).length_squared() <= s.radius * s.radius {
                            in_union[j * nx + i] = true;
                            per_sphere[s_idx] += slab_inside[j * nx + i] as u64;
                        }
                    }
                }
            }
            let mut outside = 0u64;
            let mut covered = 0u64;
            let mut object = 0u64;
            for (u, o) in in_union.iter().zip(slab_inside) {
                outside += (*u && !*o) as u64;
                covered += (*u && *o) as u64;
                object += *o as u64;
            }
            (outside, covered, object, per_sphere)
        })
        .collect();
    let mut outside = 0u64;
    let mut covered = 0u64;
    let mut object = 0u64;
    let mut per_sphere = vec![0u64; n_spheres];
    for (o, c, n, ps) in per_slab {
        outside += o;
        covered += c;
        object += n;
        for (a, b) in per_sphere.iter_mut().zip(ps) {
            *a += b;
        }
    }
    let h3 = grid.cell_volume();
    let volume = mesh_volume(mesh);
    let summed: f64 = set
        .spheres
        .iter()
        .zip(&per_sphere)
        .map(|(s, &n)| 4.0 / 3.0 * std::f64::consts::PI * (s.radius as f64).powi(3) - h3 * n as f64)
        .sum();
    let samples = sample_surface(mesh, config.n_surface_samples, config.seed);
    let n_in = samples.par_iter().filter(|p| set.contains(**p)).count();
    FitQuality {
        error_union: h3 * outside as f64 / volume,
        error_summed: summed / volume,
        object_volume: volume,
        surface_coverage: if samples.is_empty() {
            1.0
        } else {
            n_in as f64 / samples.len() as f64
        },
        interior_coverage: if object == 0 {
            1.0
        } else {
            covered as f64 / object as f64
        },
        cell: grid.cell,
    }
}
