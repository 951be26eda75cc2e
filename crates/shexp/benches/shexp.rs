//! Criterion benchmarks of the SHEXP runtime: the 8-receiver SIMD block kernel and a
//! whole frame of 4,096 receivers, against the per-blocker product baseline on the same
//! scene. `cargo bench -p prt-shexp`; `prt bench shexp` runs the 40k-receiver scene.

use criterion::{Criterion, criterion_group, criterion_main};
use glam::Vec3;
use prt_geom::{Rng, Sphere};
use prt_sh::{ExpMethod, Window, n_coeffs};
use prt_shexp::{
    FrameContext, ShLight, ShadeMethod, VisibilityMethod, frame::accumulate_log_block,
};
use std::hint::black_box;

fn scene(n_receivers: usize, n_spheres: usize) -> (Vec<Vec3>, Vec<Vec3>, Vec<Sphere>) {
    let side = (n_receivers as f64).sqrt() as usize;
    let positions = (0..side * side)
        .map(|i| {
            Vec3::new(
                (i % side) as f32 / side as f32 * 4.0 - 2.0,
                0.0,
                (i / side) as f32 / side as f32 * 4.0 - 2.0,
            )
        })
        .collect::<Vec<_>>();
    let normals = vec![Vec3::Y; positions.len()];
    let mut rng = Rng::new(1);
    let spheres = (0..n_spheres)
        .map(|_| Sphere {
            center: Vec3::new(
                rng.uniform_f32() * 4.0 - 2.0,
                0.1 + rng.uniform_f32() * 0.8,
                rng.uniform_f32() * 4.0 - 2.0,
            ),
            radius: 0.05 + 0.15 * rng.uniform_f32(),
        })
        .collect();
    (positions, normals, spheres)
}

fn benches(c: &mut Criterion) {
    for n_bands in [4usize, 6] {
        let mut rgb = vec![[0.0f32; 3]; n_coeffs(n_bands)];
        rgb[0] = [3.5, 3.3, 3.0];
        rgb[1] = [1.5, 1.4, 1.2];
        let ctx =
            FrameContext::new(ShLight::from_rgb(&rgb).windowed(Window::shexp_default(n_bands)));
        let (p, n, s) = scene(4096, 100);
        let mut group = c.benchmark_group(format!("shexp_n{n_bands}_100_spheres"));
        let mut f = vec![0.0f32; 8 * n_coeffs(n_bands)];
        group.bench_function("block_of_8_receivers", |b| {
            b.iter(|| accumulate_log_block(&ctx.shexp, black_box(&p[..8]), &n[..8], &s, &mut f))
        });
        let mut out = vec![[0.0f32; 3]; p.len()];
        for method in [
            ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::Ol)),
            ShadeMethod::Visibility(VisibilityMethod::Shexp(ExpMethod::Hyb { threshold: 0.25 })),
            ShadeMethod::Visibility(VisibilityMethod::Products),
        ] {
            group.bench_function(format!("frame_4096_receivers/{}", method.label()), |b| {
                b.iter(|| {
                    prt_shexp::shade(&ctx, &method.into(), black_box(&p), &n, &s, None, &mut out)
                })
            });
        }
        group.finish();
    }
}

criterion_group! {
    name = shexp_benches;
    config = Criterion::default().sample_size(20).warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(2));
    targets = benches
}
criterion_main!(shexp_benches);
