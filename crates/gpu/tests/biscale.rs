//! The GPU bi-scale pass (`prt_gpu::biscale`, eq. 4.5) against the CPU frame
//! (`prt_biscale::render::shade_lobes_into`, bit for bit `prt_biscale::frame::shade_pixel`
//! with `ShadePath::Lobes`) on the same rasterised pixels of a waving cloth with a fitted
//! RTT, the normal-map path (eq. 4.6, the same pass over `Material::normal_map_lobes`)
//! against the CPU's normal-map kernel, on whatever adapter exists (lavapipe in CI; a visible skip without one), and its
//! input checks. The layout of its structs against the WGSL is in `layout.rs`.

use glam::Vec3;
use prt_biscale::btf::{DirSampling, MicroBrdf, Pattern, SynthConfig, synthesize};
use prt_biscale::frame::{Material, ShadePath, shade_pixel};
use prt_biscale::lobes::{FitConfig, LobeRtt, fit_lobes};
use prt_biscale::render::{
    NONE, RasterTarget, rasterize, shade_into, shade_lobes_into, vertex_lighting,
};
use prt_biscale::rtt::project_rtt;
use prt_biscale::scenes::{BiscaleScene, ClothConfig};
use prt_gpu::{BiscaleFrame, GpuBiscale, GpuError, GpuLobes, GpuPixel};
use prt_scene::{Camera, TriangleMesh};
use prt_sh::{ExpMethod, ShLight, Shexp};

/// p99 of the per-pixel difference (largest channel) relative to the mean pixel value: f32 on
/// both sides with the same operation order up to FMA contraction, the GPU's `length`,
/// `sqrt` and division, and the generated twins of the SH basis. Measured on lavapipe:
/// p99 3.4e-7 and max 5.3e-7 at 4 bands (a few ulps of the sums); 1e-5 leaves room for
/// hardware adapters' fused and approximated arithmetic.
const TOL_P99_REL_MEAN: f32 = 1e-5;
/// Pixels beyond this may only be those whose texel or view bin flips at a bin border
/// between the two roundings (another cell, another value; none on lavapipe).
const TOL_PIXEL_REL_MEAN: f32 = 1e-5;
/// The fraction of such flipped pixels allowed (under 1 %, so the p99 is a clean pixel).
const MAX_FLIPPED_FRACTION: f64 = 0.005;
/// The GPU's rasteriser and the CPU's (`prt_biscale::render::rasterize`) pick the same
/// triangle except along edges, where their sample rules and projection roundings differ.
const MIN_SAME_TRIANGLE: f64 = 0.97;

fn material(n_bands: usize, n_lobes: usize) -> Material {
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
    let rtt = project_rtt(&btf, n_bands);
    let (lobes, _) = fit_lobes(
        &rtt,
        &FitConfig {
            n_lobes,
            coherence: true,
        },
    );
    Material::new(rtt, lobes).expect("matching rtt and lobes")
}

fn gpu_lobes(l: &LobeRtt) -> GpuLobes<'_> {
    let DirSampling::EqualArea { n_theta, n_phi } = l.view else {
        panic!("equal-area views")
    };
    GpuLobes {
        res_u: l.res_u,
        res_v: l.res_v,
        n_theta,
        n_phi,
        n_bands: l.n_bands,
        n_lobes: l.n_lobes,
        axes: &l.axes,
        zh: &l.zh,
    }
}

fn light() -> ShLight {
    let mut rgb = vec![[0.0f32; 3]; 16];
    rgb[0] = [3.0, 2.5, 2.0];
    rgb[1] = [0.4, 0.3, 0.2];
    rgb[2] = [1.2; 3];
    rgb[3] = [0.5, 0.2, 0.1];
    rgb[5] = [0.3; 3];
    rgb[7] = [-0.2, 0.1, 0.15];
    ShLight::from_rgb(&rgb)
}

/// Right-handed look-at (the basis of `prt_render::CameraRig`: right = forward × up) and
/// perspective projection with wgpu's depth range 0..1.
fn view_proj(cam: &Camera, aspect: f32, near: f32, far: f32) -> glam::Mat4 {
    use glam::Vec4;
    let f = (cam.target - cam.eye).normalize();
    let s = f.cross(cam.up).normalize();
    let u = s.cross(f);
    let e = cam.eye;
    let view = glam::Mat4::from_cols(
        Vec4::new(s.x, u.x, -f.x, 0.0),
        Vec4::new(s.y, u.y, -f.y, 0.0),
        Vec4::new(s.z, u.z, -f.z, 0.0),
        Vec4::new(-s.dot(e), -u.dot(e), f.dot(e), 1.0),
    );
    let h = 1.0 / (0.5 * cam.vfov_deg.to_radians()).tan();
    let r = far / (near - far);
    let proj = glam::Mat4::from_cols(
        Vec4::new(h / aspect, 0.0, 0.0, 0.0),
        Vec4::new(0.0, h, 0.0, 0.0),
        Vec4::new(0.0, 0.0, r, -1.0),
        Vec4::new(0.0, 0.0, r * near, 0.0),
    );
    proj * view
}

