//! Bidirectional texture functions: the data type, direction samplings, and synthesis by
//! ray tracing a tileable height field with a micro BRDF (masking and self-shadowing).
//!
//! Local frame of every direction: +z is the macro normal, +x the tangent (texture u), +y the
//! bitangent (texture v). Tiles have period 1 in x and y; heights are in tile units.
//!
//! The stored value is `b = f_r(x; ω_v, ω_l) · max(0, n_x·ω_l) · V(x, ω_l)` averaged over the
//! points `x` seen through the texel along `−ω_v` (masking), with `V` the self-shadowing of
//! the height field. Cosine included, so the exit radiance under incident radiance `L_in` is
//! `L_o = Σ_j w_j b_j L_in(d_j)` with `w_j` = [`DirSampling::weights`]; a flat Lambertian patch
//! of albedo `a` gives `a cos θ_l / π`.

use glam::Vec3;
use rayon::prelude::*;

use prt_geom::Rng;

/// Largest texel count per side a BTF may have.
pub const MAX_RES: u32 = 512;
/// Largest direction count of one sampling.
pub const MAX_DIRS: usize = 4096;
/// Largest number of RGB entries of one BTF (2²⁸ · 12 bytes = 3 GiB).
pub const MAX_ENTRIES: u64 = 1 << 28;

/// A sampling of the local upper hemisphere.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DirSampling {
    /// Equal-solid-angle bins: index `j = i_theta * n_phi + i_phi`. Bin `j` covers
    /// `cos θ ∈ [1 − (i_theta+1)/n_theta, 1 − i_theta/n_theta]`, `φ ∈ 2π·[i_phi, i_phi+1]/n_phi`
    /// (φ from +x towards +y); its direction is the bin centre in (cos θ, φ); every bin has
    /// solid angle `2π/(n_theta·n_phi)`. The light default is 8 × 8 = 64 (the "8×8 BTF").
    EqualArea {
        /// Rings in cos θ.
        n_theta: u32,
        /// Sectors in φ.
        n_phi: u32,
    },
    /// The 81 directions of the Bonn UBO2003 measurements: θ = 0, 15, …, 75° with
    /// 1, 6, 12, 18, 20, 24 samples in φ (φ = 360°·k/count). Weights are ring areas between
    /// the midpoints of neighbouring θ (the last ring ends at the horizon) split evenly.
    Ubo81,
}

/// θ (degrees) and φ counts of [`DirSampling::Ubo81`].
pub const UBO81_RINGS: [(f32, u32); 6] = [
    (0.0, 1),
    (15.0, 6),
    (30.0, 12),
    (45.0, 18),
    (60.0, 20),
    (75.0, 24),
];

impl Default for DirSampling {
    fn default() -> Self {
        DirSampling::EqualArea {
            n_theta: 8,
            n_phi: 8,
        }
    }
}

impl DirSampling {
    /// Number of directions.
    pub fn len(&self) -> usize {
        match *self {
            DirSampling::EqualArea { n_theta, n_phi } => n_theta as usize * n_phi as usize,
            DirSampling::Ubo81 => 81,
        }
    }

    /// Whether the sampling has no directions.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The unit directions (z ≥ 0), in index order.
    pub fn dirs(&self) -> Vec<[f32; 3]> {
        match *self {
            DirSampling::EqualArea { n_theta, n_phi } => {
                let mut out = Vec::with_capacity(self.len());
                for it in 0..n_theta {
                    let z = 1.0 - (it as f64 + 0.5) / n_theta as f64;
                    let s = (1.0 - z * z).max(0.0).sqrt();
                    for ip in 0..n_phi {
                        let phi = std::f64::consts::TAU * (ip as f64 + 0.5) / n_phi as f64;
                        out.push([(s * phi.cos()) as f32, (s * phi.sin()) as f32, z as f32]);
                    }
                }
                out
            }
            DirSampling::Ubo81 => {
                let mut out = Vec::with_capacity(81);
                for (theta_deg, n) in UBO81_RINGS {
                    let th = (theta_deg as f64).to_radians();
                    for k in 0..n {
                        let phi = std::f64::consts::TAU * k as f64 / n as f64;
                        out.push([
                            (th.sin() * phi.cos()) as f32,
                            (th.sin() * phi.sin()) as f32,
                            th.cos() as f32,
                        ]);
                    }
                }
                out
            }
        }
    }

