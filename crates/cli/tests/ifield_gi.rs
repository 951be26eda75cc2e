//! `prt ifield gi` and `prt ifield pathtrace` as a new user runs them: bake the Cornell box,
//! solve its GI per vertex, write the CSV and the comparison image; mismatched fields and
//! bad scenes are refused.

mod common;

use common::{prt, scratch, stderr, stdout};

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
    ok(
        &prt(
            &dir,
            &[
                "ifield",
                "bake",
                "--scene",
                "cornell:3",
                "--res",
                "16",
                "--out",
                "c.ifield",
            ],
        ),
        "bake",
    );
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
    let total = out
        .lines()
        .find(|l| l.starts_with("| total radiance"))
        .unwrap_or_else(|| panic!("no error table:\n{out}"));
    // The table's figures are finite percentages. Their size is not asserted: at this
    // tiny reference (32 samples) the total measured 45 % (37 % for the same estimator on
    // ray casting), and GI accuracy is not established yet (see the closing note).
    let rmse: f64 = total
        .split('|')
        .nth(3)
        .unwrap()
        .trim()
        .trim_end_matches(" %")
        .parse()
        .unwrap();
    assert!(rmse.is_finite() && rmse >= 0.0, "{total}");
}

#[test]
fn gi_refuses_a_field_of_another_scene_and_a_scene_without_light() {
    let dir = scratch("ifield_gi", "refuse");
    ok(
        &prt(
            &dir,
            &[
                "ifield", "bake", "--scene", "cornell", "--res", "8", "--out", "c.ifield",
            ],
        ),
        "bake",
    );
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
