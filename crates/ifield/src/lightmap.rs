//! GI per texel on a lightmap: the option beside the per-vertex synthesis of [`crate::gi`].
//!
//! **Layout.** Every triangle carries its own chart: the lattice of barycentric points
//! `(1 − u − v, u, v)` with `u = i/S`, `v = j/S`, `i + j ≤ S` (`S` = [`Lightmap::res`],
//! `(S + 1)(S + 2)/2` texels per triangle), shaded by linear interpolation over the lattice's
//! sub-triangles ([`Lightmap::sample`]). A texel's value is independent of the mesh's
//! tessellation, so a coarse mesh (the Cornell box's two triangles per wall) gets shadow
//! edges and corners that per-vertex Gouraud shading cannot show. Charts do not share
//! texels along edges, so neighbouring triangles can differ by noise along a shared edge.
//! [`Lightmap::atlas`] lays the charts out in an image for inspection: one
//! `(S + 1) × (S + 1)` cell per triangle, row-major, texel `(i, j)` at cell pixel
//! `(i, S − j)`, black outside the chart.
//!
//! **Solution.** The estimator of the vertices ([`crate::gi::solve_timed`]), evaluated at
//! each texel: exact unoccluded irradiance × a visibility ratio from `light_samples` i-field
//! visibility queries, plus indirect irradiance final-gathered through the field. The photons
//! deposit into the texels, as the paper's slides do \[I\] (the lattice's three points
//! around a hit, by interpolation weight, each normalised by its kernel's area), and the
//! gather reads them there; with `gather = 0` a texel's deposits are its indirect term.
//! Against depositing into the vertices and gathering from those (measured, Cornell box,
//! 200k photons, 2,048-sample reference at about 1,000 texels): indirect 12.2 → 7.5 % (mean
//! ratio 0.966 → 0.991) on Mitsuba's 36-triangle box at S = 24, 8.9 → 7.8 % on the box split
//! 4× at S = 4. Every texel lies strictly inside its triangle: the lattice point
//! is moved towards the triangle's centroid by [`crate::gi::NUDGE_REL`] of the scene
//! diagonal (at most half the way), so that no texel sits on the line where two surfaces
//! meet (see [`crate::gi::GiScene::eval_points`]). Its normal is the vertex normals
//! interpolated there. Texel `i` draws from its own random streams (`seed ^`
//! [`LIGHTMAP_STREAM`]), so a lightmap does not repeat the vertices' samples.

use glam::Vec3;

use crate::gi::{
    DepositSlots, GATHER_STREAM, GiConfig, GiRays, GiScene, GiTimings, direct_points,
    gathered_indirect, nudged, segment_visibility, trace_photons_through,
};

/// Largest [`Lightmap::res`] (texels per triangle edge).
pub const MAX_LIGHTMAP_RES: u32 = 64;

/// Most texels of one lightmap (all triangles), 2²⁴: a bound on the memory and time a
/// `--lightmap-res` can ask for on a large mesh.
pub const MAX_LIGHTMAP_TEXELS: usize = 1 << 24;

/// Stream of the texels' random numbers (direct `seed ^ LIGHTMAP_STREAM`, gather
/// `seed ^ LIGHTMAP_STREAM ^ GATHER_STREAM`).
pub const LIGHTMAP_STREAM: u64 = 0x6c69_6768_746d_6170;

/// Why a lightmap cannot be made.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum LightmapError {
    /// The resolution is 0 or above [`MAX_LIGHTMAP_RES`].
    #[error("lightmap resolution {0} is not in 1..={MAX_LIGHTMAP_RES}")]
    Resolution(u32),
    /// More than [`MAX_LIGHTMAP_TEXELS`] texels.
    #[error(
        "a lightmap of {res} texels per edge on {triangles} triangles has {texels} texels, more than {MAX_LIGHTMAP_TEXELS}: lower the resolution"
    )]
    TooLarge {
        /// Texels per edge.
        res: u32,
        /// Triangles.
        triangles: usize,
        /// Texels asked for.
        texels: u128,
    },
}

/// A lightmap: per triangle, per lattice texel, the irradiance terms and outgoing radiance.
#[derive(Clone, Debug, PartialEq)]
pub struct Lightmap {
    /// Texels per triangle edge `S` (the lattice has `S + 1` points along each edge).
    pub res: u32,
    /// Occluded direct irradiance per texel (triangle-major, [`Lightmap::texel`] order).
    pub direct: Vec<Vec3>,
    /// Indirect irradiance per texel.
    pub indirect: Vec<Vec3>,
    /// Outgoing radiance `L_e + ρ/π (direct + indirect)` per texel.
    pub radiance: Vec<Vec3>,
}