    /// Quadrature weights (solid angles, sum 2π), in index order.
    pub fn weights(&self) -> Vec<f32> {
        match *self {
            DirSampling::EqualArea { .. } => {
                vec![(std::f64::consts::TAU / self.len() as f64) as f32; self.len()]
            }
            DirSampling::Ubo81 => {
                let mut out = Vec::with_capacity(81);
                for (r, (theta_deg, n)) in UBO81_RINGS.iter().enumerate() {
                    let lo = if r == 0 { 0.0 } else { theta_deg - 7.5 };
                    let hi = if r + 1 == UBO81_RINGS.len() {
                        90.0
                    } else {
                        theta_deg + 7.5
                    };
                    let area = std::f64::consts::TAU
                        * ((lo as f64).to_radians().cos() - (hi as f64).to_radians().cos());
                    out.extend(std::iter::repeat_n((area / *n as f64) as f32, *n as usize));
                }
                out
            }
        }
    }

    /// The bin containing `d` (EqualArea: exact; Ubo81: the nearest direction); `None` below
    /// the horizon (`d.z < 0`).
    pub fn bin_of(&self, d: [f32; 3]) -> Option<usize> {
        if d[2] < 0.0 {
            return None;
        }
        match *self {
            DirSampling::EqualArea { n_theta, n_phi } => {
                let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let z = if len > 0.0 { d[2] / len } else { 1.0 };
                let it = (((1.0 - z) * n_theta as f32) as u32).min(n_theta - 1);
                let mut phi = d[1].atan2(d[0]);
                if phi < 0.0 {
                    phi += std::f32::consts::TAU;
                }
                let ip = ((phi / std::f32::consts::TAU * n_phi as f32) as u32).min(n_phi - 1);
                Some((it * n_phi + ip) as usize)
            }
            DirSampling::Ubo81 => {
                let dirs = self.dirs();
                let mut best = (f32::NEG_INFINITY, 0);
                for (i, e) in dirs.iter().enumerate() {
                    let c = e[0] * d[0] + e[1] * d[1] + e[2] * d[2];
                    if c > best.0 {
                        best = (c, i);
                    }
                }
                Some(best.1)
            }
        }
    }

    /// Checks counts against [`MAX_DIRS`].
    pub fn validate(&self) -> Result<(), String> {
        if let DirSampling::EqualArea { n_theta, n_phi } = *self {
            if n_theta == 0 || n_phi == 0 {
                return Err(format!("direction sampling {n_theta}x{n_phi} is empty"));
            }
            if n_theta as u64 * n_phi as u64 > MAX_DIRS as u64 {
                return Err(format!(
                    "direction sampling {n_theta}x{n_phi} has more than {MAX_DIRS} directions"
                ));
            }
        }
        Ok(())
    }

    /// A short text form: `8x8` or `ubo81` (what [`DirSampling::parse`] reads).
    pub fn label(&self) -> String {
        match *self {
            DirSampling::EqualArea { n_theta, n_phi } => format!("{n_theta}x{n_phi}"),
            DirSampling::Ubo81 => "ubo81".to_owned(),
        }
    }

    /// Parses [`DirSampling::label`]'s form.
    pub fn parse(s: &str) -> Result<Self, String> {
        if s == "ubo81" {
            return Ok(DirSampling::Ubo81);
        }
        let (a, b) = s
            .split_once('x')
            .ok_or_else(|| format!("direction sampling {s:?}: expected THETAxPHI or ubo81"))?;
        let n_theta: u32 = a
            .parse()
            .map_err(|_| format!("direction sampling {s:?}: bad theta count"))?;
        let n_phi: u32 = b
            .parse()
            .map_err(|_| format!("direction sampling {s:?}: bad phi count"))?;
        let d = DirSampling::EqualArea { n_theta, n_phi };
        d.validate()?;
        Ok(d)
    }
}

/// A 6-D bidirectional texture function b(u, v, ω_view, ω_light), RGB, tileable.
#[derive(Clone, Debug, PartialEq)]
pub struct Btf {
    /// Texels in u (x).
    pub res_u: u32,
    /// Texels in v (y).
    pub res_v: u32,
    /// View directions.
    pub view: DirSampling,
    /// Light directions.
    pub light: DirSampling,
    /// RGB entries, index `((t_v * res_u + t_u) * view.len() + view_idx) * light.len() + light_idx`
    /// (see the module docs for what a value means).
    pub data: Vec<[f32; 3]>,
}

