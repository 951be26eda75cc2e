//! The global lighting basis: the texels of a 6×N×N cube map (N = 32 gives the
//! dissertation's 6,144 directions), their exact solid angles and 2×2 sub-directions, and
//! lighting vectors projected from lat-long environment maps with a rotation.

use glam::{Mat3, Vec3};
use prt_envmap::{CubeFace, CubeMap, EnvironmentMap};
use rayon::prelude::*;

/// The dissertation's cube-map edge: 6×32×32 = 6,144 global directions (§4.3, [D]).
pub const DEFAULT_FACE_SIZE: u32 = 32;

/// Largest accepted face edge: column indices are stored as `u16`, so `6·N²` must stay
/// below 65,536 (N ≤ 104); 64 keeps bakes bounded (24,576 texels, 98,304 rays per vertex).
pub const MAX_FACE_SIZE: u32 = 64;

/// Sub-directions per texel (2×2 supersampling): matrix entries are multiples of ¼ of the
/// texel's solid angle.
pub const SUBSAMPLES: usize = 4;

/// The texels of a cube map of edge `face_size`: directions, solid angles and sub-directions.
///
/// Texel `k = face·N² + j·N + i` is texel `(i, j)` of face `face` in [`CubeMap`] order and
/// orientation (`prt_scene::cube_direction`). Its sub-direction `q = 2b + a` (`a, b ∈ {0,1}`)
/// passes through face coordinates `s = (i + (a + ½)/2)/N`, `t = (j + (b + ½)/2)/N`.
#[derive(Clone, Debug, PartialEq)]
pub struct CubeBasis {
    /// Edge length N of each face.
    pub face_size: u32,
    /// Unit direction through each texel centre, `6·N²` of them.
    pub directions: Vec<Vec3>,
    /// Exact solid angle of each texel in steradians (sums to 4π).
    pub solid_angles: Vec<f32>,
    /// [`SUBSAMPLES`] unit sub-directions per texel, texel-major.
    pub sub_directions: Vec<Vec3>,
}

/// `∫∫ dA / (1 + x² + y²)^{3/2}` from the face centre to `(x, y)`: the corner term of the
/// exact solid angle of a rectangle on the cube face `z = 1` (the standard cube-map texel
/// solid-angle formula, e.g. Driscoll 2012, "Cubemap texel solid angle").
fn area_element(x: f64, y: f64) -> f64 {
    (x * y).atan2((x * x + y * y + 1.0).sqrt())
}

/// Exact solid angle of texel `(i, j)` on a face of edge `n`.
pub fn texel_solid_angle(n: u32, i: u32, j: u32) -> f64 {
    let h = 2.0 / f64::from(n);
    let (x0, y0) = (f64::from(i) * h - 1.0, f64::from(j) * h - 1.0);
    let (x1, y1) = (x0 + h, y0 + h);
    area_element(x1, y1) - area_element(x0, y1) - area_element(x1, y0) + area_element(x0, y0)
}

impl CubeBasis {
    /// The basis of edge `face_size` (`1..=MAX_FACE_SIZE`; panics otherwise, a programming
    /// error: user-typed sizes are checked by the caller).
    pub fn new(face_size: u32) -> Self {
        assert!(
            (1..=MAX_FACE_SIZE).contains(&face_size),
            "cube face size {face_size} outside 1..={MAX_FACE_SIZE}"
        );
        let n = face_size;
        let n_texels = 6 * (n * n) as usize;
        let mut directions = Vec::with_capacity(n_texels);
        let mut solid_angles = Vec::with_capacity(n_texels);
        let mut sub_directions = Vec::with_capacity(n_texels * SUBSAMPLES);
        let nf = n as f32;
        for face in CubeFace::ALL {
            for j in 0..n {
                for i in 0..n {
                    let (s, t) = ((i as f32 + 0.5) / nf, (j as f32 + 0.5) / nf);
                    directions.push(prt_scene::cube_direction(face, s, t));
                    solid_angles.push(texel_solid_angle(n, i, j) as f32);
                    for b in 0..2 {
                        for a in 0..2 {
                            let s = (i as f32 + (a as f32 + 0.5) / 2.0) / nf;
                            let t = (j as f32 + (b as f32 + 0.5) / 2.0) / nf;
                            sub_directions.push(prt_scene::cube_direction(face, s, t));
                        }
                    }
                }
            }
        }
        CubeBasis {
            face_size,
            directions,
            solid_angles,
            sub_directions,
        }
    }

