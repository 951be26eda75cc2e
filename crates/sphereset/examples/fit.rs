//! Fits a sphere set with both methods and prints E and bake times:
//! `cargo run --release -p prt-sphereset --example fit -- MESH N [ITERATIONS]`.
//! (`prt bake spheres` is the user-facing command; this example needs only this crate.)

use std::time::Instant;

use prt_sphereset::{
    EvalConfig, OctreeConfig, VariationalConfig, evaluate, fit_octree, fit_variational,
};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let [_, mesh, n, rest @ ..] = args.as_slice() else {
        eprintln!("usage: fit MESH N [ITERATIONS]");
        std::process::exit(2);
    };
    let mesh = prt_io::load_mesh(mesh).expect("mesh loads");
    let n: usize = n.parse().expect("N is a count");
    let iterations = rest
        .first()
        .map_or(30, |s| s.parse().expect("ITERATIONS is a count"));
    let t = Instant::now();
    let var = fit_variational(
        &mesh,
        &VariationalConfig {
            n_spheres: n,
            iterations,
            ..Default::default()
        },
        &|_, _| {},
    )
    .expect("fit");
    let t_var = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let oct = fit_octree(
        &mesh,
        &OctreeConfig {
            n_spheres: n,
            ..Default::default()
        },
    )
    .expect("fit");
    let t_oct = t.elapsed().as_secs_f64();
    for (name, set, secs) in [("variational", &var, t_var), ("octree", &oct, t_oct)] {
        let q = evaluate(&mesh, set, &EvalConfig::default());
        println!(
            "{name}: {} spheres, E = {:.4}, summed {:.4}, coverage {}/{}, bake {secs:.2} s",
            set.len(),
            q.error_union,
            q.error_summed,
            q.surface_coverage,
            q.interior_coverage
        );
    }
}