impl Btf {
    /// Flat index of an entry.
    #[inline]
    pub fn index(&self, t_u: u32, t_v: u32, view_idx: usize, light_idx: usize) -> usize {
        ((t_v as usize * self.res_u as usize + t_u as usize) * self.view.len() + view_idx)
            * self.light.len()
            + light_idx
    }

    /// One entry.
    #[inline]
    pub fn get(&self, t_u: u32, t_v: u32, view_idx: usize, light_idx: usize) -> [f32; 3] {
        self.data[self.index(t_u, t_v, view_idx, light_idx)]
    }

    /// The light-direction slice of one texel and view direction.
    pub fn lights(&self, texel: usize, view_idx: usize) -> &[[f32; 3]] {
        let n = self.light.len();
        let start = (texel * self.view.len() + view_idx) * n;
        &self.data[start..start + n]
    }

    /// Number of entries the shape implies, or an error when it is out of bounds.
    pub fn checked_len(
        res_u: u32,
        res_v: u32,
        view: DirSampling,
        light: DirSampling,
    ) -> Result<usize, String> {
        view.validate()?;
        light.validate()?;
        if res_u == 0 || res_v == 0 || res_u > MAX_RES || res_v > MAX_RES {
            return Err(format!(
                "btf resolution {res_u}x{res_v} outside 1..={MAX_RES}"
            ));
        }
        let n = res_u as u64 * res_v as u64 * view.len() as u64 * light.len() as u64;
        if n > MAX_ENTRIES {
            return Err(format!(
                "btf of {n} entries exceeds the limit of {MAX_ENTRIES}"
            ));
        }
        Ok(n as usize)
    }
}

/// Meso-geometry patterns (all period 1 in x and y).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Pattern {
    /// A flat patch (analytic checks).
    Flat,
    /// Plain weave: warp threads along y, weft along x, passing over and under each other.
    Weave,
    /// Running-bond bricks with bevelled edges and recessed mortar.
    Bricks,
    /// A 4 × 4 grid of spherical-cap bumps.
    Bumps,
    /// Overlapping fish scales in staggered rows.
    Scales,
}

