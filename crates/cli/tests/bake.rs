//! The `prt` binary's bakes, merges and archive readers, run as separate processes: shards at
//! different thread counts merge into the single-process bytes; refusals exit non-zero with a
//! message naming the cause and leave no output file.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::{asset, read_csv};

const PRT: &str = env!("CARGO_BIN_EXE_prt");

fn bunny() -> PathBuf {
    asset("meshes/bunny_1839v.obj")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("prt-cli-bake-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str], threads: usize) -> Output {
    Command::new(PRT)
        .args(args)
        .env("RAYON_NUM_THREADS", threads.to_string())
        .output()
        .expect("run prt")
}

fn ok(args: &[&str], threads: usize) -> String {
    let o = run(args, threads);
    assert!(
        o.status.success(),
        "prt {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Runs a command that must fail; returns its stderr.
fn refused(args: &[&str]) -> String {
    let o = run(args, 1);
    assert!(!o.status.success(), "prt {args:?} succeeded");
    assert!(o.stdout.is_empty() || !o.status.success());
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `prt bake WHAT` of the bunny with `extra` flags into `out`.
fn bake(what: &str, out: &Path, extra: &[&str], threads: usize) {
    let mesh = bunny();
    let mut args = vec!["bake", what, "--mesh", s(&mesh), "--out", s(out)];
    args.extend_from_slice(extra);
    ok(&args, threads);
}

#[test]
fn transfer_shards_at_different_thread_counts_merge_to_the_single_bake_bytes() {
    let d = scratch("transfer-shards");
    let flags = ["--bands", "3", "--samples", "16", "--seed", "5"];
    let single = d.join("single.prt");
    bake("transfer", &single, &flags, 2);
    let mut shards = Vec::new();
    for i in 0..3 {
        let p = d.join(format!("s{i}.prt"));
        let shard = format!("{i}/3");
        let mut f = flags.to_vec();
        f.extend(["--shard", &shard]);
        bake("transfer", &p, &f, 1 + i % 2);
        shards.push(p);
    }
    let merged = d.join("merged.prt");
    // Any order of the shards on the command line.
    let out = ok(
        &[
            "merge",
            s(&shards[2]),
            s(&shards[0]),
            s(&shards[1]),
            "--out",
            s(&merged),
        ],
        1,
    );
    assert!(out.contains("merged 3 shards"), "{out}");
    assert_eq!(
        std::fs::read(&single).unwrap(),
        std::fs::read(&merged).unwrap()
    );
    // A shard differs from the whole bake, and inspect says which part it holds.
    let info = ok(&["inspect", s(&shards[1])], 1);
    assert!(info.contains("kind: transfer"), "{info}");
    assert!(info.contains("(shard 1/3)"), "{info}");
    assert!(info.contains("items: 613..1226 of 1839"), "{info}");
    assert!(info.contains("checksum: ok"), "{info}");
    assert!(info.contains("tensor vectors: f32 [613, 9]"), "{info}");
}

#[test]
fn selfvis_shards_merge_to_the_single_bake_bytes() {
    let d = scratch("selfvis-shards");
    let flags = ["--bands", "3", "--samples", "16"];
    let single = d.join("single.prt");
    bake("selfvis", &single, &flags, 1);
    let mut shards = Vec::new();
    for i in 0..2 {
        let p = d.join(format!("s{i}.prt"));
        let shard = format!("{i}/2");
        let mut f = flags.to_vec();
        f.extend(["--shard", &shard]);
        bake("selfvis", &p, &f, 2 - i);
        shards.push(s(&p).to_owned());
    }
    let merged = d.join("merged.prt");
    ok(&["merge", &shards[0], &shards[1], "--out", s(&merged)], 1);
    assert_eq!(
        std::fs::read(&single).unwrap(),
        std::fs::read(&merged).unwrap()
    );
    assert!(ok(&["inspect", s(&merged)], 1).contains("kind: selfvis"));
}

#[test]
fn merge_refuses_missing_duplicate_and_mismatched_shards() {
    let d = scratch("merge-refusals");
    let shard = |i: u32, n: u32, seed: &str| {
        let p = d.join(format!("s{i}of{n}seed{seed}.prt"));
        let sh = format!("{i}/{n}");
        bake(
            "transfer",
            &p,
            &[
                "--bands",
                "2",
                "--samples",
                "4",
                "--seed",
                seed,
                "--shard",
                &sh,
            ],
            1,
        );
        p
    };
    let (a, b, c) = (shard(0, 3, "0"), shard(1, 3, "0"), shard(2, 3, "0"));
    let other_seed = shard(2, 3, "1");
    let other_split = shard(1, 2, "0");
    let out = d.join("merged.prt");
    let e = refused(&["merge", s(&a), s(&b), "--out", s(&out)]);
    assert!(e.contains("shard 2/3 is missing"), "{e}");
    let e = refused(&["merge", s(&a), s(&b), s(&b), s(&c), "--out", s(&out)]);
    assert!(e.contains("is shard 1/3 again"), "{e}");
    let e = refused(&["merge", s(&a), s(&b), s(&other_seed), "--out", s(&out)]);
    assert!(e.contains("another bake") && e.contains("seed1"), "{e}");
    let e = refused(&["merge", s(&a), s(&other_split), "--out", s(&out)]);
    assert!(e.contains("different splits"), "{e}");
    let e = refused(&["merge", s(&a), s(&d.join("absent.prt")), "--out", s(&out)]);
    assert!(e.contains("absent.prt"), "{e}");
    assert!(!out.exists(), "a refused merge left {}", out.display());
    // Sanity: the complete set merges.
    ok(&["merge", s(&c), s(&a), s(&b), "--out", s(&out)], 1);
    assert!(out.exists());
}

#[test]
fn bake_refusals_exit_non_zero_and_leave_no_file() {
    let d = scratch("bake-refusals");
    let out = d.join("t.prt");
    let mesh = bunny();
    let m = s(&mesh);
    let o = s(&out);
    for (args, needle) in [
        (
            vec![
                "bake", "transfer", "--mesh", m, "--out", o, "--shard", "3/3",
            ],
            "below the shard count",
        ),
        (
            vec![
                "bake", "transfer", "--mesh", m, "--out", o, "--shard", "1-3",
            ],
            "form i/N",
        ),
        (
            vec![
                "bake", "transfer", "--mesh", m, "--out", o, "--shard", "0/0",
            ],
            "between 1 and",
        ),
        (
            vec![
                "bake",
                "transfer",
                "--mesh",
                m,
                "--out",
                o,
                "--samples",
                "0",
            ],
            "expected a number in 1..",
        ),
        (
            vec!["bake", "transfer", "--mesh", m, "--out", o, "--bands", "9"],
            "expected a number in 1..=8",
        ),
        (
            vec![
                "bake",
                "transfer",
                "--mesh",
                m,
                "--out",
                o,
                "--kind",
                "interreflected",
                "--shard",
                "0/2",
            ],
            "cannot be sharded",
        ),
        (
            vec![
                "bake",
                "transfer",
                "--mesh",
                "/nonexistent/m.obj",
                "--out",
                o,
            ],
            "/nonexistent/m.obj",
        ),
        (
            vec!["bake", "selfvis", "--mesh", m, "--out", o, "--bands", "1"],
            "expected a number in 2..=8",
        ),
        (
            vec![
                "bake", "spheres", "--mesh", m, "--out", o, "--count", "4", "--grid", "0",
            ],
            "expected a number in 4..=1024",
        ),
        (
            vec![
                "bake", "spheres", "--mesh", m, "--out", o, "--count", "4", "--grid", "100000",
            ],
            "expected a number in 4..=1024",
        ),
        (
            vec![
                "bake",
                "spheres",
                "--mesh",
                m,
                "--out",
                o,
                "--count",
                "4",
                "--eval-grid",
                "2000",
            ],
            "expected a number in 4..=1024",
        ),
        (
            vec![
                "bake", "spheres", "--mesh", m, "--out", o, "--count", "4", "--shard", "1/2",
            ],
            "cannot be sharded",
        ),
        (
            vec!["bake", "spheres", "--mesh", m, "--out", o, "--count", "0"],
            "expected a number in 1..",
        ),
        (
            vec![
                "bake", "spheres", "--mesh", m, "--out", o, "--count", "100000",
            ],
            "expected a number in 1..=65536",
        ),
        // In range, but the grid over the bunny's box would need more than the memory limit:
        // refused before anything is allocated.
        (
            vec![
                "bake", "spheres", "--mesh", m, "--out", o, "--count", "4", "--grid", "1024",
            ],
            "lower --grid",
        ),
        (
            vec![
                "bake",
                "spheres",
                "--mesh",
                m,
                "--out",
                o,
                "--count",
                "4",
                "--eval-grid",
                "1000",
            ],
            "lower --eval-grid",
        ),
    ] {
        let e = refused(&args);
        assert!(e.contains(needle), "{args:?}: {e}");
        assert!(!out.exists(), "{args:?} left {}", out.display());
    }
}

#[test]
fn spheres_refuse_a_mesh_without_volume_and_never_write_nan() {
    let d = scratch("spheres-degenerate");
    // Every triangle has zero area: all vertices on one line.
    let flat = d.join("flat.obj");
    std::fs::write(
        &flat,
        "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\nf 1 3 4\nf 1 2 4\n",
    )
    .unwrap();
    let out = d.join("s.prt");
    let json = d.join("s.json");
    let e = refused(&[
        "bake",
        "spheres",
        "--mesh",
        s(&flat),
        "--count",
        "4",
        "--out",
        s(&out),
        "--json",
        s(&json),
    ]);
    assert!(e.contains("flat.obj"), "{e}");
    assert!(!out.exists() && !json.exists());
}

#[test]
fn sphere_archive_round_trips_into_shade_vertices() {
    let d = scratch("spheres");
    let mesh = asset("meshes/elephant.off");
    let out = d.join("s.prt");
    let json = d.join("s.json");
    let text = ok(
        &[
            "bake",
            "spheres",
            "--mesh",
            s(&mesh),
            "--count",
            "6",
            "--iterations",
            "2",
            "--grid",
            "16",
            "--eval-grid",
            "24",
            "--surface-samples",
            "500",
            "--out",
            s(&out),
            "--json",
            s(&json),
        ],
        2,
    );
    assert!(text.contains("E (union outside volume"), "{text}");
    let j = std::fs::read_to_string(&json).unwrap();
    assert!(
        j.contains("\"spheres\"") && !j.contains("NaN") && !j.contains("null"),
        "{j}"
    );
    let info = ok(&["inspect", s(&out)], 1);
    assert!(
        info.contains("kind: spheres") && info.contains("param method: variational"),
        "{info}"
    );
    let csv = d.join("v.csv");
    let env = asset("env/studio_64x32.exr");
    ok(
        &[
            "shade-vertices",
            "--mesh",
            s(&mesh),
            "--env",
            s(&env),
            "--method",
            "raytrace-spheres",
            "--bands",
            "3",
            "--samples",
            "4",
            "--spheres",
            s(&out),
            "--out",
            s(&csv),
        ],
        2,
    );
    assert_eq!(
        std::fs::read_to_string(&csv).unwrap().lines().count(),
        2775 + 1
    );
    // The archive of another mesh is refused by its hash.
    let e = refused(&[
        "shade-vertices",
        "--mesh",
        s(&bunny()),
        "--env",
        s(&env),
        "--method",
        "raytrace-spheres",
        "--bands",
        "3",
        "--samples",
        "4",
        "--spheres",
        s(&out),
        "--out",
        s(&d.join("w.csv")),
    ]);
    assert!(e.contains("another mesh"), "{e}");
    // A transfer archive is not a sphere set.
    let t = d.join("t.prt");
    bake("transfer", &t, &["--bands", "2", "--samples", "4"], 1);
    let e = refused(&[
        "shade-vertices",
        "--mesh",
        s(&bunny()),
        "--env",
        s(&env),
        "--method",
        "raytrace-spheres",
        "--bands",
        "3",
        "--samples",
        "4",
        "--spheres",
        s(&t),
        "--out",
        s(&d.join("w.csv")),
    ]);
    assert!(e.contains("expected a sphere set"), "{e}");
}

#[test]
fn shade_vertices_relights_a_stored_transfer_bake() {
    let d = scratch("relight");
    let t = d.join("t.prt");
    bake(
        "transfer",
        &t,
        &["--bands", "3", "--samples", "16", "--seed", "0"],
        2,
    );
    let env = asset("env/studio_64x32.exr");
    let mesh = bunny();
    let stored = d.join("stored.csv");
    let fresh = d.join("fresh.csv");
    let common = [
        "--mesh",
        s(&mesh),
        "--env",
        s(&env),
        "--method",
        "prt-shadowed",
        "--bands",
        "3",
        "--samples",
        "16",
    ];
    let mut a = vec!["shade-vertices"];
    a.extend(common);
    a.extend(["--transfer", s(&t), "--out", s(&stored)]);
    ok(&a, 1);
    let mut b = vec!["shade-vertices"];
    b.extend(common);
    b.extend(["--out", s(&fresh)]);
    ok(&b, 2);
    let (x, y) = (read_csv(&stored), read_csv(&fresh));
    assert_eq!(x.len(), 1839 * 3);
    // Same seed, samples and offset rule: the stored bake relights as a fresh one.
    const TOL_SAME_BAKE: f64 = 1e-5;
    for (p, q) in x.iter().zip(&y) {
        assert!(
            (p - q).abs() <= TOL_SAME_BAKE * q.abs().max(1.0),
            "{p} vs {q}"
        );
    }
    // A kind mismatch, a shard and a corrupt file are refused.
    let (x_csv, y_csv) = (d.join("x.csv"), d.join("y.csv"));
    let mut c = vec![
        "shade-vertices",
        "--mesh",
        s(&mesh),
        "--env",
        s(&env),
        "--method",
        "prt-unshadowed",
    ];
    c.extend(["--transfer", s(&t), "--out", s(&x_csv)]);
    assert!(refused(&c).contains("holds a shadowed transfer"));
    let mut r = vec!["shade-vertices", "--mesh", s(&mesh), "--env", s(&env)];
    r.extend([
        "--method",
        "reference-shadowed",
        "--transfer",
        s(&t),
        "--out",
        s(&x_csv),
    ]);
    assert!(refused(&r).contains("prt-* --method"));
    let shard = d.join("shard.prt");
    bake(
        "transfer",
        &shard,
        &["--bands", "3", "--samples", "4", "--shard", "0/2"],
        1,
    );
    let mut e = vec!["shade-vertices"];
    e.extend(common);
    e.extend(["--transfer", s(&shard), "--out", s(&y_csv)]);
    assert!(refused(&e).contains("prt merge"));
    let mut bytes = std::fs::read(&t).unwrap();
    let n = bytes.len();
    bytes[n - 3] ^= 0x10;
    let bad = d.join("bad.prt");
    std::fs::write(&bad, &bytes).unwrap();
    let msg = refused(&["inspect", s(&bad)]);
    assert!(
        msg.contains("bad.prt") && msg.contains("checksum mismatch"),
        "{msg}"
    );
    std::fs::write(&bad, &bytes[..n / 2]).unwrap();
    let msg = refused(&["inspect", s(&bad)]);
    assert!(msg.contains("truncated or corrupt"), "{msg}");
    assert!(!x_csv.exists() && !y_csv.exists());
}
