//! The GPU bi-scale pass (`prt_gpu::biscale`, eq. 4.5) against the CPU kernel
//! (`prt_biscale::frame::shade_pixel` with `ShadePath::Lobes`) on a waving cloth, on
//! whatever adapter exists (lavapipe in CI); a visible skip without one.

use glam::Vec3;
use prt_biscale::btf::{DirSampling, MicroBrdf, Pattern, SynthConfig, synthesize};
use prt_biscale::frame::{Material, ShadePath, shade_pixel, shadowed_lighting, shexp_visibility};
use prt_biscale::lobes::{FitConfig, fit_lobes};
use prt_biscale::rtt::project_rtt;
use prt_biscale::scenes::{BiscaleScene, ClothConfig};
use prt_gpu::biscale::{BiscaleFrame, GpuBiscale, GpuLobes, GpuPixel};

/// f32 on both sides with the same operation order up to the SH basis (generated twins)
/// and `atan2`. NOT YET MEASURED: a placeholder bound to be set from the first run.
const TOL_PARITY: f32 = 1e-4;
/// Pixels whose view bin or texel may flip at a border between CPU and GPU rounding.
const MAX_FLIPPED_FRACTION: f64 = 0.01;

#[test]
fn gpu_lobes_pass_matches_the_cpu_kernel() {
    let Some(gpu) = prt_gpu::context_or_skip("gpu_lobes_pass_matches_the_cpu_kernel") else {
        return;
    };
    let btf = synthesize(&SynthConfig {
        pattern: Pattern::Weave,
        brdf: MicroBrdf::Lambertian,
        res: 4,
        grid: 16,
        view: DirSampling::EqualArea {
            n_theta: 2,
            n_phi: 4,
        },
        spp: 1,
        ..SynthConfig::default()
    });
    let rtt = project_rtt(&btf, 4);
    let (lobes, _) = fit_lobes(
        &rtt,
        &FitConfig {
            n_lobes: 2,
            coherence: true,
        },
    );
    let material = Material::new(rtt, lobes).unwrap();
    let frame = BiscaleScene::Cloth(ClothConfig {
        n: 21,
        ..ClothConfig::default()
    })
    .pose(0.4);
    let rec = &frame.receiver;
    let shexp = prt_sh::Shexp::new(4);
    let g = shexp_visibility(
        &shexp,
        prt_sh::ExpMethod::Hyb { threshold: 0.25 },
        &rec.positions,
        &rec.normals,
        &frame.spheres,
    );
    let mut rgb = vec![[0.0f32; 3]; 16];
    rgb[0] = [3.0, 2.5, 2.0];
    rgb[2] = [1.2; 3];
    rgb[3] = [0.5, 0.2, 0.1];
    rgb[5] = [0.3; 3];
    let f = shadowed_lighting(&shexp.tensor, &prt_sh::ShLight::from_rgb(&rgb), &g);
    let eye = Vec3::new(0.3, 2.5, 2.0);
    let pixels: Vec<GpuPixel> = (0..rec.triangles.len() as u32)
        .flat_map(|t| {
            [(0.2f32, 0.3f32), (0.6, 0.1), (0.1, 0.1)].map(|(b1, b2)| GpuPixel {
                tri: t,
                b1,
                b2,
                valid: 1,
            })
        })
        .chain(std::iter::once(GpuPixel::default()))
        .collect();
    let l = &material.lobes;
    let DirSampling::EqualArea { n_theta, n_phi } = l.view else {
        panic!("equal-area views")
    };
    let pass = GpuBiscale::new(
        &gpu,
        &GpuLobes {
            res_u: l.res_u,
            res_v: l.res_v,
            n_theta,
            n_phi,
            n_bands: l.n_bands,
            n_lobes: l.n_lobes,
            axes: &l.axes,
            zh: &l.zh,
        },
    )
    .unwrap();
    let out = pass
        .shade(
            &gpu,
            &BiscaleFrame {
                positions: &rec.positions,
                normals: &rec.normals,
                tangents: rec.tangents.as_ref().unwrap(),
                uvs: rec.uvs.as_ref().unwrap(),
                triangles: &rec.triangles,
                f: &f.f,
                pixels: &pixels,
                eye,
            },
        )
        .unwrap();
    assert_eq!(out.len(), pixels.len());
    assert_eq!(*out.last().unwrap(), [0.0; 3], "invalid pixels are black");
    let mut flipped = 0usize;
    let mut worst = 0.0f32;
    for (p, g) in pixels.iter().zip(&out).take(pixels.len() - 1) {
        let bary = [1.0 - p.b1 - p.b2, p.b1, p.b2];
        let c = shade_pixel(
            &material,
            ShadePath::Lobes,
            rec,
            &f,
            p.tri as usize,
            bary,
            eye,
        );
        let scale = c.iter().fold(1e-3f32, |m, x| m.max(x.abs()));
        let e = (0..3).map(|k| (c[k] - g[k]).abs()).fold(0.0f32, f32::max) / scale;
        if e > TOL_PARITY {
            flipped += 1;
        } else {
            worst = worst.max(e);
        }
    }
    let frac = flipped as f64 / (pixels.len() - 1) as f64;
    println!(
        "{}: {} pixels, max relative difference {worst:.2e}, {flipped} beyond {TOL_PARITY}",
        gpu.describe(),
        pixels.len() - 1
    );
    assert!(
        frac <= MAX_FLIPPED_FRACTION,
        "{flipped} pixels differ ({frac:.4})"
    );
}