impl Pattern {
    /// Every pattern.
    pub const ALL: [Pattern; 5] = [
        Pattern::Flat,
        Pattern::Weave,
        Pattern::Bricks,
        Pattern::Bumps,
        Pattern::Scales,
    ];

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Pattern::Flat => "flat",
            Pattern::Weave => "weave",
            Pattern::Bricks => "bricks",
            Pattern::Bumps => "bumps",
            Pattern::Scales => "scales",
        }
    }

    /// The pattern named `s`.
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == s)
    }

    /// Normalised height in [0, 1] and albedo at `(x, y)` in the tile (any real x, y).
    pub fn eval(self, x: f32, y: f32) -> (f32, [f32; 3]) {
        let x = x - x.floor();
        let y = y - y.floor();
        match self {
            Pattern::Flat => (0.0, [0.7, 0.7, 0.7]),
            Pattern::Bumps => {
                let cx = (x * 4.0).fract() - 0.5;
                let cy = (y * 4.0).fract() - 0.5;
                let r2 = (cx * cx + cy * cy) / (0.42 * 0.42);
                let h = (1.0 - r2).max(0.0).sqrt();
                (h, [0.75, 0.62, 0.35])
            }
            Pattern::Bricks => {
                // 4 rows of 2 bricks (0.5 × 0.25 tile), odd rows offset by a quarter tile.
                let row = (y * 4.0).floor();
                let fy = (y * 4.0).fract();
                let off = if row as i32 % 2 == 1 { 0.25 } else { 0.0 };
                let fx = ((x + off) * 2.0).fract();
                let edge = (fx.min(1.0 - fx) * 0.5).min(fy.min(1.0 - fy) * 0.25);
                let mortar = 0.02;
                if edge < mortar {
                    (0.0, [0.62, 0.60, 0.56])
                } else {
                    let bevel = ((edge - mortar) / 0.025).min(1.0);
                    (0.4 + 0.6 * bevel.sqrt(), [0.62, 0.24, 0.16])
                }
            }
            Pattern::Weave => {
                // 4 warp threads (along y) and 4 weft threads (along x), plain weave.
                let n = 4.0;
                let ix = (x * n).floor();
                let iy = (y * n).floor();
                let ux = (x * n).fract() - 0.5;
                let uy = (y * n).fract() - 0.5;
                let w = 0.42;
                let profile = |u: f32| (1.0 - (u / w) * (u / w)).max(0.0).sqrt();
                // Warp thread ix undulates along y: up where (ix + iy) is even.
                let tau = std::f32::consts::TAU;
                let warp_z = 0.5 + 0.5 * (tau * 0.5 * (y * n - ix)).cos();
                let weft_z = 0.5 - 0.5 * (tau * 0.5 * (x * n - iy)).cos();
                let hw = profile(ux) * 0.5 + warp_z * 0.5;
                let hf = profile(uy) * 0.5 + weft_z * 0.5;
                let warp_on = profile(ux) > 0.0;
                let weft_on = profile(uy) > 0.0;
                match (warp_on, weft_on) {
                    (false, false) => (0.0, [0.1, 0.1, 0.1]),
                    (true, false) => (hw, [0.80, 0.75, 0.60]),
                    (false, true) => (hf, [0.20, 0.30, 0.65]),
                    (true, true) => {
                        if hw >= hf {
                            (hw, [0.80, 0.75, 0.60])
                        } else {
                            (hf, [0.20, 0.30, 0.65])
                        }
                    }
                }
            }
            Pattern::Scales => {
                // Rows of 4 scales, staggered, each a disc rising towards its lower (−y) rim.
                let mut best = (0.0f32, [0.15, 0.35, 0.25]);
                let n = 4.0;
                for row in -1i32..=5 {
                    let cy = row as f32 / n;
                    let off = if row.rem_euclid(2) == 1 { 0.5 / n } else { 0.0 };
                    for col in -1..=4 {
                        let cx = col as f32 / n + off;
                        let dx = (x - cx) * n;
                        let dy = (y - cy) * n;
                        let r2 = dx * dx + dy * dy;
                        if r2 < 0.36 {
                            // Higher rows lie on top; inside a scale height grows towards −y.
                            let h = (0.5 + 0.5 * (-dy / 0.6)).clamp(0.0, 1.0)
                                * (1.0 - r2 / 0.36).sqrt();
                            let v = h;
                            if v > best.0 {
                                let g = 0.35 + 0.25 * h;
                                best = (v, [0.18, g, 0.22]);
                            }
                        }
                    }
                }
                best
            }
        }
    }
}

/// Micro BRDFs on the meso surface (all reciprocal).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MicroBrdf {
    /// `albedo / π`.
    Lambertian,
    /// Modified Phong: `albedo/π · kd + ks (n+2)/(2π) max(0, r·ω_o)^n`, `r` the mirror of `ω_i`.
    Phong {
        /// Diffuse weight (times the texel albedo).
        kd: f32,
        /// Specular weight (white).
        ks: f32,
        /// Phong exponent.
        exponent: f32,
    },
    /// Ashikhmin–Shirley 2000 anisotropic BRDF (diffuse albedo `rd`·texel albedo, specular
    /// `rs` with Schlick Fresnel, exponents `nu` along the tangent and `nv` along the bitangent).
    AshikhminShirley {
        /// Diffuse reflectance scale.
        rd: f32,
        /// Specular reflectance at normal incidence.
        rs: f32,
        /// Exponent along the projected tangent (u).
        nu: f32,
        /// Exponent along the bitangent (v).
        nv: f32,
    },
}

impl MicroBrdf {
    /// The dissertation's Helm material (§4.3: R_d = 0.58, R_s = 0.42, n_u = 16, n_v = 160).
    pub const HELM: MicroBrdf = MicroBrdf::AshikhminShirley {
        rd: 0.58,
        rs: 0.42,
        nu: 16.0,
        nv: 160.0,
    };

