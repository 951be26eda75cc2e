//! `prt ifield gi` and `prt ifield pathtrace` as a new user runs them: bake the Cornell box,
//! solve its GI per vertex, write the CSV and the comparison image; mismatched fields and
//! bad scenes are refused.

mod common;

use common::{bake_ifield, prt, scratch, stderr, stdout};

fn ok(o: &std::process::Output, what: &str) {
    assert!(
        o.status.success(),
        "{what} failed:\n{}\n{}",
        stdout(o),
        stderr(o)
    );
}

#[test]
fn gi_on_the_cornell_box_writes_vertices_and_the_comparison_image() {
    let dir = scratch("ifield_gi", "cornell");
    bake_ifield(&dir, "cornell:3", 16);
    let o = prt(
        &dir,
        &[
            "ifield",
            "gi",
            "--scene",
            "cornell:3",
            "--field",
            "c.ifield",
            "--out",
            "v.csv",
            "--photons",
            "2000",
            "--image",
            "gi.png",
            "--size",
            "32",
            "--reference-spp",
            "4",
            "--reference-samples",
            "32",
        ],
    );
    ok(&o, "gi");
    let csv = std::fs::read_to_string(dir.join("v.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("index,r,g,b"));
    // cornell:3: 5 walls and 12 box faces of 16 vertices each, and the light's 4.
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 17 * 16 + 4);
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r[0] as usize, i);
        assert!(r[1..].iter().all(|&c| c.is_finite() && c >= 0.0), "{r:?}");
    }
    // The light's vertices (last) carry its radiance.
    assert!(rows.last().unwrap()[1] >= 18.387);
    let png = std::fs::read(dir.join("gi.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let out = stdout(&o);
    let row = |term: &str| error_row(&out, term);
    let (direct, total) = (row("direct"), row("total radiance"));
    // Measured (cornell:3, res 16, 2,000 photons, 32 reference samples): direct 14.51 % for
    // both the field and the same estimator on ray casting (mean ratio 1.0180 for both), the
    // reference's own noise 13.73 %; total 38.23 % vs 38.19 % on ray casting. The field's
    // shadow rays answer as ray casting does, so its direct term must not add error
    // (TOL_DIRECT_POINTS), the direct error is the tiny reference's noise (at most 1.5× it),
    // and the total differs from ray casting only by the photon paths the field changes.
    const TOL_DIRECT_POINTS: f64 = 0.05;
    const TOL_DIRECT_VS_NOISE: f64 = 1.5;
    const TOL_TOTAL_POINTS: f64 = 1.0;
    assert!(
        (direct[1] - direct[3]).abs() <= TOL_DIRECT_POINTS && (direct[0] - direct[2]).abs() <= 1e-3,
        "direct: field {direct:?}"
    );
    assert!(
        direct[1] <= TOL_DIRECT_VS_NOISE * direct[4],
        "direct {direct:?}"
    );
    assert!(total[1] <= total[3] + TOL_TOTAL_POINTS, "total {total:?}");
}

/// The error table's row `term` of `prt ifield gi --reference-samples` output: i-field
/// ratio, i-field rel. RMSE, ray-cast ratio, ray-cast rel. RMSE, reference noise (percent
/// signs dropped, "–" as NaN).
fn error_row(out: &str, term: &str) -> Vec<f64> {
    let l = out
        .lines()
        .find(|l| l.starts_with(&format!("| {term} |")))
        .unwrap_or_else(|| panic!("no `{term}` row in the error table:\n{out}"));
    l.split('|')
        .skip(2)
        .filter(|c| !c.trim().is_empty())
        .map(|c| c.trim().trim_end_matches(" %").parse().unwrap_or(f64::NAN))
        .collect()
}

#[test]
fn gi_on_the_cornell_box_agrees_with_the_path_traced_reference() {
    let dir = scratch("ifield_gi", "accuracy");
    bake_ifield(&dir, "cornell:4", 24);
    let o = prt(
        &dir,
        &[
            "ifield",
            "gi",
            "--scene",
            "cornell:4",
            "--field",
            "c.ifield",
            "--out",
            "v.csv",
            "--photons",
            "50000",
            "--reference-samples",
            "2048",
        ],
    );
    ok(&o, "gi");
    let out = stdout(&o);
    let (direct, indirect, total) = (
        error_row(&out, "direct"),
        error_row(&out, "indirect"),
        error_row(&out, "total radiance"),
    );
    // Relative RMSE per vertex against the independent path tracer (prt-render's area-light
    // estimator, 2,048 samples per vertex, its own noise 1.1-1.4 % direct and 3.1-3.4 %
    // indirect). Measured at seeds 1-4 (release build, the CLI's defaults: 16 light samples,
    // 64 final-gather rays reading a photon map of 4 texels per edge): direct 1.77-2.27 %,
    // indirect 8.9-10.1 % (mean ratio 0.987-0.999), total 4.00-4.28 %. Gathering from the
    // vertex deposits instead gave 10.2-11.0 % and 4.56-4.76 %; without the final gather and
    // the boundary nudge the indirect term was 55.8 % off (mean ratio 1.245), the direct 8.8 %.
    const TOL_DIRECT: f64 = 3.0;
    const TOL_INDIRECT: f64 = 13.0;
    const TOL_TOTAL: f64 = 5.5;
    const TOL_INDIRECT_MEAN: f64 = 0.05;
    assert!(direct[1] <= TOL_DIRECT, "direct {direct:?}");
    assert!(indirect[1] <= TOL_INDIRECT, "indirect {indirect:?}");
    assert!(
        (indirect[0] - 1.0).abs() <= TOL_INDIRECT_MEAN,
        "indirect {indirect:?}"
    );
    assert!(total[1] <= TOL_TOTAL, "total {total:?}");
}

/// Row `term` of the lightmap's error table (ratio, rel. RMSE; percent signs dropped).
fn lightmap_row(out: &str, term: &str) -> Vec<f64> {
    let at = out
        .find("lightmap error vs the path-traced reference")
        .unwrap_or_else(|| panic!("no lightmap error table:\n{out}"));
    error_row(&out[at..], term)
}

/// The value after `key` up to the next " %" in `out`.
fn percent_after(out: &str, key: &str) -> f64 {
    let at = out
        .find(key)
        .unwrap_or_else(|| panic!("no `{key}` in:\n{out}"))
        + key.len();
    let rest = &out[at..];
    rest[..rest.find(" %").unwrap()].trim().parse().unwrap()
}

#[test]
fn gi_on_a_lightmap_shows_what_the_vertices_of_a_coarse_box_cannot() {
    let dir = scratch("ifield_gi", "lightmap");
    bake_ifield(&dir, "cornell", 16);
    let o = prt(
        &dir,
        &[
            "ifield",
            "gi",
            "--scene",
            "cornell",
            "--field",
            "c.ifield",
            "--out",
            "v.csv",
            "--photons",
            "50000",
            "--lightmap-res",
            "8",
            "--lightmap",
            "lm.png",
            "--image",
            "gi.png",
            "--size",
            "64",
            "--reference-spp",
            "256",
            "--reference-samples",
            "1024",
        ],
    );
    ok(&o, "gi");
    let out = stdout(&o);
    // Mitsuba's box has two triangles per wall (72 vertices): 36 charts of 45 texels, laid
    // out 6 × 6 in cells of 9 × 9 pixels.
    assert!(out.contains("1620 texels on 36 triangles"), "{out}");
    let atlas = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(dir.join("lm.png")).unwrap(),
    ))
    .read_info()
    .unwrap();
    assert_eq!((atlas.info().width, atlas.info().height), (54, 54));
    // Against the path tracer at 1,020 texels (1,024 samples each; its noise about 1.1 %
    // direct, 5-6 % indirect). Measured at seeds 1-4: direct 2.01-2.61 %, indirect
    // 8.8-9.3 %, total 3.99-4.26 % (mean ratio 0.988-0.996); with the photons deposited
    // into the vertices instead of the texels the indirect term was 12.8-13.2 %, and the
    // same estimator per vertex on this coarse mesh is 21.4-25.0 % (total 7.8-8.6 %).
    let (direct, indirect, total) = (
        lightmap_row(&out, "direct"),
        lightmap_row(&out, "indirect"),
        lightmap_row(&out, "total radiance"),
    );
    assert!(direct[1] <= 3.5, "direct {direct:?}");
    assert!(indirect[1] <= 12.0, "indirect {indirect:?}");
    assert!(
        total[1] <= 6.0 && (total[0] - 1.0).abs() <= 0.03,
        "total {total:?}"
    );
    // In the image, against a 256-spp path-traced image (its own noise most of what is
    // left): the lightmap 9.5-10.6 %, Gouraud-shaded vertices 31.8-32.6 % (they cannot show
    // the boxes' shadows on a floor of two triangles).
    let lightmap_image = percent_after(&out, "mean |difference| / mean reference =");
    let vertex_image = percent_after(&out, "against the same reference:");
    assert!(lightmap_image <= 14.0, "{out}");
    assert!(lightmap_image <= 0.5 * vertex_image, "{out}");
}