/// Texels of one triangle's chart at resolution `res`.
pub const fn texels_per_triangle(res: u32) -> usize {
    let r = res as usize;
    (r + 1) * (r + 2) / 2
}

/// Texels of a lightmap of `res` on `n_triangles` (no overflow).
pub const fn lightmap_texels(res: u32, n_triangles: usize) -> u128 {
    n_triangles as u128 * texels_per_triangle(res) as u128
}

/// Index within a chart of lattice point `(i, j)`, `i + j ≤ res`: rows of constant `j`.
#[inline]
fn chart_index(res: u32, i: u32, j: u32) -> usize {
    let (r, i, j) = (res as usize, i as usize, j as usize);
    // Rows 0..j hold (r + 1) + r + … + (r + 2 − j) points.
    j * (r + 1) - j * (j.saturating_sub(1)) / 2 + i
}

impl Lightmap {
    /// The index of texel `(i, j)` of triangle `t`.
    #[inline]
    pub fn texel(&self, t: usize, i: u32, j: u32) -> usize {
        t * texels_per_triangle(self.res) + chart_index(self.res, i, j)
    }

    /// Triangles covered.
    pub fn n_triangles(&self) -> usize {
        self.radiance.len() / texels_per_triangle(self.res)
    }

    /// The lattice's linear interpolation of `values` (one per texel) at barycentrics
    /// `bary` (of vertices 0, 1, 2; summing to 1) of triangle `t`. Needs `res ≥ 1` (as
    /// [`solve_lightmap`] makes) and `t` below [`Lightmap::n_triangles`].
    pub fn sample_values(&self, values: &[Vec3], t: usize, bary: [f32; 3]) -> Vec3 {
        debug_assert!(self.res >= 1, "lightmap resolution 0");
        lattice_weights(self.res, bary)
            .iter()
            .map(|&(i, j, w)| values[self.texel(t, i, j)] * w)
            .sum()
    }

    /// The outgoing radiance at barycentrics `bary` of triangle `t`.
    pub fn sample(&self, t: usize, bary: [f32; 3]) -> Vec3 {
        self.sample_values(&self.radiance, t, bary)
    }

    /// The charts laid out in an image (module docs): `(width, height, texels)` row-major.
    pub fn atlas(&self) -> (u32, u32, Vec<[f32; 3]>) {
        let n = self.n_triangles();
        let cell = self.res as usize + 1;
        let cols = (n as f64).sqrt().ceil().max(1.0) as usize;
        let rows = n.div_ceil(cols).max(1);
        let (w, h) = (cols * cell, rows * cell);
        let mut img = vec![[0.0f32; 3]; w * h];
        for t in 0..n {
            let (cx, cy) = ((t % cols) * cell, (t / cols) * cell);
            for j in 0..=self.res {
                for i in 0..=self.res - j {
                    let y = cy + (self.res - j) as usize;
                    img[y * w + cx + i as usize] = self.radiance[self.texel(t, i, j)].to_array();
                }
            }
        }
        (w as u32, h as u32, img)
    }
}

/// The three lattice points `(i, j)` around barycentrics `bary` at resolution `res ≥ 1`,
/// with their linear interpolation weights (summing to 1).
fn lattice_weights(res: u32, bary: [f32; 3]) -> [(u32, u32, f32); 3] {
    let r = res as f32;
    let u = (bary[1] * r).clamp(0.0, r);
    let v = (bary[2] * r).clamp(0.0, r);
    // The lattice cell below (u, v), kept inside the chart (a point on or, by rounding,
    // beyond the edge u + v = S falls in the last cell's lower triangle).
    let mut i0 = (u as u32).min(res - 1);
    let mut j0 = (v as u32).min(res - 1);
    while i0 + j0 > res - 1 {
        if i0 >= j0 { i0 -= 1 } else { j0 -= 1 }
    }
    let (fu, fv) = (u - i0 as f32, v - j0 as f32);
    if fu + fv <= 1.0 || i0 + j0 + 2 > res {
        let (fu, fv) = if fu + fv > 1.0 {
            let s = fu + fv;
            (fu / s, fv / s)
        } else {
            (fu, fv)
        };
        [(i0, j0, 1.0 - fu - fv), (i0 + 1, j0, fu), (i0, j0 + 1, fv)]
    } else {
        [
            (i0 + 1, j0 + 1, fu + fv - 1.0),
            (i0, j0 + 1, 1.0 - fu),
            (i0 + 1, j0, 1.0 - fv),
        ]
    }
}

