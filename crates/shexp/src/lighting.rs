//! Band-limited environment lighting for SHEXP shading.
//!
//! Diffuse shading needs `LH(N) = H(N) * L` per receiver, where `H(N)` is the clamped
//! cosine (÷π) about the normal: then exit radiance for albedo ρ is `ρ · LH(N) · g`
//! with `g` the receiver's SH visibility. As in the paper, `LH` is precomputed on a
//! cube map indexed by the normal ([`LhCubeMap`]), which removes the per-receiver SH
//! product; it is looked up bilinearly within a face.
//!
//! Glossy shading uses a normalised Phong lobe as a zonal harmonic about the
//! reflection direction: `R = Σ_lm √(4π/(2l+1)) b_l y_lm(r) (L * g)_lm`. The reference
//! path ([`GlossyLobe::shade`], [`shade_glossy`]) does one SH product per channel and
//! receiver; [`GlossyCubeMap`] tabulates `B_r * L` by the reflection direction (one map
//! per Phong exponent, dissertation eq. 3.49) so a receiver costs one lookup and a dot
//! product, as for diffuse.

use glam::Vec3;
use prt_scene::{CubeFace, cube_direction, cube_face_st};
use prt_sh::{MAX_COEFFS, ShLight, TripleProduct, clamped_cosine_zh, n_coeffs, rotate_zonal};

/// The four bilinear taps of a direction on a [`ShCubeTable`]: the start of each texel's
/// `3 × n²` floats in the table's data, and its weight ([`LhCubeMap::taps_block`]).
pub(crate) type Taps = ([usize; 4], [f32; 4]);

/// `3 × n²` floats per direction on a cube map (channel-major per texel), bilinear
/// within a face: the storage of [`LhCubeMap`] and [`GlossyCubeMap`].
///
/// The texels start at a 64-byte boundary of `data` (`start` floats in), so that a texel
/// of 4 bands (192 bytes) spans three cache lines, not four: the map does not fit the
/// cache, and the frame kernels' lookups are mostly misses.
#[derive(Debug)]
struct ShCubeTable {
    n_bands: usize,
    face_size: usize,
    /// Index in `data` of texel 0's first float (below 16).
    start: usize,
    data: Vec<f32>,
}

/// Floats per 64-byte cache line.
const LINE_FLOATS: usize = 16;

/// A zeroed buffer of `len` floats after up to `LINE_FLOATS − 1` of padding, and where
/// the first float at a 64-byte boundary lies.
fn line_aligned(len: usize) -> (Vec<f32>, usize) {
    let data = vec![0.0f32; len + LINE_FLOATS];
    let misalign = (data.as_ptr() as usize / std::mem::size_of::<f32>()) % LINE_FLOATS;
    (data, (LINE_FLOATS - misalign) % LINE_FLOATS)
}

impl Clone for ShCubeTable {
    /// A copy whose texels start at a 64-byte boundary of its own buffer.
    fn clone(&self) -> Self {
        let len = self.data.len() - LINE_FLOATS;
        let (mut data, start) = line_aligned(len);
        data[start..start + len].copy_from_slice(&self.data[self.start..self.start + len]);
        ShCubeTable {
            n_bands: self.n_bands,
            face_size: self.face_size,
            start,
            data,
        }
    }
}

impl ShCubeTable {
    /// Fills every texel with `texel(direction, out)` (`out`: `3 × n²`).
    fn build(n_bands: usize, face_size: usize, mut texel: impl FnMut(Vec3, &mut [f32])) -> Self {
        assert!(
            face_size > 0,
            "a cube map needs at least one texel per face"
        );
        let nc = n_coeffs(n_bands);
        let (mut data, start) = line_aligned(6 * face_size * face_size * 3 * nc);
        for face in 0..6 {
            for j in 0..face_size {
                for i in 0..face_size {
                    let s = (i as f32 + 0.5) / face_size as f32;
                    let t = (j as f32 + 0.5) / face_size as f32;
                    let dir = cube_direction(CubeFace::from_index(face), s, t);
                    let at = start + ((face * face_size + j) * face_size + i) * 3 * nc;
                    texel(dir, &mut data[at..at + 3 * nc]);
                }
            }
        }
        ShCubeTable {
            n_bands,
            face_size,
            start,
            data,
        }
    }