    /// Parses `lambert`, `phong[:EXP]`, `as[:NU:NV]`.
    pub fn parse(s: &str) -> Result<Self, String> {
        let mut it = s.split(':');
        let name = it.next().unwrap_or("");
        let nums: Result<Vec<f32>, _> = it.map(str::parse::<f32>).collect();
        let nums = nums.map_err(|_| format!("brdf {s:?}: bad number"))?;
        if nums
            .iter()
            .any(|v| !v.is_finite() || *v < 0.0 || *v > 1.0e4)
        {
            return Err(format!("brdf {s:?}: parameters must lie in [0, 10000]"));
        }
        match (name, nums.as_slice()) {
            ("lambert", []) => Ok(MicroBrdf::Lambertian),
            ("phong", []) => Ok(MicroBrdf::Phong {
                kd: 0.6,
                ks: 0.3,
                exponent: 15.0,
            }),
            ("phong", [e]) => Ok(MicroBrdf::Phong {
                kd: 0.6,
                ks: 0.3,
                exponent: *e,
            }),
            ("as", []) => Ok(MicroBrdf::HELM),
            ("as", [nu, nv]) => Ok(MicroBrdf::AshikhminShirley {
                rd: 0.58,
                rs: 0.42,
                nu: *nu,
                nv: *nv,
            }),
            _ => Err(format!(
                "brdf {s:?}: expected lambert, phong[:EXP] or as[:NU:NV]"
            )),
        }
    }

    /// A short label.
    pub fn label(&self) -> String {
        match *self {
            MicroBrdf::Lambertian => "lambert".into(),
            MicroBrdf::Phong { exponent, .. } => format!("phong:{exponent}"),
            MicroBrdf::AshikhminShirley { nu, nv, .. } => format!("as:{nu}:{nv}"),
        }
    }

    /// `f_r(ω_o, ω_i)` at a surface point with normal `n` and tangent `t` (unit, `t ⟂ n`).
    pub fn eval(&self, albedo: [f32; 3], n: Vec3, t: Vec3, wo: Vec3, wi: Vec3) -> [f32; 3] {
        use std::f32::consts::PI;
        let a = Vec3::from(albedo);
        let ci = n.dot(wi);
        let co = n.dot(wo);
        if ci <= 0.0 || co <= 0.0 {
            return [0.0; 3];
        }
        let f = match *self {
            MicroBrdf::Lambertian => a / PI,
            MicroBrdf::Phong { kd, ks, exponent } => {
                let r = 2.0 * ci * n - wi;
                let c = r.dot(wo).max(0.0);
                a * (kd / PI) + Vec3::splat(ks * (exponent + 2.0) / (2.0 * PI) * c.powf(exponent))
            }
            MicroBrdf::AshikhminShirley { rd, rs, nu, nv } => {
                let h = (wi + wo).normalize_or_zero();
                let b = n.cross(t);
                let nh = n.dot(h).clamp(0.0, 1.0);
                let hu = h.dot(t);
                let hv = h.dot(b);
                let hk = h.dot(wi).max(1e-6);
                let denom = (1.0 - nh * nh).max(1e-12);
                let expo = if denom <= 1e-12 {
                    0.0
                } else {
                    (nu * hu * hu + nv * hv * hv) / denom
                };
                let fresnel = rs + (1.0 - rs) * (1.0 - hk).powi(5);
                let spec = ((nu + 1.0) * (nv + 1.0)).sqrt() / (8.0 * PI) * nh.powf(expo)
                    / (hk * ci.max(co))
                    * fresnel;
                let diff = 28.0 * rd / (23.0 * PI)
                    * (1.0 - rs)
                    * (1.0 - (1.0 - 0.5 * ci).powi(5))
                    * (1.0 - (1.0 - 0.5 * co).powi(5));
                a * diff + Vec3::splat(spec)
            }
        };
        f.into()
    }
}

/// A tileable height field sampled on an `n × n` grid, triangulated per cell along the
/// diagonal from (i+1, j) to (i, j+1): the surface is piecewise planar, so the marching
/// tracer of this module and a triangle mesh of the same grid (see [`HeightField::tile_mesh`])
/// describe exactly the same geometry.
#[derive(Clone, Debug, PartialEq)]
pub struct HeightField {
    /// Grid points per side.
    pub n: u32,
    /// Heights in tile units, row-major `h[j * n + i]` at `(i/n, j/n)`.
    pub heights: Vec<f32>,
    /// Albedo per grid point.
    pub albedo: Vec<[f32; 3]>,
    /// Smallest height.
    pub h_min: f32,
    /// Largest height.
    pub h_max: f32,
}