/// The texels as photon deposit slots ([`crate::gi`]'s vertices, one level finer): a
/// deposit goes to the three lattice points around the hit with their interpolation
/// weights, on the front side when at least two of the hit triangle's vertices face the
/// photon; a texel's kernel area is a third of the area of each lattice sub-triangle it is
/// a corner of.
pub(crate) fn texel_slots(scene: &GiScene, res: u32) -> DepositSlots<'_> {
    let per = texels_per_triangle(res);
    let mut area = vec![0.0f64; scene.triangles.len() * per];
    for t in 0..scene.triangles.len() {
        let a = f64::from(scene.area_normal(t).0) / f64::from(res * res) / 3.0;
        let base = t * per;
        for j in 0..res {
            for i in 0..res - j {
                for (ii, jj) in [(i, j), (i + 1, j), (i, j + 1)] {
                    area[base + chart_index(res, ii, jj)] += a;
                }
                if i + j + 2 <= res {
                    for (ii, jj) in [(i + 1, j + 1), (i, j + 1), (i + 1, j)] {
                        area[base + chart_index(res, ii, jj)] += a;
                    }
                }
            }
        }
    }
    DepositSlots {
        area,
        slots: Box::new(move |tri, w, front| {
            let side = usize::from(front.count_ones() < 2);
            lattice_weights(res, w)
                .map(|(i, j, wk)| (tri as usize * per + chart_index(res, i, j), wk, side))
        }),
    }
}

/// Checks `res` and the texel count for `n_triangles`.
pub fn check_lightmap(res: u32, n_triangles: usize) -> Result<(), LightmapError> {
    if res == 0 || res > MAX_LIGHTMAP_RES {
        return Err(LightmapError::Resolution(res));
    }
    let texels = lightmap_texels(res, n_triangles);
    if texels > MAX_LIGHTMAP_TEXELS as u128 {
        return Err(LightmapError::TooLarge {
            res,
            triangles: n_triangles,
            texels,
        });
    }
    Ok(())
}

/// The texels' world positions and unit normals, triangle-major (module docs).
pub fn lightmap_points(scene: &GiScene, res: u32) -> (Vec<Vec3>, Vec<Vec3>) {
    let step = scene.nudge_step();
    let per = texels_per_triangle(res);
    let mut points = Vec::with_capacity(scene.triangles.len() * per);
    let mut normals = Vec::with_capacity(scene.triangles.len() * per);
    for (t, tri) in scene.triangles.iter().enumerate() {
        let q = scene.tri(t);
        let c = (q[0] + q[1] + q[2]) / 3.0;
        let (_, ng) = scene.area_normal(t);
        let nv = tri.map(|v| scene.normals.get(v as usize).copied().unwrap_or(ng));
        for j in 0..=res {
            for i in 0..=res - j {
                let (u, v) = (i as f32 / res as f32, j as f32 / res as f32);
                let p = q[0] * (1.0 - u - v) + q[1] * u + q[2] * v;
                let p = nudged(p, c - p, step);
                let n = (nv[0] * (1.0 - u - v) + nv[1] * u + nv[2] * v)
                    .try_normalize()
                    .unwrap_or(ng);
                points.push(p);
                normals.push(n);
            }
        }
    }
    (points, normals)
}

