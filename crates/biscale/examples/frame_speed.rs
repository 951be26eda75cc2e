//! Times the fast frame path ([`prt_biscale::render`]) beside the general-purpose one
//! (`prt_render::rasterize` + `prt_render::shade` + `shade_pixel`, `shexp_visibility` +
//! `shadowed_lighting`) on the 51×51 cloth and, if `PRT_SHARED_DATA` (default
//! `../shared/data`) has it, the armadillo, frames interleaved; checks that both give the
//! same bits. A material with made-up lobes (speed does not depend on their values).
//!
//! `cargo run --release -p prt-biscale --example frame_speed [frames]`

use std::time::Instant;

use glam::{Vec2, Vec3};
use prt_biscale::btf::DirSampling;
use prt_biscale::frame::{
    Material, ShadePath, VertexLighting, shade_pixel, shadowed_lighting, shexp_visibility,
};
use prt_biscale::lobes::LobeRtt;
use prt_biscale::render::{RasterTarget, rasterize, shade_into, shade_lobes_into, vertex_lighting};
use prt_biscale::rtt::Rtt;
use prt_biscale::scenes::{BiscaleScene, ClothConfig, cylindrical_uvs, sphere_mesh};
use prt_render::{Background, RasterConfig, frame_bounds_from};
use prt_scene::TriangleMesh;
use prt_sh::{ExpMethod, ShLight, Shexp};

const HYB: ExpMethod = ExpMethod::Hyb { threshold: 0.25 };

fn hash(i: u64) -> f32 {
    let mut x = i.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x1234_5678;
    x ^= x >> 29;
    x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x ^= x >> 32;
    (x >> 40) as f32 / (1u64 << 24) as f32
}

fn material(nb: usize, nl: usize) -> Material {
    let view = DirSampling::EqualArea {
        n_theta: 4,
        n_phi: 4,
    };
    let (res, nc) = (16u32, nb * nb);
    let cells = (res * res) as usize * view.len();
    let rtt = Rtt {
        res_u: res,
        res_v: res,
        view,
        n_bands: nb as u32,
        coeffs: (0..cells * nc)
            .map(|i| [0, 1, 2].map(|c| hash((i * 3 + c) as u64) - 0.3))
            .collect(),
    };
    let axes = (0..cells * nl)
        .map(|i| {
            let v = Vec3::new(
                hash(7 * i as u64) - 0.5,
                hash(7 * i as u64 + 1) - 0.5,
                hash(7 * i as u64 + 2) + 0.2,
            );
            v.normalize().to_array()
        })
        .collect();
    let lobes = LobeRtt {
        res_u: res,
        res_v: res,
        view,
        n_bands: nb as u32,
        n_lobes: nl as u32,
        axes,
        zh: (0..cells * nl * nb)
            .map(|i| [0, 1, 2].map(|c| hash((1000 + i * 3 + c) as u64)))
            .collect(),
        error: vec![0.0; cells],
    };
    Material::new(rtt, lobes).unwrap()
}

fn load_off(path: &std::path::Path) -> Option<TriangleMesh> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut it = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .flat_map(|l| l.split_whitespace());
    if it.next()? != "OFF" {
        return None;
    }
    let nv: usize = it.next()?.parse().ok()?;
    let nf: usize = it.next()?.parse().ok()?;
    it.next()?;
    let mut positions = Vec::with_capacity(nv);
    for _ in 0..nv {
        let v: Vec<f32> = (0..3).filter_map(|_| it.next()?.parse().ok()).collect();
        positions.push(Vec3::new(v[0], v[1], v[2]));
    }
    let mut triangles = Vec::with_capacity(nf);
    for _ in 0..nf {
        let k: usize = it.next()?.parse().ok()?;
        let ids: Vec<u32> = (0..k).filter_map(|_| it.next()?.parse().ok()).collect();
        for j in 1..k - 1 {
            triangles.push([ids[0], ids[j], ids[j + 1]]);
        }
    }
    let mut m = TriangleMesh::from_positions_and_triangles(positions, triangles);
    m.compute_area_weighted_normals();
    Some(m)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

struct Frame {
    mesh: TriangleMesh,
    receiver: TriangleMesh,
    spheres: Vec<prt_geom::Sphere>,
    n_rec: usize,
}

fn posed(scene: &BiscaleScene, t: f32) -> Frame {
    let p = scene.pose(t);
    let mut mesh = p.receiver.clone();
    for s in &p.drawn_spheres {
        let sm = sphere_mesh(s, 32, 16);
        let (uvs, tangents) = (mesh.uvs.take(), mesh.tangents.take());
        mesh.append(&sm);
        let n = mesh.positions.len();
        mesh.uvs = uvs.map(|mut u| {
            u.resize(n, Vec2::ZERO);
            u
        });
        mesh.tangents = tangents.map(|mut t| {
            t.resize(n, glam::Vec4::X);
            t
        });
    }
    Frame {
        n_rec: p.receiver.triangles.len(),
        mesh,
        receiver: p.receiver,
        spheres: p.spheres,
    }
}

