//! Throughput of shadow (occlusion) and closest-hit rays over the hemispheres of surface
//! points of `assets/meshes/elephant.off`, per compiled backend.
//! `cargo bench -p prt-accel [--features embree]`; `prt bench rays` covers big meshes.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use prt_accel::{Bvh, Geometry, workload};

#[path = "../tests/common/mod.rs"]
mod common;

fn rays(c: &mut Criterion) {
    let m = common::asset_mesh("elephant.off");
    let g = Geometry {
        positions: &m.positions,
        triangles: &m.triangles,
        spheres: &[],
    };
    let cfg = workload::SurfaceRays {
        n_points: 512,
        rays_per_point: 64,
        ..Default::default()
    };
    let rays = workload::surface_hemisphere_rays(&m.positions, &m.triangles, &cfg);
    let mut group = c.benchmark_group("elephant_hemisphere_rays");
    group.throughput(Throughput::Elements(rays.len() as u64));
    for backend in common::backends() {
        let scene = Bvh::build(&g, backend).unwrap();
        let mut occ = vec![false; rays.len()];
        group.bench_function(format!("{backend}/occluded_batch"), |b| {
            b.iter(|| scene.occluded_batch(&rays, f32::INFINITY, &mut occ))
        });
        let mut hits = vec![None; rays.len()];
        group.bench_function(format!("{backend}/intersect_batch"), |b| {
            b.iter(|| scene.intersect_batch(&rays, &mut hits))
        });
    }
    group.finish();
}

criterion_group!(benches, rays);
criterion_main!(benches);