/// Solves the GI at every texel of a lightmap of `res` texels per edge (module docs), with
/// the time of each part.
pub fn solve_lightmap(
    scene: &GiScene,
    rays: &dyn GiRays,
    cfg: &GiConfig,
    res: u32,
) -> Result<(Lightmap, GiTimings), LightmapError> {
    check_lightmap(res, scene.triangles.len())?;
    let t0 = std::time::Instant::now();
    let groups = scene.light_groups();
    let lights = scene.lights();
    let vis = segment_visibility(rays, cfg.eps);
    let (points, normals) = lightmap_points(scene, res);
    let seed = cfg.seed ^ LIGHTMAP_STREAM;
    let direct = direct_points(scene, &groups, &points, &normals, cfg, seed, &vis);
    let t1 = std::time::Instant::now();
    let slots = texel_slots(scene, res);
    let (deposits, _) = trace_photons_through(scene, &lights, rays, cfg, &slots);
    let t2 = std::time::Instant::now();
    let per = texels_per_triangle(res);
    let mut map = Lightmap {
        res,
        direct: direct.iter().map(|d| d.1).collect(),
        indirect: Vec::new(),
        radiance: Vec::new(),
    };
    map.indirect = gathered_indirect(
        scene,
        rays,
        cfg,
        &groups,
        (&points, &normals),
        seed ^ GATHER_STREAM,
        (deposits, &slots),
        &vis,
    );
    let t3 = std::time::Instant::now();
    map.radiance = (0..points.len())
        .map(|x| {
            let t = x / per;
            scene.emission[t]
                + scene.albedo[t] / std::f32::consts::PI * (map.direct[x] + map.indirect[x])
        })
        .collect();
    Ok((
        map,
        GiTimings {
            direct_s: (t1 - t0).as_secs_f64(),
            photons_s: (t2 - t1).as_secs_f64(),
            gather_s: (t3 - t2).as_secs_f64(),
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map_of(res: u32, n_triangles: usize) -> Lightmap {
        let n = n_triangles * texels_per_triangle(res);
        Lightmap {
            res,
            direct: vec![Vec3::ZERO; n],
            indirect: vec![Vec3::ZERO; n],
            radiance: vec![Vec3::ZERO; n],
        }
    }

    /// The chart index enumerates the lattice row by row without gaps or repeats.
    #[test]
    fn chart_indices_enumerate_the_lattice() {
        for res in [1, 2, 3, 7, 64] {
            let mut k = 0;
            for j in 0..=res {
                for i in 0..=res - j {
                    assert_eq!(chart_index(res, i, j), k, "res {res} ({i}, {j})");
                    k += 1;
                }
            }
            assert_eq!(k, texels_per_triangle(res));
        }
    }

    /// Sampling reproduces any function linear in the barycentrics exactly (up to f32), at
    /// the texels themselves, inside, on the edges and at the corners, in both sub-triangles
    /// of a lattice cell.
    #[test]
    fn sampling_reproduces_linear_functions() {
        let f = |b: [f32; 3]| Vec3::new(2.0 * b[0] + 3.0 * b[1] - b[2], b[1], 5.0 * b[2] + 1.0);
        for res in [1, 2, 5, 16] {
            let mut m = map_of(res, 2);
            for t in 0..2 {
                for j in 0..=res {
                    for i in 0..=res - j {
                        let (u, v) = (i as f32 / res as f32, j as f32 / res as f32);
                        let x = m.texel(t, i, j);
                        m.radiance[x] = f([1.0 - u - v, u, v]) * (t + 1) as f32;
                    }
                }
            }
            let mut probes = vec![
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
                [0.5, 0.5, 0.0],
            ];
            for a in 0..=20 {
                for b in 0..=20 - a {
                    let (u, v) = (a as f32 / 20.0, b as f32 / 20.0);
                    probes.push([1.0 - u - v, u, v]);
                }
            }
            for bary in probes {
                for t in 0..2 {
                    let got = m.sample(t, bary);
                    let want = f(bary) * (t + 1) as f32;
                    assert!(
                        (got - want).abs().max_element() < 1e-4,
                        "res {res} {bary:?}: {got} vs {want}"
                    );
                }
            }
        }
    }

    /// Texels lie inside their triangle, off its edges, and an atlas cell shows its chart.
    #[test]
    fn texels_lie_inside_their_triangles_and_the_atlas_shows_them() {
        let scene = GiScene {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0)],
            normals: vec![Vec3::Z; 4],
            triangles: vec![[0, 1, 2], [1, 3, 2]],
            albedo: vec![Vec3::splat(0.5); 2],
            emission: vec![Vec3::ZERO; 2],
            object: vec![0, 0],
        };
        let (p, n) = lightmap_points(&scene, 4);
        assert_eq!(p.len(), 2 * texels_per_triangle(4));
        for (k, (x, nx)) in p.iter().zip(&n).enumerate() {
            assert_eq!(*nx, Vec3::Z);
            assert!(
                x.z == 0.0 && x.x > 0.0 && x.y > 0.0 && x.x < 1.0 && x.y < 1.0,
                "{k}: {x}"
            );
            if k < texels_per_triangle(4) {
                assert!(x.x + x.y < 1.0, "{k}: {x}");
            } else {
                assert!(x.x + x.y > 1.0, "{k}: {x}");
            }
        }
        let mut m = map_of(4, 2);
        for (x, r) in m.radiance.iter_mut().enumerate() {
            *r = Vec3::splat(x as f32 + 1.0);
        }
        let (w, h, img) = m.atlas();
        assert_eq!((w, h), (10, 5));
        assert_eq!(img[4 * 10], [1.0; 3]); // texel (0, 0) of triangle 0 at its cell's bottom left
        assert_eq!(img[0], [m.radiance[m.texel(0, 0, 4)].x; 3]); // (0, S) at the top left
        assert_eq!(img[4 * 10 + 4], [5.0; 3]); // (4, 0)
        assert_eq!(img[9], [0.0; 3]); // outside the chart
    }

    #[test]
    fn sizes_are_bounded() {
        assert_eq!(check_lightmap(0, 10), Err(LightmapError::Resolution(0)));
        assert_eq!(check_lightmap(65, 10), Err(LightmapError::Resolution(65)));
        assert!(check_lightmap(64, 10).is_ok());
        assert!(matches!(
            check_lightmap(64, 10_000),
            Err(LightmapError::TooLarge { .. })
        ));
    }
}