/// The camera above and to the side of `mesh`.
fn camera(mesh: &TriangleMesh) -> Camera {
    let (lo, hi) = mesh.bounding_box().expect("a mesh");
    let c = (lo + hi) * 0.5;
    let d = (hi - lo).length();
    Camera {
        eye: c + Vec3::new(0.35, 0.8, 0.6) * d,
        target: c,
        up: Vec3::Y,
        vfov_deg: 40.0,
    }
}

#[test]
fn gpu_lobes_pass_matches_the_cpu_frame() {
    let Some(gpu) = prt_gpu::context_or_skip("gpu_lobes_pass_matches_the_cpu_frame") else {
        return;
    };
    for (n_bands, n_lobes) in [(4, 2), (6, 4)] {
        lobes_pass_matches(&gpu, n_bands, n_lobes, ShadePath::Lobes);
    }
}

/// The normal-map path (eq. 4.6) on the GPU: the lobe pass over
/// `Material::normal_map_lobes` (one ZH lobe per texel about its normal-map normal)
/// against the CPU's normal-map kernel (`shade_pixel` with `ShadePath::NormalMap`), with
/// the lobe path's tolerances.
#[test]
fn gpu_normal_map_pass_matches_the_cpu_frame() {
    let Some(gpu) = prt_gpu::context_or_skip("gpu_normal_map_pass_matches_the_cpu_frame") else {
        return;
    };
    for n_bands in [4, 6] {
        lobes_pass_matches(&gpu, n_bands, 2, ShadePath::NormalMap);
    }
}

/// One material (`n_bands`, `n_lobes`) on the cloth by `path` (the lobes, or the normal
/// map as one lobe per texel), frames as built and mirrored.
fn lobes_pass_matches(gpu: &prt_gpu::GpuContext, n_bands: usize, n_lobes: usize, path: ShadePath) {
    let material = material(n_bands, n_lobes);
    let lobes = match path {
        ShadePath::NormalMap => material.normal_map_lobes(),
        _ => material.lobes.clone(),
    };
    let pass = GpuBiscale::new(gpu, &gpu_lobes(&lobes)).expect("lobes upload");
    let posed = BiscaleScene::Cloth(ClothConfig {
        n: 21,
        ..ClothConfig::default()
    })
    .pose(0.4);
    let shexp = Shexp::new(n_bands);
    let rec = &posed.receiver;
    let lighting = vertex_lighting(
        &shexp,
        ExpMethod::Hyb { threshold: 0.25 },
        &light(),
        &rec.positions,
        &rec.normals,
        &posed.spheres,
        None,
    );
    let cam = camera(rec);
    let (w, h) = (96u32, 72u32);
    let mut target = RasterTarget::default();
    rasterize(rec, &cam, w, h, &mut target);
    let covered = target.tri.iter().filter(|&&t| t != NONE).count();
    assert!(
        covered > 2000,
        "{covered} covered pixels: the camera misses the cloth"
    );
    // As the cloth is built (tangent w = +1), then mirrored (w = −1: det Q = −1).
    for mirrored in [false, true] {
        let mut mesh = rec.clone();
        if mirrored {
            for t in mesh.tangents.as_mut().expect("tangents") {
                t.w = -t.w;
            }
        }
        let mut cpu = vec![[0.0f32; 3]; (w * h) as usize];
        if path == ShadePath::NormalMap {
            shade_into(&target, &mut cpu, &|tri, bary| {
                shade_pixel(&material, path, &mesh, &lighting, tri, bary, cam.eye)
            });
        } else {
            shade_lobes_into(
                &target,
                &mut cpu,
                &|_| &material,
                &mesh,
                &lighting,
                cam.eye,
                mesh.triangles.len(),
                &|_, _| [0.0; 3],
            );
        }
        let pixels: Vec<GpuPixel> = target
            .tri
            .iter()
            .zip(&target.bary)
            .map(|(&t, &b)| GpuPixel::new(t, b))
            .collect();
        let out = pass
            .shade(
                gpu,
                &BiscaleFrame {
                    positions: &mesh.positions,
                    normals: &mesh.normals,
                    tangents: mesh.tangents.as_ref().expect("tangents"),
                    uvs: mesh.uvs.as_ref().expect("uvs"),
                    triangles: &mesh.triangles,
                    f: &lighting.f,
                    pixels: &pixels,
                    eye: cam.eye,
                },
            )
            .expect("gpu shading");
        assert_eq!(out.len(), pixels.len());
        let mean = cpu
            .iter()
            .zip(&target.tri)
            .filter(|(_, t)| **t != NONE)
            .map(|(c, _)| (c[0] + c[1] + c[2]) as f64 / 3.0)
            .sum::<f64>() as f32
            / covered as f32;
        assert!(mean > 1e-3, "a lit cloth (mean {mean})");
        let mut diffs = Vec::with_capacity(covered);
        for ((c, g), &t) in cpu.iter().zip(&out).zip(&target.tri) {
            if t == NONE {
                assert_eq!(*g, [0.0; 3], "pixels without a triangle are black");
                continue;
            }
            let e = (0..3).map(|k| (c[k] - g[k]).abs()).fold(0.0f32, f32::max) / mean;
            diffs.push(e);
        }
        diffs.sort_by(f32::total_cmp);
        let p50 = diffs[diffs.len() / 2];
        let p99 = diffs[diffs.len() * 99 / 100];
        let worst = *diffs.last().unwrap();
        let flipped = diffs.iter().filter(|&&e| e > TOL_PIXEL_REL_MEAN).count();
        let frac = flipped as f64 / covered as f64;
        println!(
            "{} ({}, {n_bands} bands, {n_lobes} lobes, {}): {covered} pixels, mean {mean:.4}; |gpu - cpu| / mean: p50 {p50:.2e}, p99 \
             {p99:.2e}, max {worst:.2e}; {flipped} beyond {TOL_PIXEL_REL_MEAN:.0e}",
            gpu.describe(),
            path.name(),
            if mirrored {
                "mirrored frames"
            } else {
                "frames as built"
            },
        );
        assert!(p99 <= TOL_P99_REL_MEAN, "p99 {p99:.2e}");
        assert!(
            frac <= MAX_FLIPPED_FRACTION,
            "{flipped} pixels differ ({frac:.4})"
        );
    }
}