    /// The four bilinear taps of `dir` within its face (clamped at face edges): the start
    /// of each texel's `3 × nc` floats in `data`, and its weight.
    #[inline(always)]
    fn taps(&self, dir: Vec3, nc: usize) -> Taps {
        let (face, s, t) = cube_face_st(dir);
        let fs = self.face_size;
        let x = (s * fs as f32 - 0.5).clamp(0.0, (fs - 1) as f32);
        let y = (t * fs as f32 - 0.5).clamp(0.0, (fs - 1) as f32);
        self.texel_taps(face as usize, x, y, nc)
    }

    /// The taps around the clamped texel coordinates `(x, y)` of face `face` (the tail of
    /// [`Self::taps`], shared with [`Self::taps_lanes`] so both compute the same bits).
    #[inline(always)]
    fn texel_taps(&self, face: usize, x: f32, y: f32, nc: usize) -> Taps {
        let fs = self.face_size;
        let (i0, j0) = (x as usize, y as usize);
        let (i1, j1) = ((i0 + 1).min(fs - 1), (j0 + 1).min(fs - 1));
        let (fx, fy) = (x - i0 as f32, y - j0 as f32);
        let row = |j: usize| (face * fs + j) * fs;
        let at = |j: usize, i: usize| self.start + (row(j) + i) * 3 * nc;
        (
            [at(j0, i0), at(j0, i1), at(j1, i0), at(j1, i1)],
            [
                (1.0 - fx) * (1.0 - fy),
                fx * (1.0 - fy),
                (1.0 - fx) * fy,
                fx * fy,
            ],
        )
    }

    /// [`Self::taps`] of up to `L::N` unit directions at once (lane `i` of `out` for
    /// `dirs[i.min(len − 1)]`: padding lanes repeat the last), with the same operations
    /// as the scalar path (so the same bits): the cube face, `s`, `t` and the clamped
    /// texel coordinates on lanes, the integer part and the weights per lane. Returns
    /// `false`, writing nothing, when a lane's major axis is not a positive finite number
    /// (a zero or non-finite direction), where the caller falls back to [`Self::taps`].
    #[inline(always)]
    fn taps_lanes<L: crate::simd::Lane>(
        &self,
        dirs: &[Vec3],
        nc: usize,
        out: &mut [Taps; crate::simd::MAX_LANES],
    ) -> bool {
        use crate::simd::{LaneMask, MAX_LANES};
        debug_assert!((1..=L::N).contains(&dirs.len()));
        let [dx, dy, dz] = crate::frame::gather3::<L>(dirs);
        let zero = L::splat(0.0);
        let one = L::splat(1.0);
        // |v| as max(v, −v) and −v as 0 − v: they differ from the scalar abs and negation
        // only in the sign of a zero, which neither the comparisons below nor `sc/ma + 1`
        // (ma > 0 is checked) can see.
        let (ax, ay, az) = (dx.max(zero - dx), dy.max(zero - dy), dz.max(zero - dz));
        // cube_face_st's branches as selects: x if it is the largest, else y over z.
        let is_x = ax.ge(ay) & ax.ge(az);
        let is_y = ay.ge(az);
        let (xpos, ypos, zpos) = (dx.ge(zero), dy.ge(zero), dz.ge(zero));
        // (No closures: they would not inherit the caller's target features.)
        let sc_y_z = L::select(is_y, dx, L::select(zpos, dx, zero - dx));
        let tc_y_z = L::select(is_y, L::select(ypos, dz, zero - dz), zero - dy);
        let sc = L::select(is_x, L::select(xpos, zero - dz, dz), sc_y_z);
        let tc = L::select(is_x, zero - dy, tc_y_z);
        let ma = L::select(is_x, ax, L::select(is_y, ay, az));
        let face = L::select(
            is_x,
            L::select(xpos, L::splat(0.0), L::splat(1.0)),
            L::select(
                is_y,
                L::select(ypos, L::splat(2.0), L::splat(3.0)),
                L::select(zpos, L::splat(4.0), L::splat(5.0)),
            ),
        );
        if (ma.gt(zero) & ma.lt(L::splat(f32::INFINITY))).bits() != (1u32 << L::N) - 1 {
            return false;
        }
        let half = L::splat(0.5);
        let fs = self.face_size;
        let (fsv, hi) = (L::splat(fs as f32), L::splat((fs - 1) as f32));
        let s = (half * (sc / ma + one)).max(zero).min(one);
        let t = (half * (tc / ma + one)).max(zero).min(one);
        let x = (s * fsv - half).max(zero).min(hi);
        let y = (t * fsv - half).max(zero).min(hi);
        let (mut xa, mut ya, mut fa) = (
            [0.0f32; MAX_LANES],
            [0.0f32; MAX_LANES],
            [0.0f32; MAX_LANES],
        );
        x.store(&mut xa);
        y.store(&mut ya);
        face.store(&mut fa);
        for lane in 0..L::N {
            out[lane] = self.texel_taps(fa[lane] as usize, xa[lane], ya[lane], nc);
        }
        true
    }

