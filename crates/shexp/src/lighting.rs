//! Band-limited environment lighting for SHEXP shading.
//!
//! Diffuse shading needs `LH(N) = H(N) * L` per receiver, where `H(N)` is the clamped
//! cosine (÷π) about the normal: then exit radiance for albedo ρ is `ρ · LH(N) · g`
//! with `g` the receiver's SH visibility. As in the paper, `LH` is precomputed on a
//! cube map indexed by the normal ([`LhCubeMap`]), which removes the per-receiver SH
//! product; it is looked up bilinearly within a face.
//!
//! Glossy shading uses a normalised Phong lobe as a zonal harmonic about the
//! reflection direction: `R = Σ_lm √(4π/(2l+1)) b_l y_lm(r) (L * g)_lm`, one SH
//! product per receiver ([`shade_glossy`]).

use glam::Vec3;
use prt_scene::{CubeFace, cube_direction, cube_face_st};
use prt_sh::{MAX_COEFFS, ShLight, TripleProduct, clamped_cosine_zh, n_coeffs, rotate_zonal};

/// `LH(N) = H(N) * L` for every normal direction, on a cube map.
#[derive(Clone, Debug)]
pub struct LhCubeMap {
    n_bands: usize,
    face_size: usize,
    /// Per texel: `3 × n²` floats (channel-major).
    data: Vec<f32>,
}

impl LhCubeMap {
    /// Builds the map with `face_size²` texels per face (`LH` is a smooth polynomial of
    /// the normal; [`crate::frame::LH_FACE_SIZE`] = 64 keeps the bilinear error ≲ 0.3%).
    pub fn build(tensor: &TripleProduct, lighting: &ShLight, face_size: usize) -> Self {
        let n = lighting.n_bands();
        assert_eq!(
            tensor.n_bands(),
            n,
            "tensor and lighting band counts differ"
        );
        let nc = n_coeffs(n);
        let h_zh: Vec<f32> = clamped_cosine_zh(n)
            .iter()
            .map(|h| (h / std::f64::consts::PI) as f32)
            .collect();
        let mut data = vec![0.0f32; 6 * face_size * face_size * 3 * nc];
        let mut h = [0.0f32; MAX_COEFFS];
        for face in 0..6 {
            for j in 0..face_size {
                for i in 0..face_size {
                    let s = (i as f32 + 0.5) / face_size as f32;
                    let t = (j as f32 + 0.5) / face_size as f32;
                    let normal = cube_direction(CubeFace::from_index(face), s, t);
                    rotate_zonal(&h_zh, normal.to_array(), &mut h[..nc]);
                    let texel = ((face * face_size + j) * face_size + i) * 3 * nc;
                    for c in 0..3 {
                        let out = &mut data[texel + c * nc..texel + (c + 1) * nc];
                        tensor.product(&h[..nc], lighting.channel(c), out);
                    }
                }
            }
        }
        LhCubeMap {
            n_bands: n,
            face_size,
            data,
        }
    }

    /// Band count.
    pub fn n_bands(&self) -> usize {
        self.n_bands
    }

    /// Writes `LH(normal)` (3 × n², channel-major) into `out`, bilinearly interpolated
    /// within the face the normal hits (clamped at face edges).
    pub fn lookup(&self, normal: Vec3, out: &mut [f32]) {
        let nc = n_coeffs(self.n_bands);
        let (face, s, t) = cube_face_st(normal);
        let fs = self.face_size;
        let x = (s * fs as f32 - 0.5).clamp(0.0, (fs - 1) as f32);
        let y = (t * fs as f32 - 0.5).clamp(0.0, (fs - 1) as f32);
        let (i0, j0) = (x as usize, y as usize);
        let (i1, j1) = ((i0 + 1).min(fs - 1), (j0 + 1).min(fs - 1));
        let (fx, fy) = (x - i0 as f32, y - j0 as f32);
        let f = face as usize;
        let texel = |i: usize, j: usize| &self.data[((f * fs + j) * fs + i) * 3 * nc..][..3 * nc];
        let (a, b, c, d) = (texel(i0, j0), texel(i1, j0), texel(i0, j1), texel(i1, j1));
        let (wa, wb, wc, wd) = (
            (1.0 - fx) * (1.0 - fy),
            fx * (1.0 - fy),
            (1.0 - fx) * fy,
            fx * fy,
        );
        for k in 0..3 * nc {
            out[k] = wa * a[k] + wb * b[k] + wc * c[k] + wd * d[k];
        }
    }

