//! Times SHEXP frames on a mesh scene (the vertices are the receivers, a variational set of
//! spheres the blockers, turned about +Y every frame as `prt bench shexp --mesh` does) and
//! prints a checksum of the shaded frames, for profiling the kernel and checking that an
//! optimisation leaves the output bit for bit unchanged.
//!
//! `cargo run --release -p prt-shexp --example bunny_frame -- MESH [SPHERES] [FRAMES] [METHOD]`
//! (METHOD: `ol`, `hyb`, or `both`, the default). The fitted spheres are cached in
//! `$TMPDIR/prt-shexp-spheres-<SPHERES>-<mesh file name>.txt`.

use glam::Vec3;
use prt_geom::Sphere;
use prt_sh::{ExpMethod, Window, n_coeffs};
use prt_shexp::bench_scene::{RestSphere, posed_receivers, posed_spheres};
use prt_shexp::{FrameContext, ShLight, ShadeMethod, VisibilityMethod};
use std::time::Instant;

/// A receiver order: label, permutation, positions and normals in that order.
type Order = (String, Vec<u32>, Vec<Vec3>, Vec<Vec3>);

fn spheres_for(path: &std::path::Path, n: usize, mesh: &prt_scene::TriangleMesh) -> Vec<Sphere> {
    let name = path
        .file_name()
        .map_or("mesh".into(), |s| s.to_string_lossy().to_string());
    let cache = std::env::temp_dir().join(format!("prt-shexp-spheres-{n}-{name}.txt"));
    if let Ok(text) = std::fs::read_to_string(&cache) {
        let s: Vec<Sphere> = text
            .lines()
            .filter_map(|l| {
                let v: Vec<f32> = l
                    .split_whitespace()
                    .filter_map(|t| t.parse().ok())
                    .collect();
                (v.len() == 4).then(|| Sphere {
                    center: Vec3::new(v[0], v[1], v[2]),
                    radius: v[3],
                })
            })
            .collect();
        if !s.is_empty() {
            return s;
        }
    }
    let config = prt_sphereset::VariationalConfig {
        n_spheres: n,
        ..Default::default()
    };
    let set = prt_sphereset::fit_variational(mesh, &config, &|_, _| {}).expect("fit");
    let text: String = set
        .spheres
        .iter()
        .map(|s| {
            format!(
                "{:e} {:e} {:e} {:e}\n",
                s.center.x, s.center.y, s.center.z, s.radius
            )
        })
        .collect();
    std::fs::write(&cache, text).expect("cache");
    set.spheres
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = std::path::PathBuf::from(args.get(1).expect("mesh path"));
    let n_spheres: usize = args.get(2).map_or(63, |s| s.parse().expect("spheres"));
    let frames: usize = args.get(3).map_or(30, |s| s.parse().expect("frames"));
    let which = args.get(4).map_or("both".to_string(), |s| s.clone());
    let mesh = prt_io::load_mesh(&path).expect("mesh");
    let spheres = spheres_for(&path, n_spheres, &mesh);
    let rest: Vec<RestSphere> = spheres.iter().map(|s| (s.center, s.radius, 0.0)).collect();
    let positions = mesh.positions.clone();
    let normals: Vec<Vec3> = mesh
        .normals
        .iter()
        .map(|n| n.normalize_or(Vec3::Y))
        .collect();
    let ident: Vec<u32> = (0..positions.len() as u32).collect();
    let orders: Vec<(String, Vec<u32>)> = vec![
        ("file".into(), ident),
        (
            "ordered".into(),
            prt_shexp::receiver_order(&positions, &normals),
        ),
    ];
    let orders: Vec<Order> = orders
        .into_iter()
        .map(|(l, o)| {
            let op = o.iter().map(|&i| positions[i as usize]).collect();
            let on = o.iter().map(|&i| normals[i as usize]).collect();
            (l, o, op, on)
        })
        .collect();
    let bands = 4;
    let mut rgb = vec![[0.0f32; 3]; n_coeffs(bands)];
    rgb[0] = [3.5, 3.3, 3.0];
    rgb[1] = [1.5, 1.4, 1.2];
    let ctx = FrameContext::new(ShLight::from_rgb(&rgb).windowed(Window::shexp_default(bands)));
    let mut methods = Vec::new();
    if which == "ol" || which == "both" {
        methods.push(ExpMethod::Ol);
    }
    if which == "hyb" || which == "both" {
        methods.push(ExpMethod::Hyb { threshold: 0.25 });
    }
    println!(
        "{} receivers x {} spheres, ISA {}, {frames} frames",
        positions.len(),
        spheres.len(),
        ctx.isa.name()
    );
    let mut out = vec![[0.0f32; 3]; positions.len()];
    for exp in methods {
        let method = ShadeMethod::Visibility(VisibilityMethod::Shexp(exp));
        let mut times = vec![Vec::new(); orders.len()];
        let mut sums = vec![0u64; orders.len()];
        // The orders interleaved frame by frame, so that a change of load hits both alike.
        for frame in 0..=frames {
            for (o, (_, order, p0, n0)) in orders.iter().enumerate() {
                let t = Instant::now();
                let s = posed_spheres(&rest, true, frame);
                let (p, n) = posed_receivers(p0, n0, true, frame).expect("a turning mesh");
                prt_shexp::shade(&ctx, &method.into(), &p, &n, &s, None, &mut out);
                let dt = t.elapsed().as_secs_f64();
                if frame > 0 {
                    times[o].push(dt);
                }
                // Checksum in file order, independent of the receiver order.
                let mut h = vec![0u64; out.len()];
                for (k, c) in out.iter().enumerate() {
                    h[order[k] as usize] = c.iter().fold(0u64, |a, c| {
                        a.wrapping_mul(0x100000001b3)
                            .wrapping_add(c.to_bits() as u64)
                    });
                }
                for x in h {
                    sums[o] = sums[o].wrapping_mul(31).wrapping_add(x);
                }
            }
        }
        for (o, (label, _, _, _)) in orders.iter().enumerate() {
            let t = &mut times[o];
            t.sort_by(f64::total_cmp);
            let med = t[t.len() / 2];
            println!(
                "{:<12} {:<10} median {:.3} ms  {:.1} fps  checksum {:016x}",
                exp.label(),
                label,
                med * 1e3,
                1.0 / med,
                sums[o]
            );
        }
    }
}