    /// Number of texels (global directions), `6·N²`.
    pub fn n_texels(&self) -> usize {
        self.directions.len()
    }

    /// The per-column constants `c_k = Δω_k / 4`: entry `(j, k)` of a transfer matrix is
    /// `level · c_k` with `level ∈ {1, 2, 3, 4}` visible sub-directions.
    pub fn column_scales(&self) -> Vec<f32> {
        self.solid_angles
            .iter()
            .map(|&w| w / SUBSAMPLES as f32)
            .collect()
    }
}

/// A lighting vector `L ∈ R^{6N²}` (RGB): the mean radiance over each texel of a cube map.
#[derive(Clone, Debug, PartialEq)]
pub struct CubeLighting {
    /// Edge length N.
    pub face_size: u32,
    /// Radiance per texel, in [`CubeBasis`] order.
    pub texels: Vec<[f32; 3]>,
}

impl CubeLighting {
    /// Flattens a [`CubeMap`] into basis order.
    pub fn from_cube(cube: &CubeMap) -> Self {
        CubeLighting {
            face_size: cube.face_size,
            texels: cube.faces.concat(),
        }
    }

    /// Lighting of `face_size` from a lat-long map rotated by `rotation` (`world_from_env`:
    /// radiance arriving from `d` in `map` arrives from `rotation · d`), each texel the
    /// solid-angle-weighted mean of `supersample²` bilinear samples
    /// (`prt_envmap::cube_from_fn`).
    pub fn from_latlong(
        map: &EnvironmentMap,
        face_size: u32,
        rotation: Mat3,
        supersample: u32,
    ) -> Self {
        let inv = rotation.transpose();
        let cube = prt_envmap::cube_from_fn(face_size, supersample, |d| {
            prt_envmap::sample_bilinear(map, inv * d)
        });
        Self::from_cube(&cube)
    }

    /// `c_k · L_k` per texel as 4-lane values (RGB, 0): the input of every relighting kernel.
    pub fn scaled(&self, column_scales: &[f32]) -> Vec<glam::Vec4> {
        self.texels
            .par_iter()
            .zip(column_scales)
            .map(|(l, &c)| glam::Vec4::new(l[0] * c, l[1] * c, l[2] * c, 0.0))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// f64 sums of 6,144 f32-rounded solid angles.
    const TOL_SPHERE: f64 = 1e-5;

    #[test]
    fn solid_angles_sum_to_sphere() {
        for n in [1, 2, 7, 32] {
            let b = CubeBasis::new(n);
            let total: f64 = b.solid_angles.iter().map(|&w| f64::from(w)).sum();
            assert!(
                (total - 4.0 * std::f64::consts::PI).abs() < TOL_SPHERE,
                "n = {n}: {total}"
            );
        }
    }

    #[test]
    fn one_texel_face_is_a_sixth_of_the_sphere() {
        let w = texel_solid_angle(1, 0, 0);
        assert!((w - 4.0 * std::f64::consts::PI / 6.0).abs() < 1e-12);
    }

    #[test]
    fn sub_directions_stay_in_their_texel() {
        let b = CubeBasis::new(8);
        for (k, d) in b.sub_directions.iter().enumerate() {
            let (face, s, t) = prt_scene::cube_face_st(*d);
            let n = 8.0;
            let (i, j) = ((s * n) as usize, (t * n) as usize);
            assert_eq!(face as usize * 64 + j * 8 + i, k / SUBSAMPLES);
        }
    }
}