/// The raster path (`GpuBiscale::render`: the GPU rasterises the deformed cloth and shades
/// eq. 4.5 per fragment) against `shade_pixel` at the triangle and barycentrics the GPU
/// rasterised (the same tolerances as the compute pass), and its coverage against the CPU
/// rasteriser's.
#[test]
fn gpu_raster_path_matches_the_cpu_frame() {
    let Some(gpu) = prt_gpu::context_or_skip("gpu_raster_path_matches_the_cpu_frame") else {
        return;
    };
    let material = material(4, 2);
    let pass = GpuBiscale::new(&gpu, &gpu_lobes(&material.lobes)).expect("lobes upload");
    let posed = BiscaleScene::Cloth(ClothConfig {
        n: 21,
        ..ClothConfig::default()
    })
    .pose(0.4);
    let shexp = Shexp::new(4);
    let mesh = &posed.receiver;
    let lighting = vertex_lighting(
        &shexp,
        ExpMethod::Hyb { threshold: 0.25 },
        &light(),
        &mesh.positions,
        &mesh.normals,
        &posed.spheres,
        None,
    );
    let cam = camera(mesh);
    let (w, h) = (96u32, 72u32);
    let d = (cam.target - cam.eye).length();
    let view_proj = view_proj(&cam, w as f32 / h as f32, 0.01 * d, 10.0 * d);
    let frame = pass
        .render(
            &gpu,
            &BiscaleFrame {
                positions: &mesh.positions,
                normals: &mesh.normals,
                tangents: mesh.tangents.as_ref().expect("tangents"),
                uvs: mesh.uvs.as_ref().expect("uvs"),
                triangles: &mesh.triangles,
                f: &lighting.f,
                pixels: &[],
                eye: cam.eye,
            },
            view_proj,
            w,
            h,
        )
        .expect("gpu raster");
    assert_eq!(frame.radiance.len(), (w * h) as usize);
    let mut target = RasterTarget::default();
    rasterize(mesh, &cam, w, h, &mut target);
    let (mut either, mut same_tri) = (0usize, 0usize);
    let mut cpu_at_gpu = Vec::new();
    for (i, p) in frame.pixels.iter().enumerate() {
        let cpu_tri = target.tri[i];
        if p.tri != NONE || cpu_tri != NONE {
            either += 1;
            same_tri += usize::from(p.tri == cpu_tri);
        }
        if p.tri == NONE {
            assert_eq!(
                frame.radiance[i], [0.0; 3],
                "pixels without a triangle are black"
            );
            continue;
        }
        let c = shade_pixel(
            &material,
            ShadePath::Lobes,
            mesh,
            &lighting,
            p.tri as usize,
            [p.b0, p.b1, p.b2],
            cam.eye,
        );
        cpu_at_gpu.push((c, frame.radiance[i]));
    }
    let covered = cpu_at_gpu.len();
    assert!(
        covered > 2000,
        "{covered} pixels drawn: the camera misses the cloth"
    );
    let mean = cpu_at_gpu
        .iter()
        .map(|(c, _)| (c[0] + c[1] + c[2]) as f64 / 3.0)
        .sum::<f64>() as f32
        / covered as f32;
    let mut diffs: Vec<f32> = cpu_at_gpu
        .iter()
        .map(|(c, g)| (0..3).map(|k| (c[k] - g[k]).abs()).fold(0.0f32, f32::max) / mean)
        .collect();
    diffs.sort_by(f32::total_cmp);
    let p99 = diffs[diffs.len() * 99 / 100];
    let worst = *diffs.last().unwrap();
    let flipped = diffs.iter().filter(|&&e| e > TOL_PIXEL_REL_MEAN).count();
    let agree = same_tri as f64 / either.max(1) as f64;
    println!(
        "{}: raster path, {covered} fragments; |gpu - shade_pixel at the gpu's barycentrics| / \
         mean: p99 {p99:.2e}, max {worst:.2e}, {flipped} beyond {TOL_PIXEL_REL_MEAN:.0e}; same \
         triangle as the CPU rasteriser at {:.2} % of the {either} pixels either covers",
        gpu.describe(),
        100.0 * agree
    );
    assert!(p99 <= TOL_P99_REL_MEAN, "p99 {p99:.2e}");
    assert!(
        flipped as f64 / covered as f64 <= MAX_FLIPPED_FRACTION,
        "{flipped} fragments differ"
    );
    assert!(
        agree >= MIN_SAME_TRIANGLE,
        "the GPU and CPU rasterisers agree on {agree:.4} of the pixels"
    );
}

