//! Relighting cost per frame: `shade_vertices` (and with SH light rotation) over 37,706
//! vertices, the size of `bunny00.off`, at 4 and 6 bands.

use criterion::{Criterion, criterion_group, criterion_main};
use glam::{Mat3, Vec3};
use prt_transfer::{TransferBake, TransferKind, shade_vertices, shade_vertices_rotated};

fn bench(c: &mut Criterion) {
    let n_vertices = 37_706;
    for n_bands in [4usize, 6] {
        let nc = n_bands * n_bands;
        let mut rng = prt_geom::Rng::new(1);
        let bake = TransferBake {
            n_bands,
            kind: TransferKind::Shadowed,
            albedo: 0.7,
            vectors: (0..n_vertices * nc)
                .map(|_| rng.uniform_f32() - 0.5)
                .collect(),
            first_vertex: 0,
        };
        let light = prt_sh::ShLight::from_rgb(
            &(0..nc)
                .map(|_| [rng.uniform_f32(), rng.uniform_f32(), rng.uniform_f32()])
                .collect::<Vec<_>>(),
        );
        let rot = Mat3::from_axis_angle(Vec3::Y, 0.7);
        c.bench_function(&format!("shade_vertices/{n_bands}_bands/37706v"), |b| {
            b.iter(|| shade_vertices(&bake, &light))
        });
        c.bench_function(
            &format!("shade_vertices_rotated/{n_bands}_bands/37706v"),
            |b| b.iter(|| shade_vertices_rotated(&bake, &light, rot)),
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
