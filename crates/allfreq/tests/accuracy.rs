//! Accuracy against the path-traced reference of `prt shade-vertices --method
//! reference-shadowed` (slow: `PRT_SLOW_TESTS=1`): a white Lambertian elephant under the
//! Poly Haven "city" map (a sun and sharp shadows), all-frequency relighting against
//! shadowed SH-PRT at 4 and 6 bands. `PRT_ALLFREQ_CMP_{MESH,ENV,FRAC,SAMPLES}` change the
//! case for exploration (the bounds below hold for the default only).

mod common;

use common::{shared_data, shared_mesh};
use prt_allfreq::{CompareConfig, compare_lambert};

fn var(name: &str, default: &str) -> String {
    std::env::var(name).unwrap_or_else(|_| default.to_owned())
}

/// Measured on the default case (deterministic seeds; 346 vertices, reference 4,096
/// samples, SH bakes 1,024 rays): allfreq per-vertex relative RMS 2.28 % (norm 2.21 %),
/// SH-PRT 6 bands 11.0 % (5.0 %), 4 bands 16.4 % (7.3 %); the reference's own noise is
/// ≈ 0.3 % of its norm at 8,192 samples and ≈ 0.4 % at 4,096. Bound: 1.5× the measured
/// all-frequency error; the SH error may not fall below 0.75× its measured value (else the
/// comparison itself changed and the ratio below means something else).
const TOL_ALLFREQ_VERTEX: f64 = 0.035;
const MIN_SH6_VERTEX: f64 = 0.083;
/// The target: all-frequency error at most a third of 6-band SH-PRT's.
const TARGET_RATIO: f64 = 1.0 / 3.0;

#[test]
fn lambert_under_an_outdoor_map_against_the_path_tracer() {
    if std::env::var("PRT_SLOW_TESTS").as_deref() != Ok("1") {
        eprintln!("skipped: set PRT_SLOW_TESTS=1 for the path-traced comparison");
        return;
    }
    let data = shared_data();
    let mesh_name = var("PRT_ALLFREQ_CMP_MESH", "elephant.off");
    let env_names = var("PRT_ALLFREQ_CMP_ENV", "polyhaven-1024/city.exr");
    let fraction: u32 = var("PRT_ALLFREQ_CMP_FRAC", "8").parse().expect("fraction");
    let samples: u32 = var("PRT_ALLFREQ_CMP_SAMPLES", "4096")
        .parse()
        .expect("samples");
    let default_case = std::env::var_os("PRT_ALLFREQ_CMP_MESH").is_none()
        && std::env::var_os("PRT_ALLFREQ_CMP_ENV").is_none()
        && std::env::var_os("PRT_ALLFREQ_CMP_FRAC").is_none()
        && std::env::var_os("PRT_ALLFREQ_CMP_SAMPLES").is_none();
    let Some((mesh, accel)) = shared_mesh(&mesh_name) else {
        return;
    };
    for env_name in env_names.split(',') {
        let env_path = data.join("env").join(env_name);
        if !env_path.exists() {
            eprintln!("skipped: no {}", env_path.display());
            continue;
        }
        let map = prt_io::load_environment(&env_path, prt_io::Layout::Auto).expect("env");
        let config = CompareConfig {
            vertex_fraction: fraction,
            reference_samples: samples,
            sh_samples: 1024,
            estimate_noise: !default_case,
            ..CompareConfig::default()
        };
        let r = compare_lambert(&mesh, &accel, &map, &config, &|s| eprintln!("{s}"));
        eprintln!("{mesh_name} / {env_name}: {r:#?}");
        if default_case {
            let (af, sh4, sh6) = (&r.methods[0], &r.methods[1], &r.methods[2]);
            assert!(
                af.rel_rms_vertex < TOL_ALLFREQ_VERTEX,
                "allfreq per-vertex error {}",
                af.rel_rms_vertex
            );
            assert!(
                sh6.rel_rms_vertex > MIN_SH6_VERTEX,
                "SH-PRT 6 bands {}",
                sh6.rel_rms_vertex
            );
            assert!(sh4.rel_rms_vertex > sh6.rel_rms_vertex);
            assert!(
                af.rel_rms_vertex <= TARGET_RATIO * sh6.rel_rms_vertex,
                "allfreq {} > 1/3 of SH-PRT 6 bands {}",
                af.rel_rms_vertex,
                sh6.rel_rms_vertex
            );
            // Also on the norm of the whole error (dominated by the lit vertices).
            assert!(af.rel_rms < 0.6 * sh6.rel_rms);
        }
    }
}