    /// `LH(normal) · g` per channel: exit radiance for albedo 1.
    #[inline]
    pub fn shade(&self, normal: Vec3, g: &[f32]) -> [f32; 3] {
        let nc = n_coeffs(self.n_bands);
        let mut lh = [0.0f32; 3 * MAX_COEFFS];
        self.lookup(normal, &mut lh);
        std::array::from_fn(|c| prt_sh::dot(&lh[c * nc..(c + 1) * nc], &g[..nc]))
    }
}

/// Exact `LH(normal)` without the cube map (reference for tests): `H(N) * L`.
pub fn lh_exact(tensor: &TripleProduct, lighting: &ShLight, normal: Vec3) -> Vec<f32> {
    let n = lighting.n_bands();
    let nc = n_coeffs(n);
    let h_zh: Vec<f32> = clamped_cosine_zh(n)
        .iter()
        .map(|h| (h / std::f64::consts::PI) as f32)
        .collect();
    let mut h = vec![0.0f32; nc];
    rotate_zonal(&h_zh, normal.to_array(), &mut h);
    let mut out = vec![0.0f32; 3 * nc];
    for c in 0..3 {
        tensor.product(&h, lighting.channel(c), &mut out[c * nc..(c + 1) * nc]);
    }
    out
}

/// A normalised Phong lobe `(s+1)/(2π) · max(cos θ, 0)^s` as zonal harmonics, built
/// once per exponent and rotated per receiver to its reflection direction.
#[derive(Clone, Debug)]
pub struct GlossyLobe {
    zh: Vec<f32>,
}

impl GlossyLobe {
    /// The lobe of Phong `exponent` on `n_bands` bands.
    pub fn new(n_bands: usize, exponent: f32) -> Self {
        GlossyLobe {
            zh: prt_sh::phong_lobe_zh(n_bands, exponent as f64)
                .iter()
                .map(|&x| x as f32)
                .collect(),
        }
    }

    /// Glossy exit radiance for visibility `g` and reflection direction `reflect_dir`:
    /// `Σ b_l √(4π/(2l+1)) y_lm(r) (L * g)_lm`, one SH product per channel.
    pub fn shade(
        &self,
        tensor: &TripleProduct,
        lighting: &ShLight,
        g: &[f32],
        reflect_dir: Vec3,
    ) -> [f32; 3] {
        let nc = n_coeffs(self.zh.len());
        let mut lobe = [0.0f32; MAX_COEFFS];
        rotate_zonal(&self.zh, reflect_dir.to_array(), &mut lobe[..nc]);
        let mut lg = [0.0f32; MAX_COEFFS];
        std::array::from_fn(|c| {
            tensor.product(lighting.channel(c), &g[..nc], &mut lg[..nc]);
            prt_sh::dot(&lobe[..nc], &lg[..nc])
        })
    }
}

/// Glossy exit radiance through a normalised Phong lobe of `exponent` about the
/// reflection direction `reflect_dir` (builds a [`GlossyLobe`]; reuse one when shading
/// many receivers).
pub fn shade_glossy(
    tensor: &TripleProduct,
    lighting: &ShLight,
    g: &[f32],
    reflect_dir: Vec3,
    exponent: f32,
) -> [f32; 3] {
    GlossyLobe::new(lighting.n_bands(), exponent).shade(tensor, lighting, g, reflect_dir)
}