#[test]
fn bad_inputs_are_refused() {
    let Some(gpu) = prt_gpu::context_or_skip("bad_inputs_are_refused") else {
        return;
    };
    let axes = vec![[0.0, 0.0, 1.0]; 8];
    let zh = vec![[1.0; 3]; 8 * 2];
    let lobes = GpuLobes {
        res_u: 1,
        res_v: 1,
        n_theta: 2,
        n_phi: 4,
        n_bands: 2,
        n_lobes: 1,
        axes: &axes,
        zh: &zh,
    };
    let short = GpuLobes {
        axes: &axes[..7],
        ..lobes
    };
    assert!(matches!(
        GpuBiscale::new(&gpu, &short),
        Err(GpuError::Invalid(_))
    ));
    let nine = GpuLobes {
        n_bands: 9,
        ..lobes
    };
    assert!(matches!(
        GpuBiscale::new(&gpu, &nine),
        Err(GpuError::Invalid(_))
    ));
    let pass = GpuBiscale::new(&gpu, &lobes).expect("valid lobes");
    let p = [Vec3::ZERO, Vec3::X, Vec3::Y];
    let n = [Vec3::Z; 3];
    let t = [glam::Vec4::X; 3];
    let uv = [glam::Vec2::ZERO; 3];
    let f = vec![0.1f32; 3 * 3 * 4];
    let frame = BiscaleFrame {
        positions: &p,
        normals: &n,
        tangents: &t,
        uvs: &uv,
        triangles: &[[0, 1, 2]],
        f: &f,
        pixels: &[GpuPixel::new(0, [0.2, 0.3, 0.5]), GpuPixel::default()],
        eye: Vec3::new(0.0, 0.0, 2.0),
    };
    let out = pass.shade(&gpu, &frame).expect("a valid frame");
    assert_eq!(out.len(), 2);
    assert!(out[0][0] > 0.0, "the lit pixel: {:?}", out[0]);
    assert_eq!(out[1], [0.0; 3]);
    let bad_tri = BiscaleFrame {
        triangles: &[[0, 1, 3]],
        ..frame
    };
    assert!(matches!(
        pass.shade(&gpu, &bad_tri),
        Err(GpuError::Invalid(_))
    ));
    let bad_px = BiscaleFrame {
        pixels: &[GpuPixel::new(1, [1.0, 0.0, 0.0])],
        ..frame
    };
    assert!(matches!(
        pass.shade(&gpu, &bad_px),
        Err(GpuError::Invalid(_))
    ));
    let bad_f = BiscaleFrame {
        f: &f[1..],
        ..frame
    };
    assert!(matches!(
        pass.shade(&gpu, &bad_f),
        Err(GpuError::Invalid(_))
    ));
}