    fn lookup(&self, dir: Vec3, out: &mut [f32]) {
        let nc = n_coeffs(self.n_bands);
        let ([a, b, c, d], [wa, wb, wc, wd]) = self.taps(dir, nc);
        let texel = |at: usize| &self.data[at..at + 3 * nc];
        let (a, b, c, d) = (texel(a), texel(b), texel(c), texel(d));
        for k in 0..3 * nc {
            out[k] = wa * a[k] + wb * b[k] + wc * c[k] + wd * d[k];
        }
    }

    /// [`Self::shade`] with the coefficient count `NC = n²` known at compile time, the
    /// same arithmetic in the same order (so the same result, bit for bit): inlined into
    /// the SIMD kernels' `#[target_feature]` code, where the blend vectorises at their
    /// width and no call or bounds check remains per receiver.
    #[inline(always)]
    fn shade_n<const NC: usize>(&self, dir: Vec3, g: &[f32; NC]) -> [f32; 3] {
        debug_assert_eq!(n_coeffs(self.n_bands), NC);
        self.shade_at::<NC>(&self.taps(dir, NC), g)
    }

    /// [`Self::shade_n`] at taps computed beforehand by [`Self::taps`] (same result).
    #[inline(always)]
    fn shade_at<const NC: usize>(&self, taps: &Taps, g: &[f32; NC]) -> [f32; 3] {
        let ([a, b, c, d], [wa, wb, wc, wd]) = *taps;
        let mut out = [0.0f32; 3];
        for (ch, o) in out.iter_mut().enumerate() {
            let at = ch * NC;
            let ta: &[f32; NC] = self.data[a + at..a + at + NC]
                .try_into()
                .expect("NC floats");
            let tb: &[f32; NC] = self.data[b + at..b + at + NC]
                .try_into()
                .expect("NC floats");
            let tc: &[f32; NC] = self.data[c + at..c + at + NC]
                .try_into()
                .expect("NC floats");
            let td: &[f32; NC] = self.data[d + at..d + at + NC]
                .try_into()
                .expect("NC floats");
            let mut v = [0.0f32; NC];
            for k in 0..NC {
                v[k] = wa * ta[k] + wb * tb[k] + wc * tc[k] + wd * td[k];
            }
            *o = v.iter().zip(g).map(|(x, y)| x * y).sum();
        }
        out
    }