fn main() {
    let frames: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(8);
    let (w, h) = (640u32, 480u32);
    let nb = 4;
    let mat = material(nb, 4);
    let shexp = Shexp::new(nb);
    let light = ShLight::from_rgb(
        &(0..nb * nb)
            .map(|i| {
                [0, 1, 2].map(|c| {
                    if i == 0 {
                        3.0
                    } else {
                        hash((50 + i * 3 + c) as u64) - 0.5
                    }
                })
            })
            .collect::<Vec<_>>(),
    );
    let mut scenes = vec![("cloth", BiscaleScene::Cloth(ClothConfig::default()))];
    let shared = std::env::var_os("PRT_SHARED_DATA")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| "../shared/data".into());
    if let Some(m) = load_off(&shared.join("meshes/armadillo.off")) {
        let m = cylindrical_uvs(&m, 8);
        let sc = prt_deform::bending("armadillo", &m, &prt_deform::BendConfig::default());
        let (spheres, _) = prt_shexp::demo::fit_blocker_spheres(&sc.objects[0].mesh, 32).unwrap();
        scenes.push(("armadillo", BiscaleScene::object(&sc, &spheres).unwrap()));
    } else {
        println!("skipped: armadillo (not under {})", shared.display());
    }
    println!(
        "{} threads, {w}x{h}, {frames} frames",
        rayon::current_num_threads()
    );
    for (name, scene) in &scenes {
        let f0 = posed(scene, 0.0);
        let (lo, hi) = f0.mesh.bounding_box().unwrap();
        let from = if *name == "cloth" {
            Vec3::new(0.0, 1.0, 1.1)
        } else {
            Vec3::new(0.35, 0.35, 1.0)
        };
        let camera = frame_bounds_from((lo, hi), 40.0, w as f32 / h as f32, from);
        let order = prt_shexp::receiver_order(&f0.receiver.positions, &f0.receiver.normals);
        let eye = camera.eye;
        let mut target = RasterTarget::default();
        let (mut old_ms, mut new_ms) = ([const { Vec::new() }; 3], [const { Vec::new() }; 4]);
        let mut same = true;
        for k in 0..frames + 1 {
            let fr = posed(scene, scene.period() * k as f32 / frames as f32);
            let rec = &fr.receiver;
            let sh = |l: &VertexLighting, tri: usize, b: [f32; 3]| {
                if tri < fr.n_rec {
                    shade_pixel(&mat, ShadePath::Lobes, rec, l, tri, b, eye)
                } else {
                    [0.5; 3]
                }
            };
            // Old.
            let t0 = Instant::now();
            let g = shexp_visibility(&shexp, HYB, &rec.positions, &rec.normals, &fr.spheres);
            let l_old = shadowed_lighting(&shexp.tensor, &light, &g);
            let t1 = Instant::now();
            let config = RasterConfig {
                width: w,
                height: h,
                camera,
                ..RasterConfig::default()
            };
            let gb = prt_render::rasterize(&fr.mesh, &config);
            let t2 = Instant::now();
            let img_old = prt_render::shade(
                &gb,
                &fr.mesh,
                None,
                &config,
                &Background::Constant([0.0; 3]),
                &|f| sh(&l_old, f.triangle_idx as usize, f.bary),
            );
            let t3 = Instant::now();
            // New.
            let l_new = vertex_lighting(
                &shexp,
                HYB,
                &light,
                &rec.positions,
                &rec.normals,
                &fr.spheres,
                Some(&order),
            );
            let t4 = Instant::now();
            rasterize(&fr.mesh, &camera, w, h, &mut target);
            let t5 = Instant::now();
            let mut img_new = vec![[0.0f32; 3]; (w * h) as usize];
            shade_into(&target, &mut img_new, &|tri, b| sh(&l_new, tri, b));
            let t6 = Instant::now();
            let mut img_simd = vec![[0.0f32; 3]; (w * h) as usize];
            shade_lobes_into(
                &target,
                &mut img_simd,
                &|_| &mat,
                rec,
                &l_new,
                eye,
                fr.n_rec,
                &|_, _| [0.5; 3],
            );
            let t7 = Instant::now();
            if img_simd != img_new {
                let n = img_simd
                    .iter()
                    .zip(&img_new)
                    .filter(|(a, b)| a != b)
                    .count();
                println!("{name} frame {k}: simd shading: {n} pixels differ");
            }
            same &= l_old == l_new && img_old.texels == img_new && img_simd == img_new;
            if l_old != l_new {
                let d = l_old
                    .f
                    .iter()
                    .zip(&l_new.f)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0f32, f32::max);
                println!("{name} frame {k}: lighting differs, max |d| {d:e}");
            }
            if img_old.texels != img_new {
                let n = img_old
                    .texels
                    .iter()
                    .zip(&img_new)
                    .filter(|(a, b)| a != b)
                    .count();
                println!("{name} frame {k}: {n} pixels differ");
            }
            if k == 0 {
                continue; // warm-up
            }
            let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
            for (i, v) in [ms(t0, t1), ms(t1, t2), ms(t2, t3)].into_iter().enumerate() {
                old_ms[i].push(v);
            }
            for (i, v) in [ms(t3, t4), ms(t4, t5), ms(t5, t6), ms(t6, t7)]
                .into_iter()
                .enumerate()
            {
                new_ms[i].push(v);
            }
        }
        let o: Vec<f64> = old_ms.into_iter().map(median).collect();
        let n: Vec<f64> = new_ms.into_iter().map(median).collect();
        println!(
            "{name}: vertex {:.2} -> {:.2} ms, raster {:.2} -> {:.2} ms, shade {:.2} -> {:.2} (scalar) / {:.2} ms (simd); identical: {same}",
            o[0], n[0], o[1], n[1], o[2], n[2], n[3]
        );
    }
}