/// A surface point found by [`HeightField::trace_down`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceHit {
    /// Point (x, y unwrapped, z height).
    pub p: Vec3,
    /// Facet normal (unit, z > 0).
    pub n: Vec3,
    /// Albedo at the nearest grid point.
    pub albedo: [f32; 3],
}

impl HeightField {
    /// Samples `pattern` on an `n × n` grid with peak height `amplitude` (tile units).
    pub fn from_pattern(pattern: Pattern, n: u32, amplitude: f32) -> Self {
        let n = n.max(2);
        let mut heights = Vec::with_capacity((n * n) as usize);
        let mut albedo = Vec::with_capacity((n * n) as usize);
        for j in 0..n {
            for i in 0..n {
                let (h, a) = pattern.eval(i as f32 / n as f32, j as f32 / n as f32);
                heights.push(h * amplitude);
                albedo.push(a);
            }
        }
        let h_min = heights.iter().copied().fold(f32::INFINITY, f32::min);
        let h_max = heights.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        HeightField {
            n,
            heights,
            albedo,
            h_min,
            h_max,
        }
    }

    #[inline]
    fn at(&self, i: i64, j: i64) -> f32 {
        let n = self.n as i64;
        self.heights[(j.rem_euclid(n) * n + i.rem_euclid(n)) as usize]
    }

    /// Height and facet normal at `(x, y)` (periodic).
    #[inline]
    pub fn height_normal(&self, x: f32, y: f32) -> (f32, Vec3) {
        let n = self.n as f32;
        let gx = x * n;
        let gy = y * n;
        let i = gx.floor();
        let j = gy.floor();
        let fx = gx - i;
        let fy = gy - j;
        let (i, j) = (i as i64, j as i64);
        let h00 = self.at(i, j);
        let h10 = self.at(i + 1, j);
        let h01 = self.at(i, j + 1);
        let h11 = self.at(i + 1, j + 1);
        let (h, dhx, dhy) = if fx + fy <= 1.0 {
            (
                h00 + fx * (h10 - h00) + fy * (h01 - h00),
                (h10 - h00) * n,
                (h01 - h00) * n,
            )
        } else {
            (
                h11 + (1.0 - fx) * (h01 - h11) + (1.0 - fy) * (h10 - h11),
                (h11 - h01) * n,
                (h11 - h10) * n,
            )
        };
        (h, Vec3::new(-dhx, -dhy, 1.0).normalize())
    }

    fn albedo_at(&self, x: f32, y: f32) -> [f32; 3] {
        let n = self.n as i64;
        let i = ((x * self.n as f32).round() as i64).rem_euclid(n);
        let j = ((y * self.n as f32).round() as i64).rem_euclid(n);
        self.albedo[(j * n + i) as usize]
    }

    /// Calls `visit(t)` at `t0`, at every parameter in `(t0, t1)` where the ray `o + d t`
    /// crosses a grid line or a cell diagonal (in increasing order), and at `t1`, until
    /// `visit` returns `false`. Between consecutive parameters the ray stays inside one
    /// triangle, so `z − h` is linear there: sign changes are found exactly.
    fn walk(&self, o: Vec3, d: Vec3, t0: f32, t1: f32, mut visit: impl FnMut(f32) -> bool) {
        let n = self.n as f64;
        // Coordinates in cell units whose integer crossings are breakpoints.
        let c0 = [
            o.x as f64 * n,
            o.y as f64 * n,
            (o.x as f64 + o.y as f64) * n,
        ];
        let dc = [
            d.x as f64 * n,
            d.y as f64 * n,
            (d.x as f64 + d.y as f64) * n,
        ];
        let mut next = [f64::INFINITY; 3];
        let mut inc = [0.0f64; 3];
        for k in 0..3 {
            if dc[k].abs() > 1e-12 {
                let c = c0[k] + dc[k] * t0 as f64;
                let target = if dc[k] > 0.0 {
                    c.floor() + 1.0
                } else {
                    c.ceil() - 1.0
                };
                next[k] = (target - c0[k]) / dc[k];
                inc[k] = 1.0 / dc[k].abs();
            }
        }
        if !visit(t0) {
            return;
        }
        loop {
            let (k, t) = next
                .iter()
                .copied()
                .enumerate()
                .fold(
                    (0, f64::INFINITY),
                    |a, (k, t)| if t < a.1 { (k, t) } else { a },
                );
            if t >= t1 as f64 {
                visit(t1);
                return;
            }
            next[k] += inc[k];
            if t > t0 as f64 && !visit(t as f32) {
                return;
            }
        }
    }

