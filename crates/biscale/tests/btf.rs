//! BTF synthesis checks: analytic flat patch, reciprocity, periodicity, and entries against an
//! independent ray caster over the same height field as triangles (`prt-accel`).

use glam::Vec3;
use prt_accel::{Backend, Bvh, Geometry};
use prt_biscale::btf::{
    DirSampling, HeightField, MicroBrdf, Pattern, SynthConfig, facet_tangent, reference_height,
    synthesize, synthesize_from, texel_samples,
};
use prt_geom::Ray;

/// f32 rounding of a product of a few terms.
const TOL_FLAT: f32 = 1e-6;

#[test]
fn flat_lambertian_gives_cosine_over_pi() {
    let cfg = SynthConfig {
        pattern: Pattern::Flat,
        brdf: MicroBrdf::Lambertian,
        res: 4,
        spp: 1,
        ..SynthConfig::default()
    };
    let btf = synthesize(&cfg);
    let lights = btf.light.dirs();
    let a = Pattern::Flat.eval(0.0, 0.0).1;
    for texel in 0..16 {
        for v in 0..btf.view.len() {
            for (j, l) in lights.iter().enumerate() {
                let b = btf.lights(texel, v)[j];
                for c in 0..3 {
                    let want = a[c] * l[2] / std::f32::consts::PI;
                    assert!((b[c] - want).abs() < TOL_FLAT, "{b:?} vs {want}");
                }
            }
        }
    }
}

#[test]
fn direction_sampling_weights_and_bins() {
    for s in [
        DirSampling::default(),
        DirSampling::EqualArea {
            n_theta: 3,
            n_phi: 5,
        },
        DirSampling::Ubo81,
    ] {
        let w: f64 = s.weights().iter().map(|&x| x as f64).sum();
        assert!((w - std::f64::consts::TAU).abs() < 1e-4, "{s:?}: {w}");
        for (i, d) in s.dirs().iter().enumerate() {
            assert_eq!(s.bin_of(*d), Some(i), "{s:?}");
            let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            assert!((n - 1.0).abs() < 1e-5);
        }
        assert_eq!(s.bin_of([0.0, 0.0, -1.0]), None);
    }
    assert_eq!(DirSampling::parse("8x8"), Ok(DirSampling::default()));
    assert!(DirSampling::parse("0x8").is_err());
    assert!(DirSampling::parse("100x100").is_err());
}

/// Patch-averaged b(v, l)/cos θ_l is symmetric for reciprocal BRDFs (single scattering with
/// masking and shadowing). The asymmetry is Monte Carlo noise that falls as 1/√samples:
/// Lambertian bumps 7.9 % at 8² texels × 16 samples, 2.7 % at × 64, 0.7 % at 16² × 64;
/// Phong bricks 6.3 % at 16² × 16 and 2.8 % at 16² × 64. At 16² × 36 (used here) the
/// worst of the three materials is printed; 7 % leaves room for seeds.
const TOL_RECIPROCITY: f64 = 0.07;

#[test]
fn patch_average_is_reciprocal() {
    let dirs = DirSampling::EqualArea {
        n_theta: 3,
        n_phi: 4,
    };
    for (pattern, brdf) in [
        (Pattern::Bumps, MicroBrdf::Lambertian),
        (
            Pattern::Bricks,
            MicroBrdf::Phong {
                kd: 0.5,
                ks: 0.4,
                exponent: 8.0,
            },
        ),
        (
            Pattern::Weave,
            MicroBrdf::AshikhminShirley {
                rd: 0.5,
                rs: 0.4,
                nu: 8.0,
                nv: 30.0,
            },
        ),
    ] {
        let cfg = SynthConfig {
            pattern,
            brdf,
            amplitude: 0.06,
            grid: 32,
            res: 16,
            view: dirs,
            light: dirs,
            spp: 36,
            seed: 3,
        };
        let btf = synthesize(&cfg);
        let d = dirs.dirs();
        let n = d.len();
        let mut mean = vec![0.0f64; n * n];
        for texel in 0..256 {
            for v in 0..n {
                for l in 0..n {
                    let b = btf.lights(texel, v)[l];
                    mean[v * n + l] += (b[0] + b[1] + b[2]) as f64 / 256.0 / d[l][2] as f64;
                }
            }
        }
        let scale = mean.iter().sum::<f64>() / (n * n) as f64;
        let mut worst = 0.0f64;
        for v in 0..n {
            for l in 0..n {
                worst = worst.max((mean[v * n + l] - mean[l * n + v]).abs() / scale);
            }
        }
        println!("{pattern:?}: asymmetry {worst:.4}");
        assert!(worst < TOL_RECIPROCITY, "{pattern:?}: asymmetry {worst}");
    }
}