#[test]
fn gi_refuses_a_lightmap_without_a_resolution() {
    let dir = scratch("ifield_gi", "lightmap_refuse");
    bake_ifield(&dir, "cornell", 8);
    let gi = |extra: &[&str]| {
        let mut args = vec![
            "ifield", "gi", "--scene", "cornell", "--field", "c.ifield", "--out", "v.csv",
        ];
        args.extend_from_slice(extra);
        prt(&dir, &args)
    };
    let o = gi(&["--lightmap", "lm.png"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--lightmap-res"), "{}", stderr(&o));
    assert!(!dir.join("v.csv").exists() && !dir.join("lm.png").exists());
    // A format it cannot write is refused before any work, not after the CSV.
    let o = gi(&["--lightmap-res", "2", "--lightmap", "lm.jpg"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("lm.jpg"), "{}", stderr(&o));
    assert!(!dir.join("v.csv").exists() && !dir.join("lm.jpg").exists());
}

#[test]
fn gi_refuses_a_field_of_another_scene_and_a_scene_without_light() {
    let dir = scratch("ifield_gi", "refuse");
    bake_ifield(&dir, "cornell", 8);
    let o = prt(
        &dir,
        &[
            "ifield",
            "gi",
            "--scene",
            "cornell:2",
            "--field",
            "c.ifield",
            "--out",
            "v.csv",
        ],
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("c.ifield"), "{}", stderr(&o));
    assert!(!dir.join("v.csv").exists());
    let o = prt(
        &dir,
        &[
            "ifield",
            "pathtrace",
            "--scene",
            "cornell:0",
            "--out",
            "x.exr",
        ],
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("subdivision"), "{}", stderr(&o));
}

#[test]
fn pathtrace_renders_the_cornell_box() {
    let dir = scratch("ifield_gi", "pathtrace");
    let o = prt(
        &dir,
        &[
            "ifield",
            "pathtrace",
            "--scene",
            "cornell",
            "--width",
            "8",
            "--height",
            "8",
            "--spp",
            "8",
            "--out",
            "c.exr",
        ],
    );
    ok(&o, "pathtrace");
    assert!(dir.join("c.exr").exists());
    assert!(stdout(&o).contains("mean"));
}