    /// The first surface point along the downward ray that crosses the plane `z = z_ref` at
    /// `(x, y)` travelling in direction `−wo` (`wo.z > 0`): masking included. Exact for the
    /// piecewise-planar surface (up to f32 rounding).
    pub fn trace_down(&self, x: f32, y: f32, z_ref: f32, wo: Vec3) -> SurfaceHit {
        let d = -wo;
        let origin = Vec3::new(x, y, z_ref);
        let dz = d.z.min(-1e-6);
        let t0 = (self.h_max + 1e-4 - z_ref) / dz; // ≤ 0
        let t1 = ((self.h_min - 1e-4 - z_ref) / dz).max(t0 + 1e-6); // ≥ 0
        let f = |t: f32| {
            let p = origin + d * t;
            p.z - self.height_normal(p.x, p.y).0
        };
        let mut prev: Option<(f32, f32)> = None;
        let mut t_hit = t1;
        self.walk(origin, d, t0, t1, |t| {
            let ft = f(t);
            if ft <= 0.0 {
                t_hit = match prev {
                    Some((ta, fa)) if fa > ft => ta + (t - ta) * fa / (fa - ft),
                    _ => t,
                };
                return false;
            }
            prev = Some((t, ft));
            true
        });
        let p = origin + d * t_hit;
        let (h, n) = self.height_normal(p.x, p.y);
        SurfaceHit {
            p: Vec3::new(p.x, p.y, h),
            n,
            albedo: self.albedo_at(p.x, p.y),
        }
    }

    /// Whether the upward ray from surface point `p` (normal `n`) towards `wi` is blocked by
    /// the height field (self-shadowing). Exact for the piecewise-planar surface: the
    /// clearance `z − h` is linear between breakpoints, so it is checked at every breakpoint.
    pub fn shadowed(&self, p: Vec3, n: Vec3, wi: Vec3) -> bool {
        if wi.z <= 0.0 {
            return true;
        }
        let o = p + n * 1e-4;
        let t1 = ((self.h_max - o.z) / wi.z).max(0.0);
        let mut blocked = false;
        self.walk(o, wi, 0.0, t1, |t| {
            let q = o + wi * t;
            if q.z < self.height_normal(q.x, q.y).0 - 1e-6 {
                blocked = true;
                return false;
            }
            true
        });
        blocked
    }

    /// Triangles of `(2k+1)²` copies of the tile around the origin tile: the independent
    /// ray-casting reference uses it. Positions are (x, y, height); triangles counter-clockwise
    /// seen from +z.
    pub fn tile_mesh(&self, k: i32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let n = self.n as i64;
        let side = (2 * k as i64 + 1) * n + 1;
        let mut pos = Vec::with_capacity((side * side) as usize);
        for j in 0..side {
            for i in 0..side {
                let gi = i - k as i64 * n;
                let gj = j - k as i64 * n;
                pos.push(Vec3::new(
                    gi as f32 / n as f32,
                    gj as f32 / n as f32,
                    self.at(gi, gj),
                ));
            }
        }
        let mut tris = Vec::new();
        for j in 0..side - 1 {
            for i in 0..side - 1 {
                let v00 = (j * side + i) as u32;
                let v10 = v00 + 1;
                let v01 = v00 + side as u32;
                let v11 = v01 + 1;
                tris.push([v00, v10, v01]);
                tris.push([v10, v11, v01]);
            }
        }
        (pos, tris)
    }
}

/// How to synthesise a BTF.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SynthConfig {
    /// Meso geometry.
    pub pattern: Pattern,
    /// Micro BRDF.
    pub brdf: MicroBrdf,
    /// Peak height of the pattern in tile units.
    pub amplitude: f32,
    /// Height grid points per tile side.
    pub grid: u32,
    /// Texels per side (square BTF).
    pub res: u32,
    /// View sampling.
    pub view: DirSampling,
    /// Light sampling.
    pub light: DirSampling,
    /// View rays per texel (stratified jitter over the texel at the reference plane).
    pub spp: u32,
    /// Seed of the jitter.
    pub seed: u64,
}

