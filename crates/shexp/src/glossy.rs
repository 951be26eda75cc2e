//! Glossy receivers in a frame: per-receiver SH visibility `g`, then diffuse `LH(N)·g`
//! and glossy `(B_r * L)·g` from cube maps (dissertation §3.6.3, eq. 3.49).
//!
//! [`visibility`] runs the same 8-lane kernels as [`crate::shade`] (log accumulation and
//! one exponentiation, or the per-blocker product baseline, with the frame's distance
//! culling) but returns `g` instead of shading it, so a caller can shade each receiver
//! with any material. [`shade_glossy`] does that for a Phong material: diffuse through
//! [`crate::LhCubeMap`], glossy through a [`GlossyCubeMap`] built per exponent
//! ([`GlossyCubeMap::for_frame`]), with the reflection of the eye direction per receiver.
//! A glossy receiver then costs one lookup and `3 × n²` multiply-adds beyond the diffuse
//! one; the per-channel product path ([`crate::lighting::GlossyLobe::shade`]) is the
//! reference the tests compare with.

use crate::{
    frame::{FrameContext, LANES, accumulate_log_block, product_visibility_block},
    lighting::GlossyCubeMap,
    receiver::VisibilityMethod,
};
use glam::Vec3;
use prt_geom::Sphere;
use prt_sh::{SQRT_4PI, n_coeffs};
use rayon::prelude::*;

/// Receivers per rayon task (a multiple of [`LANES`]).
const TASK: usize = 256;

/// SH visibility `g` (`n²` per receiver, receiver-major, into `g`) of each receiver
/// against `spheres` by `method`, with optional baked self-visibility logs added before
/// exponentiation (SHEXP only) and the frame's distance culling ([`FrameContext::cull`]).
///
/// # Panics
/// If the lengths disagree.
pub fn visibility(
    ctx: &FrameContext,
    method: VisibilityMethod,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    base_logs: Option<&[f32]>,
    g: &mut [f32],
) {
    let nc = n_coeffs(ctx.shexp.n_bands());
    assert_eq!(positions.len(), normals.len());
    assert_eq!(
        g.len(),
        positions.len() * nc,
        "n² coefficients per receiver"
    );
    if let Some(b) = base_logs {
        assert_eq!(b.len(), positions.len() * nc, "one log vector per receiver");
    }
    g.par_chunks_mut(TASK * nc)
        .enumerate()
        .for_each(|(task, g)| {
            let base = task * TASK;
            let mut f = vec![0.0f32; LANES * nc];
            let mut kept = Vec::new();
            for (b, g) in g.chunks_mut(LANES * nc).enumerate() {
                let k = g.len() / nc;
                let first = base + b * LANES;
                let (p, n) = (&positions[first..first + k], &normals[first..first + k]);
                let spheres =
                    crate::cull::block_spheres(ctx.cull.as_ref(), p, n, spheres, &mut kept);
                match method {
                    VisibilityMethod::Shexp(exp) => {
                        accumulate_log_block(&ctx.shexp, p, n, spheres, &mut f);
                        if let Some(logs) = base_logs {
                            for (a, l) in f[..k * nc].iter_mut().zip(&logs[first * nc..][..k * nc])
                            {
                                *a += l;
                            }
                        }
                        for lane in 0..k {
                            ctx.shexp.exp(
                                exp,
                                &f[lane * nc..(lane + 1) * nc],
                                &mut g[lane * nc..(lane + 1) * nc],
                            );
                        }
                    }
                    VisibilityMethod::Products => {
                        product_visibility_block(&ctx.shexp, p, n, spheres, g);
                    }
                    VisibilityMethod::Unshadowed => {
                        g.fill(0.0);
                        for lane in 0..k {
                            g[lane * nc] = SQRT_4PI as f32;
                        }
                    }
                }
            }
        });
}