    #[inline]
    fn shade(&self, dir: Vec3, g: &[f32]) -> [f32; 3] {
        let nc = n_coeffs(self.n_bands);
        let mut v = [0.0f32; 3 * MAX_COEFFS];
        self.lookup(dir, &mut v);
        std::array::from_fn(|c| prt_sh::dot(&v[c * nc..(c + 1) * nc], &g[..nc]))
    }
}

/// `LH(N) = H(N) * L` for every normal direction, on a cube map.
#[derive(Clone, Debug)]
pub struct LhCubeMap {
    table: ShCubeTable,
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
        let mut h = [0.0f32; MAX_COEFFS];
        let table = ShCubeTable::build(n, face_size, |normal, out| {
            rotate_zonal(&h_zh, normal.to_array(), &mut h[..nc]);
            for c in 0..3 {
                tensor.product(
                    &h[..nc],
                    lighting.channel(c),
                    &mut out[c * nc..(c + 1) * nc],
                );
            }
        });
        LhCubeMap { table }
    }

    /// Band count.
    pub fn n_bands(&self) -> usize {
        self.table.n_bands
    }

    /// Writes `LH(normal)` (3 × n², channel-major) into `out`, bilinearly interpolated
    /// within the face the normal hits (clamped at face edges).
    pub fn lookup(&self, normal: Vec3, out: &mut [f32]) {
        self.table.lookup(normal, out)
    }

    /// `LH(normal) · g` per channel: exit radiance for albedo 1.
    #[inline]
    pub fn shade(&self, normal: Vec3, g: &[f32]) -> [f32; 3] {
        self.table.shade(normal, g)
    }

    /// [`Self::shade`] at a compile-time coefficient count (the same result, bit for bit),
    /// for the SIMD kernels.
    #[inline(always)]
    pub fn shade_n<const NC: usize>(&self, normal: Vec3, g: &[f32; NC]) -> [f32; 3] {
        self.table.shade_n(normal, g)
    }

    /// The bilinear taps (what [`Self::shade_n`] computes first) of a block of up to
    /// `L::N` normals, padding lanes repeating the last, for the frame kernels, which shade
    /// a block's lanes at once ([`Self::data`] holds the texels): on lanes, the same taps
    /// as the scalar lookup, bit for bit.
    #[inline(always)]
    pub(crate) fn taps_block<L: crate::simd::Lane>(
        &self,
        normals: &[Vec3],
        out: &mut [Taps; crate::simd::MAX_LANES],
    ) {
        let nc = n_coeffs(self.table.n_bands);
        if !self.table.taps_lanes::<L>(normals, nc, out) {
            let k = normals.len();
            for (lane, t) in out.iter_mut().enumerate() {
                *t = self.table.taps(normals[lane.min(k - 1)], nc);
            }
        }
    }

    /// The scalar taps of one normal, which [`Self::taps_block`] must reproduce.
    #[cfg(test)]
    pub(crate) fn taps_scalar(&self, normal: Vec3) -> Taps {
        self.table.taps(normal, n_coeffs(self.table.n_bands))
    }

    /// The texels: `3 × n²` floats each, channel-major, at the offsets [`Self::taps_block`] returns.
    #[inline(always)]
    pub(crate) fn data(&self) -> &[f32] {
        &self.table.data
    }

    /// [`Self::shade_n`] at taps from [`Self::taps_block`] (the same result, bit for bit).
    #[inline(always)]
    pub(crate) fn shade_at<const NC: usize>(&self, taps: &Taps, g: &[f32; NC]) -> [f32; 3] {
        self.table.shade_at(taps, g)
    }
}