impl Default for SynthConfig {
    fn default() -> Self {
        SynthConfig {
            pattern: Pattern::Bumps,
            brdf: MicroBrdf::Lambertian,
            amplitude: 0.08,
            grid: 64,
            res: 32,
            view: DirSampling::EqualArea {
                n_theta: 4,
                n_phi: 4,
            },
            light: DirSampling::default(),
            spp: 4,
            seed: 0,
        }
    }
}

/// The reference plane of texel addressing: the mean of the lowest and highest height.
pub fn reference_height(hf: &HeightField) -> f32 {
    0.5 * (hf.h_min + hf.h_max)
}

/// Stratified jittered sample positions (tile units) inside texel `texel_idx` of a
/// `res × res` BTF: `spp` is rounded to a square; deterministic from `seed` and the texel.
pub fn texel_samples(seed: u64, res: u32, texel_idx: usize, spp: u32) -> Vec<[f32; 2]> {
    let k = (spp.max(1) as f32).sqrt().ceil() as u32;
    let mut rng = Rng::for_item(seed, texel_idx as u64);
    let tu = (texel_idx as u32 % res) as f32;
    let tv = (texel_idx as u32 / res) as f32;
    let mut out = Vec::with_capacity((k * k) as usize);
    for a in 0..k {
        for b in 0..k {
            let jx = rng.uniform_f32();
            let jy = rng.uniform_f32();
            out.push([
                (tu + (b as f32 + jx) / k as f32) / res as f32,
                (tv + (a as f32 + jy) / k as f32) / res as f32,
            ]);
        }
    }
    out
}

/// Tangent of the facet: the macro tangent +x projected into the facet plane.
#[inline]
pub fn facet_tangent(n: Vec3) -> Vec3 {
    (Vec3::X - n * n.x).normalize_or(Vec3::Y)
}

/// Synthesises a BTF by ray tracing the height field of `cfg.pattern` (see the module docs).
/// Parallel over texels, deterministic at any thread count.
///
/// Panics if the shape fails [`Btf::checked_len`] (callers validate user input first).
pub fn synthesize(cfg: &SynthConfig) -> Btf {
    let hf = HeightField::from_pattern(cfg.pattern, cfg.grid, cfg.amplitude);
    synthesize_from(&hf, cfg)
}

/// [`synthesize`] over a given height field (`cfg.pattern`, `amplitude` and `grid` unused).
pub fn synthesize_from(hf: &HeightField, cfg: &SynthConfig) -> Btf {
    let n_entries = Btf::checked_len(cfg.res, cfg.res, cfg.view, cfg.light)
        .unwrap_or_else(|e| panic!("synthesize: {e}"));
    let views: Vec<Vec3> = cfg.view.dirs().into_iter().map(Vec3::from).collect();
    let lights: Vec<Vec3> = cfg.light.dirs().into_iter().map(Vec3::from).collect();
    let n_l = lights.len();
    let per_texel = views.len() * n_l;
    let z_ref = reference_height(hf);
    let mut data = vec![[0.0f32; 3]; n_entries];
    data.par_chunks_mut(per_texel)
        .enumerate()
        .for_each(|(texel, out)| {
            let samples = texel_samples(cfg.seed, cfg.res, texel, cfg.spp);
            let inv = 1.0 / samples.len() as f64;
            let mut acc = vec![[0.0f64; 3]; per_texel];
            for (vi, &wo) in views.iter().enumerate() {
                for s in &samples {
                    let hit = hf.trace_down(s[0], s[1], z_ref, wo);
                    let t = facet_tangent(hit.n);
                    for (li, &wi) in lights.iter().enumerate() {
                        let cos = hit.n.dot(wi);
                        if cos <= 0.0 || hf.shadowed(hit.p, hit.n, wi) {
                            continue;
                        }
                        let f = cfg.brdf.eval(hit.albedo, hit.n, t, wo, wi);
                        let a = &mut acc[vi * n_l + li];
                        for c in 0..3 {
                            a[c] += (f[c] * cos) as f64;
                        }
                    }
                }
            }
            for (o, a) in out.iter_mut().zip(&acc) {
                *o = [
                    (a[0] * inv) as f32,
                    (a[1] * inv) as f32,
                    (a[2] * inv) as f32,
                ];
            }
        });
    Btf {
        res_u: cfg.res,
        res_v: cfg.res,
        view: cfg.view,
        light: cfg.light,
        data,
    }
}
