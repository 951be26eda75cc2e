//! Helpers shared by the subcommands: loading inputs with their warnings on stderr, the
//! one progress bar, and checks of flag values with messages that name the flag.
//!
//! Every command loads meshes with [`load_mesh`] and environment maps with
//! [`load_environment`] (then [`project_sh`]), so that the same warnings (degenerate
//! triangles, ignored polylines, clamped pixels) and the same refusals (extents too large
//! for ray casting, maps whose integrals overflow) hold everywhere.

use std::fmt::Display;
use std::ops::RangeInclusive;
use std::path::Path;
use std::str::FromStr;

use anyhow::bail;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use prt_scene::{EnvironmentMap, TriangleMesh};

/// Loads a mesh (any format of `prt_io::load_mesh`), printing on stderr how many
/// degenerate triangles it has and how many polylines were ignored. The errors of the
/// loader (which name the file) are returned as they are: extents beyond
/// `prt_geom::MAX_ABS_COORDINATE`, all-degenerate meshes, no faces.
pub fn load_mesh(path: &Path) -> anyhow::Result<TriangleMesh> {
    let (mesh, report) = prt_io::load_mesh_with_report(path, &prt_io::MeshLoadOptions::default())?;
    if report.degenerate_triangles > 0 {
        eprintln!(
            "warning: {}: {} of {} triangles have zero area (kept; they receive and block no light)",
            path.display(),
            report.degenerate_triangles,
            mesh.n_triangles()
        );
    }
    if report.ignored_lines > 0 {
        eprintln!(
            "warning: {}: ignored {} polyline element(s) (`l` lines are not surfaces)",
            path.display(),
            report.ignored_lines
        );
    }
    Ok(mesh)
}

/// Loads an environment map in `layout`, prints on stderr how many channel values were
/// clamped to zero (negative, NaN, infinite), and refuses a map whose values are so large
/// that sums over it (its SH projection, the importance-sampling tables) overflow `f32`
/// (an OpenEXR with 3·10³⁸ pixels, a Radiance HDR with exponent 255).
pub fn load_environment(path: &Path, layout: prt_io::Layout) -> anyhow::Result<EnvironmentMap> {
    let options = prt_io::EnvLoadOptions {
        layout,
        ..prt_io::EnvLoadOptions::default()
    };
    let (map, report) = prt_io::load_environment_with(path, &options)?;
    let c = report.clamped;
    if c.n_negative + c.n_non_finite > 0 {
        eprintln!(
            "warning: {}: set {} negative (down to {}) and {} NaN or infinite channel values to 0, of {}",
            path.display(),
            c.n_negative,
            c.most_negative,
            c.n_non_finite,
            3 * u64::from(report.source_width) * u64::from(report.source_height)
        );
    }
    check_environment(&map, path)?;
    Ok(map)
}

/// Refuses a map with a non-finite channel value or whose channel sum overflows `f32`
/// (the projection and the sampling tables sum it in `f32`), or that is black everywhere.
pub fn check_environment(map: &EnvironmentMap, path: &Path) -> anyhow::Result<()> {
    let mut sum = [0.0f64; 3];
    for t in &map.texels {
        for (s, &c) in sum.iter_mut().zip(t) {
            if !c.is_finite() {
                bail!("{}: the map has a non-finite value {c}", path.display());
            }
            *s += f64::from(c);
        }
    }
    let max = sum.iter().copied().fold(0.0, f64::max);
    if max * 4.0 * std::f64::consts::PI > f64::from(f32::MAX) {
        bail!(
            "{}: pixel values sum to {max:e}, beyond single precision (about 3.4e38): the \
             SH projection and the path tracer's sampling would be infinite; scale the map down",
            path.display()
        );
    }
    if max == 0.0 {
        bail!(
            "{}: the map is black everywhere (after clamping negative and non-finite values): nothing lights the scene",
            path.display()
        );
    }
    Ok(())
}

/// The SH projection of `map` with `n_bands` bands (`prt_envmap::project_sh`, unwindowed),
/// refused with an error naming `path` when a coefficient is not finite.
pub fn project_sh(
    map: &EnvironmentMap,
    n_bands: usize,
    path: &Path,
) -> anyhow::Result<prt_sh::ShLight> {
    let light = prt_envmap::project_sh(map, n_bands);
    if !light.is_finite() {
        bail!(
            "{}: the SH projection of the map is not finite; its values are too large",
            path.display()
        );
    }
    Ok(light)
}