/// Diffuse (`LH(N)·g`, albedo 1) and glossy (`(B_r * L)·g`, the normalised Phong lobe of
/// `map`) exit radiance of each receiver seen from `eye` (a world point), with the
/// visibility of [`visibility`]. `diffuse` and `glossy` have one entry per receiver; a
/// material mixes them as `k_d ρ · diffuse + k_s · glossy`.
#[allow(clippy::too_many_arguments)]
pub fn shade_glossy(
    ctx: &FrameContext,
    method: VisibilityMethod,
    map: &GlossyCubeMap,
    eye: Vec3,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    base_logs: Option<&[f32]>,
    diffuse: &mut [[f32; 3]],
    glossy: &mut [[f32; 3]],
) {
    let nc = n_coeffs(ctx.shexp.n_bands());
    assert_eq!(diffuse.len(), positions.len());
    assert_eq!(glossy.len(), positions.len());
    let mut g = vec![0.0f32; positions.len() * nc];
    visibility(ctx, method, positions, normals, spheres, base_logs, &mut g);
    diffuse
        .par_iter_mut()
        .zip(glossy.par_iter_mut())
        .enumerate()
        .for_each(|(i, (d, s))| {
            let gi = &g[i * nc..(i + 1) * nc];
            *d = ctx.lh.shade(normals[i], gi);
            let to_eye = (eye - positions[i]).normalize_or(normals[i]);
            *s = map.shade_view(normals[i], to_eye, gi);
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lighting::GlossyLobe;
    use prt_geom::Rng;
    use prt_sh::{ExpMethod, ShLight, Window};

    /// A sky with a bright region towards +Y+X (so the glossy highlight depends on `r`).
    fn sky(n_bands: usize) -> ShLight {
        let nc = n_coeffs(n_bands);
        let mut rgb = vec![[0.0f32; 3]; nc];
        let c0 = SQRT_4PI as f32;
        rgb[0] = [1.0 * c0, 0.9 * c0, 0.8 * c0];
        rgb[1] = [1.2, 1.0, 0.9];
        rgb[3] = [0.6, 0.5, 0.4];
        if n_bands > 2 {
            rgb[4] = [0.4, 0.35, 0.3];
            rgb[6] = [0.3, 0.3, 0.35];
        }
        if n_bands > 3 {
            rgb[9] = [0.15, 0.1, 0.1];
            rgb[12] = [0.2, 0.2, 0.2];
        }
        ShLight::from_rgb(&rgb).windowed(Window::shexp_default(n_bands))
    }

    fn unit(rng: &mut Rng) -> Vec3 {
        loop {
            let v = Vec3::new(
                rng.uniform_f32() * 2.0 - 1.0,
                rng.uniform_f32() * 2.0 - 1.0,
                rng.uniform_f32() * 2.0 - 1.0,
            );
            if v.length_squared() > 0.01 && v.length_squared() <= 1.0 {
                return v.normalize();
            }
        }
    }

    /// Cube map vs the per-channel product path, relative to the unshadowed glossy
    /// radiance: the identity is exact, what remains is the bilinear interpolation of a
    /// degree-(n−1) polynomial on 64² texels per face (measured ≤ 5.1e-3 over 3–6 bands,
    /// s = 1–32: `g` from SHEXP has large high-band coefficients the lobe weights up).
    const TOL_CUBE_VS_PRODUCT: f64 = 8e-3;

    #[test]
    fn cube_map_matches_the_product_path() {
        let mut rng = Rng::new(11);
        for n_bands in [3usize, 4, 6] {
            let ctx = FrameContext::new(sky(n_bands));
            let nc = n_coeffs(n_bands);
            for exponent in [1.0f32, 8.0, 32.0] {
                let map = GlossyCubeMap::for_frame(&ctx, exponent);
                let lobe = GlossyLobe::new(n_bands, exponent);
                let mut worst = 0.0f64;
                for _ in 0..300 {
                    // A visibility from SHEXP of 1–4 random caps.
                    let mut f = vec![0.0f32; nc];
                    for _ in 0..1 + (rng.uniform_f32() * 4.0) as usize {
                        let alpha = 0.05 + 1.2 * rng.uniform_f32();
                        ctx.shexp.log_table.accumulate(
                            unit(&mut rng).to_array(),
                            alpha,
                            None,
                            &mut f,
                        );
                    }
                    let mut g = vec![0.0f32; nc];
                    ctx.shexp
                        .exp(ExpMethod::Hyb { threshold: 0.25 }, &f, &mut g);
                    let r = unit(&mut rng);
                    let fast = map.shade(r, &g);
                    let slow = lobe.shade(&ctx.shexp.tensor, &ctx.lighting, &g, r);
                    let mut one = vec![0.0f32; nc];
                    one[0] = SQRT_4PI as f32;
                    let scale = lobe.shade(&ctx.shexp.tensor, &ctx.lighting, &one, r);
                    for c in 0..3 {
                        let e = (fast[c] - slow[c]).abs() as f64 / scale[c].abs().max(1e-3) as f64;
                        worst = worst.max(e);
                    }
                }
                println!("cube map vs products: n = {n_bands}, s = {exponent}: worst {worst:.2e}");
                assert!(
                    worst < TOL_CUBE_VS_PRODUCT,
                    "n = {n_bands}, s = {exponent}: {worst}"
                );
            }
        }
    }

    #[test]
    fn frame_api_agrees_with_per_receiver_shading() {
        let ctx = FrameContext::new(sky(4));
        let map = GlossyCubeMap::for_frame(&ctx, 16.0);
        let mut rng = Rng::new(5);
        let positions: Vec<Vec3> = (0..37)
            .map(|_| {
                Vec3::new(
                    rng.uniform_f32() * 2.0 - 1.0,
                    0.0,
                    rng.uniform_f32() * 2.0 - 1.0,
                )
            })
            .collect();
        let normals = vec![Vec3::Y; positions.len()];
        let spheres = vec![
            Sphere {
                center: Vec3::new(0.2, 0.6, 0.1),
                radius: 0.3,
            },
            Sphere {
                center: Vec3::new(-0.5, 0.4, -0.3),
                radius: 0.2,
            },
        ];
        let eye = Vec3::new(2.0, 3.0, 1.0);
        let method = VisibilityMethod::Shexp(ExpMethod::Hyb { threshold: 0.25 });
        let (mut d, mut s) = (vec![[0.0; 3]; 37], vec![[0.0; 3]; 37]);
        shade_glossy(
            &ctx, method, &map, eye, &positions, &normals, &spheres, None, &mut d, &mut s,
        );
        let mut flat = vec![[0.0; 3]; 37];
        crate::shade(
            &ctx,
            &crate::ShadeMethod::Visibility(method).into(),
            &positions,
            &normals,
            &spheres,
            None,
            &mut flat,
        );
        for i in 0..37 {
            let mut f = vec![0.0f32; 16];
            crate::receiver::accumulate_log(&ctx.shexp, positions[i], normals[i], &spheres, &mut f);
            let mut g = vec![0.0f32; 16];
            ctx.shexp
                .exp(ExpMethod::Hyb { threshold: 0.25 }, &f, &mut g);
            let want = map.shade_view(normals[i], (eye - positions[i]).normalize(), &g);
            for c in 0..3 {
                assert!((d[i][c] - flat[i][c]).abs() < 1e-4 * flat[i][c].abs().max(1.0));
                assert!(
                    (s[i][c] - want[c]).abs() < 1e-3 * want[c].abs().max(1.0),
                    "{i} {c}"
                );
            }
        }
    }

    /// What blocks a ray in the quadrature truth.
    enum Blocker {
        Sphere(Vec3, f32),
        /// The plane `y = 0` (the receiver is above it).
        Ground,
    }

    fn blocked(p: Vec3, w: Vec3, n: Vec3, blockers: &[Blocker]) -> bool {
        if w.dot(n) <= 0.0 {
            return true; // the receiver's own surface
        }
        blockers.iter().any(|b| match *b {
            Blocker::Ground => w.y < 0.0,
            Blocker::Sphere(c, r) => {
                let v = c - p;
                let tc = v.dot(w);
                tc > 0.0 && v.length_squared() - tc * tc < r * r
            }
        })
    }

    /// `∫ (s+1)/(2π) max(r·ω, 0)^s L(ω) V(ω) dω` with the true (unprojected) lobe and
    /// ray-cast binary visibility: a polar grid about `r` (midpoints in `cos γ ∈ [0, 1]`
    /// and φ), 768 × 768 rays.
    fn true_glossy(
        light: &ShLight,
        p: Vec3,
        n: Vec3,
        r: Vec3,
        s: f32,
        blockers: &[Blocker],
    ) -> [f64; 3] {
        let (t, b) = r.any_orthonormal_pair();
        let (nz, nphi) = (768usize, 768usize);
        let mut sum = [0.0f64; 3];
        for i in 0..nz {
            let z = (i as f64 + 0.5) / nz as f64;
            let lobe = (s as f64 + 1.0) / std::f64::consts::TAU * z.powf(s as f64);
            let sz = (1.0 - z * z).sqrt();
            for j in 0..nphi {
                let phi = std::f64::consts::TAU * (j as f64 + 0.5) / nphi as f64;
                let w = (r.as_dvec3() * z
                    + t.as_dvec3() * (sz * phi.cos())
                    + b.as_dvec3() * (sz * phi.sin()))
                .as_vec3();
                if blocked(p, w, n, blockers) {
                    continue;
                }
                let l = light.eval(w.to_array());
                for c in 0..3 {
                    sum[c] += lobe * l[c] as f64;
                }
            }
        }
        let dw = std::f64::consts::TAU / (nz * nphi) as f64;
        sum.map(|x| x * dw)
    }

    /// SH projection of the true binary visibility (including the receiver's own surface),
    /// by the same kind of quadrature over the whole sphere.
    fn projected_truth(n_bands: usize, p: Vec3, n: Vec3, blockers: &[Blocker]) -> Vec<f32> {
        let nc = n_coeffs(n_bands);
        let (nz, nphi) = (512usize, 1024usize);
        let mut acc = vec![0.0f64; nc];
        let mut y = vec![0.0f32; nc];
        for i in 0..nz {
            let z = -1.0 + 2.0 * (i as f64 + 0.5) / nz as f64;
            let sz = (1.0 - z * z).sqrt();
            for j in 0..nphi {
                let phi = std::f64::consts::TAU * (j as f64 + 0.5) / nphi as f64;
                let w = Vec3::new((sz * phi.cos()) as f32, (sz * phi.sin()) as f32, z as f32);
                if blocked(p, w, n, blockers) {
                    continue;
                }
                prt_sh::eval_basis(n_bands, w.to_array(), &mut y);
                for k in 0..nc {
                    acc[k] += y[k] as f64;
                }
            }
        }
        let dw = 4.0 * std::f64::consts::PI / (nz * nphi) as f64;
        acc.iter().map(|a| (a * dw) as f32).collect()
    }

    #[test]
    fn glossy_against_quadrature_of_the_true_lobe() {
        // Receivers with their spheres (the SHEXP input) and the exact blockers of the truth.
        let ground = 1.0e4f32;
        type Config = (&'static str, Vec3, Vec3, Vec3, Vec<Sphere>, Vec<Blocker>);
        let configs: Vec<Config> = vec![
            (
                "one cap",
                Vec3::ZERO,
                Vec3::Y,
                Vec3::new(0.3, 1.0, 0.1).normalize(),
                vec![Sphere {
                    center: Vec3::new(0.6, 2.0, 0.2),
                    radius: 0.7,
                }],
                vec![Blocker::Sphere(Vec3::new(0.6, 2.0, 0.2), 0.7)],
            ),
            (
                "two caps",
                Vec3::ZERO,
                Vec3::Y,
                Vec3::new(-0.2, 1.0, 0.3).normalize(),
                vec![
                    Sphere {
                        center: Vec3::new(0.5, 1.8, 0.3),
                        radius: 0.6,
                    },
                    Sphere {
                        center: Vec3::new(-0.6, 1.6, 0.4),
                        radius: 0.5,
                    },
                ],
                vec![
                    Blocker::Sphere(Vec3::new(0.5, 1.8, 0.3), 0.6),
                    Blocker::Sphere(Vec3::new(-0.6, 1.6, 0.4), 0.5),
                ],
            ),
            (
                // A wall point 0.3 above the ground, normal +X, reflecting towards the ground:
                // the plane enters SHEXP as the 90° cap about −Y (see `ground_proxy` below
                // for a huge sphere through the tangent-plane shrink instead).
                "ground plane",
                Vec3::new(0.0, 0.3, 0.0),
                Vec3::X,
                Vec3::new(0.8, -0.25, 0.3).normalize(),
                vec![],
                vec![Blocker::Ground],
            ),
        ];
        let mut worst_hp = 0.0f64;
        for n_bands in [4usize, 6] {
            let ctx = FrameContext::new(sky(n_bands));
            let nc = n_coeffs(n_bands);
            for exponent in [4.0f32, 16.0, 32.0] {
                let map = GlossyCubeMap::for_frame(&ctx, exponent);
                for (name, p, n, r, spheres, blockers) in &configs {
                    let truth = true_glossy(&ctx.lighting, *p, *n, *r, exponent, blockers);
                    let unshadowed = true_glossy(&ctx.lighting, *p, *n, *r, exponent, &[]);
                    let mut rows = Vec::new();
                    let is_ground = *name == "ground plane";
                    for method in [
                        VisibilityMethod::Shexp(ExpMethod::Hyb { threshold: 0.25 }),
                        VisibilityMethod::Products,
                    ] {
                        let mut g = vec![0.0f32; nc];
                        if is_ground {
                            // The 90° cap about −Y, by log + exp or as one cap's visibility.
                            let mut f = vec![0.0f32; nc];
                            let half_pi = std::f32::consts::FRAC_PI_2;
                            ctx.shexp
                                .log_table
                                .accumulate([0.0, -1.0, 0.0], half_pi, None, &mut f);
                            match method {
                                VisibilityMethod::Shexp(e) => ctx.shexp.exp(e, &f, &mut g),
                                _ => {
                                    g[0] = SQRT_4PI as f32;
                                    prt_sh::experiment::multiply_by_cap(
                                        &ctx.shexp,
                                        &mut g,
                                        [0.0, -1.0, 0.0],
                                        0.0,
                                    );
                                }
                            }
                        } else {
                            visibility(&ctx, method, &[*p], &[*n], spheres, None, &mut g);
                        }
                        rows.push((method.label(), map.shade(*r, &g)));
                    }
                    let gt = projected_truth(n_bands, *p, *n, blockers);
                    rows.push(("projected truth".into(), map.shade(*r, &gt)));
                    let lum = |c: [f64; 3]| c.iter().sum::<f64>();
                    let (t, u) = (lum(truth), lum(unshadowed));
                    let errs: Vec<f64> = rows
                        .iter()
                        .map(|(_, v)| (lum(v.map(|x| x as f64)) - t).abs() / u)
                        .collect();
                    println!(
                        "glossy n = {n_bands}, s = {exponent:>2}, {name:>12}: truth {t:.4} (unshadowed {u:.4}); error / unshadowed: HYB {:.4}, products {:.4}, projected truth {:.4}",
                        errs[0], errs[1], errs[2]
                    );
                    // The band limit dominates: the n-band lobe blurs the highlight, and the
                    // projected truth (exact V on n bands) errs as much.
                    let tol = tol_vs_truth(n_bands, exponent);
                    assert!(
                        errs[0] < tol && errs[1] < tol,
                        "{name}, n = {n_bands}, s = {exponent}: {errs:?} ≥ {tol}"
                    );
                    // HYB vs the product path: the exponentiation error only.
                    let hp = (lum(rows[0].1.map(|x| x as f64)) - lum(rows[1].1.map(|x| x as f64)))
                        .abs()
                        / u;
                    println!("    HYB vs products {hp:.4}");
                    worst_hp = worst_hp.max(hp);
                }
            }
        }
        assert!(worst_hp < TOL_HYB_VS_PRODUCTS, "HYB vs products {worst_hp}");
        // The ground as a huge sphere through the tangent-plane shrink: a wall receiver
        // (h = 0) sees it shrunk to a 27° cap instead of the quarter-space below it.
        let ctx = FrameContext::new(sky(4));
        let map = GlossyCubeMap::for_frame(&ctx, 4.0);
        let (p, n, r) = (
            Vec3::new(0.0, 0.3, 0.0),
            Vec3::X,
            Vec3::new(0.8, -0.25, 0.3).normalize(),
        );
        let proxy = [Sphere {
            center: Vec3::new(0.0, -ground, 0.0),
            radius: ground,
        }];
        let mut g = vec![0.0f32; 16];
        visibility(
            &ctx,
            VisibilityMethod::Shexp(ExpMethod::Hyb { threshold: 0.25 }),
            &[p],
            &[n],
            &proxy,
            None,
            &mut g,
        );
        let lum = |c: [f64; 3]| c.iter().sum::<f64>();
        let truth = lum(true_glossy(&ctx.lighting, p, n, r, 4.0, &[Blocker::Ground]));
        let u = lum(true_glossy(&ctx.lighting, p, n, r, 4.0, &[]));
        let e = (lum(map.shade(r, &g).map(|x| x as f64)) - truth).abs() / u;
        println!(
            "ground as a sphere proxy through the shrink (n = 4, s = 4): error / unshadowed {e:.3}"
        );
        assert!(
            e > 0.3,
            "the proxy error is known to be large; if it is not, update the note"
        );
    }

    /// HYB vs the per-blocker product path on these configurations: the exponentiation error,
    /// largest for the 90° ground cap (measured ≤ 0.042, at 6 bands, s = 4).
    const TOL_HYB_VS_PRODUCTS: f64 = 0.06;

    /// Glossy error vs the true lobe, relative to the unshadowed glossy radiance, by band count and
    /// exponent: measured maxima over the three configurations ×1.3 (the projected truth's
    /// own band-limit error is of the same size).
    fn tol_vs_truth(n_bands: usize, s: f32) -> f64 {
        let measured = match (n_bands, s as u32) {
            (4, 4) => 0.049,
            (4, 16) => 0.32,
            (4, 32) => 0.512,
            (6, 4) => 0.041,
            (6, 16) => 0.12,
            (6, 32) => 0.24,
            _ => 1.0,
        };
        1.3 * measured
    }
}