/// Glossy transfer without a product per receiver (dissertation §3.6.3, eq. 3.49): the
/// rotated Phong lobe times the lighting, `LG(r) = B_r * L`, tabulated on a cube map
/// indexed by the reflection direction `r`, one map per Phong exponent.
///
/// Γ is fully symmetric, so `B_r · (L * g) = Σ B_i Γ_ijk L_j g_k = (B_r * L) · g`: the
/// per-channel product of [`GlossyLobe::shade`] (kept as the reference) moves into the
/// table, and a glossy receiver costs one lookup and one `n²` dot product per channel
/// after exponentiation, as a diffuse one does through [`LhCubeMap`]. `LG(r)` is a
/// polynomial of degree `n − 1` in `r` (the lobe's SH coefficients are `y_lm(r)` scaled),
/// as smooth as `LH(N)`, so the same face size holds the bilinear error to ≲ 0.3 %.
///
/// What it computes is the band-limited glossy term: the normalised Phong lobe
/// `(s+1)/(2π) max(r·ω, 0)^s` projected on `n` bands. At 4 bands a lobe sharper than
/// `s ≈ 8` is blurred (its ZH falls slowly with `l`); tests measure the error against
/// quadrature of the true lobe.
#[derive(Clone, Debug)]
pub struct GlossyCubeMap {
    exponent: f32,
    table: ShCubeTable,
}

impl GlossyCubeMap {
    /// `B_r * L` for Phong `exponent` on the lighting's bands, `face_size²` texels per face
    /// ([`crate::frame::LH_FACE_SIZE`] is a good default).
    pub fn build(
        tensor: &TripleProduct,
        lighting: &ShLight,
        exponent: f32,
        face_size: usize,
    ) -> Self {
        let n = lighting.n_bands();
        assert_eq!(
            tensor.n_bands(),
            n,
            "tensor and lighting band counts differ"
        );
        let nc = n_coeffs(n);
        let lobe = GlossyLobe::new(n, exponent);
        let mut b = [0.0f32; MAX_COEFFS];
        let table = ShCubeTable::build(n, face_size, |r, out| {
            rotate_zonal(&lobe.zh, r.to_array(), &mut b[..nc]);
            for c in 0..3 {
                tensor.product(
                    &b[..nc],
                    lighting.channel(c),
                    &mut out[c * nc..(c + 1) * nc],
                );
            }
        });
        GlossyCubeMap { exponent, table }
    }

    /// The map for a frame's tensor and lighting.
    pub fn for_frame(ctx: &crate::FrameContext, exponent: f32) -> Self {
        Self::build(
            &ctx.shexp.tensor,
            &ctx.lighting,
            exponent,
            crate::frame::LH_FACE_SIZE,
        )
    }

    /// Phong exponent.
    pub fn exponent(&self) -> f32 {
        self.exponent
    }

    /// Band count.
    pub fn n_bands(&self) -> usize {
        self.table.n_bands
    }

    /// Writes `B_r * L` (3 × n², channel-major) for reflection direction `reflect_dir`.
    pub fn lookup(&self, reflect_dir: Vec3, out: &mut [f32]) {
        self.table.lookup(reflect_dir, out)
    }

    /// Glossy exit radiance `(B_r * L) · g` per channel for visibility `g` and unit
    /// reflection direction `reflect_dir`: one lookup and one dot product per channel.
    #[inline]
    pub fn shade(&self, reflect_dir: Vec3, g: &[f32]) -> [f32; 3] {
        self.table.shade(reflect_dir, g)
    }

    /// [`shade`](Self::shade) for a receiver with unit `normal` seen from unit direction
    /// `to_eye` (surface → eye): `r = 2 (N·V) N − V`.
    #[inline]
    pub fn shade_view(&self, normal: Vec3, to_eye: Vec3, g: &[f32]) -> [f32; 3] {
        self.shade(reflect(normal, to_eye), g)
    }
}

/// Mirror direction of unit `to_eye` about unit `normal`: `2 (N·V) N − V`.
#[inline]
pub fn reflect(normal: Vec3, to_eye: Vec3) -> Vec3 {
    (2.0 * normal.dot(to_eye) * normal - to_eye).normalize_or(normal)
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