#[test]
fn height_field_is_periodic() {
    for p in Pattern::ALL {
        let hf = HeightField::from_pattern(p, 32, 0.1);
        for &(x, y) in &[(0.13f32, 0.71f32), (0.5, 0.02), (0.97, 0.99)] {
            let a = hf.height_normal(x, y);
            let b = hf.height_normal(x + 1.0, y - 2.0);
            assert!(
                (a.0 - b.0).abs() < 1e-5 && (a.1 - b.1).length() < 1e-4,
                "{p:?}"
            );
        }
    }
}

/// Entries against ray casting the same triangles with the BVH (independent intersection
/// code): the height-field walk is exact for the piecewise-planar surface, so entries agree
/// to f32 rounding: measured worst 1.4e-6 (bumps), 3.8e-6 (scales, bricks) relative to the
/// entry (or to 0.05 where smaller); 1e-4 leaves room for a shadow ray grazing an edge.
const TOL_VS_MESH: f32 = 1e-4;

#[test]
fn entries_match_ray_cast_mesh() {
    for (pattern, brdf) in [
        (Pattern::Bumps, MicroBrdf::Lambertian),
        (
            Pattern::Scales,
            MicroBrdf::Phong {
                kd: 0.6,
                ks: 0.3,
                exponent: 10.0,
            },
        ),
        (Pattern::Bricks, MicroBrdf::HELM),
    ] {
        let hf = HeightField::from_pattern(pattern, 24, 0.08);
        let cfg = SynthConfig {
            pattern,
            brdf,
            grid: 24,
            res: 4,
            view: DirSampling::EqualArea {
                n_theta: 3,
                n_phi: 3,
            },
            light: DirSampling::EqualArea {
                n_theta: 3,
                n_phi: 4,
            },
            spp: 4,
            seed: 9,
            ..SynthConfig::default()
        };
        let btf = synthesize_from(&hf, &cfg);
        let (pos, tris) = hf.tile_mesh(3);
        let bvh = Bvh::build(
            &Geometry {
                positions: &pos,
                triangles: &tris,
                spheres: &[],
            },
            Backend::Obvhs,
        )
        .expect("bvh");
        let z_ref = reference_height(&hf);
        let views = cfg.view.dirs();
        let lights = cfg.light.dirs();
        let mut worst = 0.0f32;
        for texel in [0usize, 5, 10, 15] {
            let samples = texel_samples(cfg.seed, cfg.res, texel, cfg.spp);
            for (vi, wo) in views.iter().enumerate() {
                let wo = Vec3::from(*wo);
                for (li, wi) in lights.iter().enumerate() {
                    let wi = Vec3::from(*wi);
                    let mut acc = Vec3::ZERO;
                    for s in &samples {
                        let start = Vec3::new(s[0], s[1], z_ref) + wo * 1.0;
                        let hit = bvh.intersect(&Ray::new(start, -wo), 10.0).expect("hit");
                        let p = start - wo * hit.t;
                        let n = if hit.normal.z < 0.0 {
                            -hit.normal
                        } else {
                            hit.normal
                        };
                        let cos = n.dot(wi);
                        if cos <= 0.0 {
                            continue;
                        }
                        if bvh.occluded(&Ray::new(p + n * 1e-4, wi), 10.0) {
                            continue;
                        }
                        let albedo = hf.albedo[{
                            let g = hf.n as i64;
                            let i = ((p.x * hf.n as f32).round() as i64).rem_euclid(g);
                            let j = ((p.y * hf.n as f32).round() as i64).rem_euclid(g);
                            (j * g + i) as usize
                        }];
                        let f = brdf.eval(albedo, n, facet_tangent(n), wo, wi);
                        acc += Vec3::from(f) * cos;
                    }
                    let want = acc / samples.len() as f32;
                    let got = Vec3::from(btf.lights(texel, vi)[li]);
                    let err = (got - want).abs().max_element() / want.max_element().max(0.05);
                    worst = worst.max(err);
                }
            }
        }
        println!("{pattern:?}: worst relative difference vs mesh {worst:.2e}");
        assert!(worst < TOL_VS_MESH, "{pattern:?}: {worst}");
    }
}
