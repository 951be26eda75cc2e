//! Benchmarks of the SH kernels and of SHEXP's per-receiver work.
//!
//! `cargo bench -p prt-sh`. Groups: basis evaluation, rotation, product, square,
//! exponentiation (OL, HYB, PS*), and the per-receiver comparison the SHEXP paper
//! makes: 63 blockers accumulated in log space plus one exponentiation, against 63
//! sequential SH products (the shadow-fields baseline), at 4 and 6 bands.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use prt_sh::{
    ExpMethod, ShRotation, Shexp, eval_basis, exp_hyb, exp_ol, exp_ps_star,
    experiment::{SplitMix64, accumulate_log, random_blockers, sequential_products},
    n_coeffs, rotate_zonal,
};
use std::hint::black_box;

const BANDS: [usize; 2] = [4, 6];
/// The dissertation's bunny uses 63 spheres.
const N_BLOCKERS: usize = 63;

fn random_vec(rng: &mut SplitMix64, n: usize, scale: f32) -> Vec<f32> {
    (0..n)
        .map(|_| scale * (rng.uniform() as f32 - 0.5))
        .collect()
}

fn kernels(c: &mut Criterion) {
    let mut rng = SplitMix64(1);
    for n in BANDS {
        let nc = n_coeffs(n);
        let shexp = Shexp::new(n);
        let f = random_vec(&mut rng, nc, 1.0);
        let g = random_vec(&mut rng, nc, 1.0);
        let mut out = vec![0.0f32; nc];
        let mut group = c.benchmark_group(format!("kernels_n{n}"));
        group.bench_function("eval_basis", |b| {
            b.iter(|| eval_basis(n, black_box([0.48, 0.6, 0.64]), &mut out))
        });
        let rot = ShRotation::from_matrix(n, [[0.0, -1.0, 0.0], [0.6, 0.0, -0.8], [0.8, 0.0, 0.6]]);
        group.bench_function("rotate", |b| b.iter(|| rot.apply(black_box(&f), &mut out)));
        let zh = vec![0.5f32; n];
        group.bench_function("rotate_zonal", |b| {
            b.iter(|| rotate_zonal(black_box(&zh), black_box([0.48, 0.6, 0.64]), &mut out))
        });
        group.bench_function("product", |b| {
            b.iter(|| shexp.tensor.product(black_box(&f), black_box(&g), &mut out))
        });
        group.bench_function("square", |b| {
            b.iter(|| shexp.tensor.square(black_box(&f), &mut out))
        });
        // A realistic exponent: the log sum of 20 blockers.
        let blockers = random_blockers(&mut rng, 20, (3.0, 30.0));
        let mut log_sum = vec![0.0f32; nc];
        accumulate_log(&shexp, &blockers, &mut log_sum);
        group.bench_function("exp_ol", |b| {
            b.iter(|| exp_ol(&shexp.ol_table, black_box(&log_sum), &mut out))
        });
        group.bench_function("exp_hyb_T0.25", |b| {
            b.iter(|| {
                exp_hyb(
                    &shexp.ol_table,
                    &shexp.tensor,
                    black_box(&log_sum),
                    0.25,
                    &mut out,
                )
            })
        });
        group.bench_function("exp_ps_star_4_2", |b| {
            b.iter(|| exp_ps_star(&shexp.tensor, black_box(&log_sum), 4, 2, &mut out))
        });
        group.finish();
    }
}

fn per_receiver(c: &mut Criterion) {
    let mut rng = SplitMix64(2);
    for n in BANDS {
        let nc = n_coeffs(n);
        let shexp = Shexp::new(n);
        let blockers = random_blockers(&mut rng, N_BLOCKERS, (3.0, 20.0));
        let mut f = vec![0.0f32; nc];
        let mut g = vec![0.0f32; nc];
        let mut group = c.benchmark_group(format!("receiver_{N_BLOCKERS}_blockers_n{n}"));
        group.bench_function("sequential_products", |b| {
            b.iter(|| sequential_products(&shexp, black_box(&blockers), &mut g))
        });
        group.bench_function("log_accumulate_only", |b| {
            b.iter(|| accumulate_log(&shexp, black_box(&blockers), &mut f))
        });
        for method in [
            ExpMethod::Ol,
            ExpMethod::Hyb { threshold: 0.25 },
            ExpMethod::PsStar {
                terms: 4,
                squarings: 2,
            },
        ] {
            group.bench_function(
                BenchmarkId::new("log_accumulate_plus", method.label()),
                |b| {
                    b.iter(|| {
                        accumulate_log(&shexp, black_box(&blockers), &mut f);
                        shexp.exp(method, &f, &mut g);
                    })
                },
            );
        }
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(1));
    targets = kernels, per_receiver
}
criterion_main!(benches);