/// The progress bar of every command: `label [=====>   ] pos/len (elapsed, eta)` on
/// stderr, hidden when stderr is not a terminal.
pub fn progress_bar(label: &str, total: u64) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} ({elapsed}, eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(label.to_string());
    bar
}

/// The median of timings (the upper of the two middle values of an even count), or 0 for
/// none (a stage that never ran). Every bench table reports medians through this.
pub fn median(mut v: Vec<f64>) -> f64 {
    sort_median(&mut v)
}

/// Medians of timings that are also needed sorted (best sample, spread): sorts `v` in
/// place and returns its median as [`median`] does.
pub fn sort_median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `value` if it is finite, else an error naming `flag`.
pub fn check_finite(flag: &str, value: f32) -> anyhow::Result<f32> {
    if value.is_finite() {
        Ok(value)
    } else {
        bail!("{flag} must be a finite number, got {value}")
    }
}

/// `value` if it lies in `range`, else an error naming `flag` and the range (NaN is never
/// in range).
pub fn check_range<T: PartialOrd + Display>(
    flag: &str,
    value: T,
    range: RangeInclusive<T>,
) -> anyhow::Result<T> {
    if range.contains(&value) {
        Ok(value)
    } else {
        bail!(
            "{flag} must be in {}..={}, got {value}",
            range.start(),
            range.end()
        )
    }
}

/// The product `a · b` of two size flags, or an error naming them when it exceeds `max`
/// (or overflows): bounds a work size before anything is allocated from it.
pub fn check_product(what: &str, a: u64, b: u64, max: u64) -> anyhow::Result<u64> {
    match a.checked_mul(b) {
        Some(n) if n <= max => Ok(n),
        _ => bail!("{what}: {a} × {b} is more than the limit {max}"),
    }
}

/// A clap value parser for a number in `lo..=hi`: one message for both a malformed value
/// and one out of range (`expected a number in 1..=65536`). Use with
/// `#[arg(value_parser = common::in_range(1u32, 65536))]`.
pub fn in_range<T>(
    lo: T,
    hi: T,
) -> impl Fn(&str) -> Result<T, String> + Clone + Send + Sync + 'static
where
    T: FromStr + PartialOrd + Display + Copy + Send + Sync + 'static,
{
    move |s: &str| match s.trim().parse::<T>() {
        Ok(v) if v >= lo && v <= hi => Ok(v),
        _ => Err(format!("expected a number in {lo}..={hi}")),
    }
}

/// A clap value parser for a finite float (NaN and ±∞ refused).
pub fn finite(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err("expected a finite number".to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_range_has_one_message_for_malformed_and_out_of_range_values() {
        let p = in_range(1u32, 10);
        assert_eq!(p("5"), Ok(5));
        assert_eq!(p("-5"), p("0"));
        assert_eq!(p("11"), p("x"));
        assert_eq!(p("0").unwrap_err(), "expected a number in 1..=10");
        let f = in_range(0.0f32, 1.0);
        assert!(f("NaN").is_err());
        assert!(f("-1").is_err());
        assert_eq!(f("0.5"), Ok(0.5));
    }

    #[test]
    fn flag_checks_name_the_flag() {
        assert!(
            check_finite("--x", f32::NAN)
                .unwrap_err()
                .to_string()
                .contains("--x")
        );
        assert!(check_range("--y", f32::NAN, 0.0..=1.0).is_err());
        assert!(
            check_range("--y", 2, 0..=1)
                .unwrap_err()
                .to_string()
                .contains("--y")
        );
        assert!(check_product("--a × --b", u64::MAX, 2, u64::MAX).is_err());
        assert_eq!(check_product("p", 3, 4, 12).unwrap(), 12);
    }

    #[test]
    fn huge_maps_are_refused_and_ordinary_ones_accepted() {
        let map = |v: f32| EnvironmentMap {
            width: 4,
            height: 2,
            texels: vec![[v; 3]; 8],
        };
        let p = Path::new("m.exr");
        assert!(check_environment(&map(1.0), p).is_ok());
        let e = check_environment(&map(3e38), p).unwrap_err().to_string();
        assert!(e.contains("m.exr") && e.contains("single precision"), "{e}");
        assert!(check_environment(&map(0.0), p).is_err());
    }
}
