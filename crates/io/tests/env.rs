//! Environment-map loaders, layouts and image writers.

mod common;

use common::*;
use glam::Vec3;
use prt_io::*;
use prt_scene::{EnvironmentMap, RgbImage, latlong_pixel_solid_angle};

/// RGBE keeps 8 mantissa bits per channel: relative error below 2⁻⁸ of the largest channel.
const TOL_RGBE: f32 = 1.0 / 128.0;
/// Resampling a smooth map to another layout and back (bilinear both ways, 2×2
/// supersampling), plus RGBE quantisation for the `.hdr` strip: measured ≤ 0.1 % in
/// total energy.
const TOL_LAYOUT_ENERGY: f64 = 5e-3;

fn energy(m: &EnvironmentMap) -> [f64; 3] {
    let mut s = [0.0f64; 3];
    for j in 0..m.height {
        let dw = latlong_pixel_solid_angle(j, m.width, m.height);
        for i in 0..m.width {
            let t = m.texel(i, j);
            for k in 0..3 {
                s[k] += dw * f64::from(t[k]);
            }
        }
    }
    s
}

fn argmax_dir(m: &EnvironmentMap) -> Vec3 {
    let k = (0..m.texels.len())
        .max_by(|&a, &b| m.texels[a][0].total_cmp(&m.texels[b][0]))
        .unwrap();
    let (i, j) = (k as u32 % m.width, k as u32 / m.width);
    prt_scene::latlong_direction(
        (i as f32 + 0.5) / m.width as f32,
        (j as f32 + 0.5) / m.height as f32,
    )
}

/// A smooth sky with a bright spot at `spot`.
fn test_map(spot: Vec3) -> EnvironmentMap {
    EnvironmentMap::from_fn(128, 64, |d| {
        let s = 40.0 * (30.0 * (d.dot(spot) - 1.0)).exp();
        [
            1.0 + 0.5 * d.y + s,
            0.8 + 0.2 * d.x + 0.5 * s,
            0.6 + 0.1 * d.z,
        ]
    })
}

#[test]
fn small_exr_and_hdr_assets_agree() {
    for name in ["city", "forest", "studio"] {
        let exr = load_environment(asset(&format!("env/{name}_64x32.exr")), Layout::Auto).unwrap();
        let hdr = load_environment(asset(&format!("env/{name}_64x32.hdr")), Layout::Auto).unwrap();
        assert_eq!((exr.width, exr.height), (64, 32));
        assert_eq!((hdr.width, hdr.height), (64, 32));
        for (a, b) in exr.texels.iter().zip(&hdr.texels) {
            let scale = a.iter().fold(0.0f32, |m, &x| m.max(x)).max(1e-30);
            for k in 0..3 {
                assert!(
                    (a[k] - b[k]).abs() <= TOL_RGBE * scale,
                    "{name}: {a:?} vs {b:?}"
                );
            }
        }
    }
}

#[test]
fn dwab_half_float_asset_loads_and_negatives_are_clamped() {
    let opts = EnvLoadOptions::default();
    let (m, report) = load_environment_with(asset("env/studio_512x256.exr"), &opts).unwrap();
    assert_eq!((m.width, m.height), (512, 256));
    assert_eq!(report.layout, Layout::LatLong);
    m.validate().unwrap();
    // Measured on this file: DWAB leaves 2,028 negative values, the worst −149.25.
    assert!(report.clamped.n_negative > 1000, "{report:?}");
    assert!(report.clamped.most_negative < -100.0, "{report:?}");
    assert_eq!(report.clamped.n_non_finite, 0);
}

#[test]
fn dwab_maps_match_their_box_downsampled_versions() {
    // The 64×32 assets are energy-preserving box filters of the big maps, so the
    // integrals agree up to DWAB loss and the clamping of its negative ringing.
    let Some(dir) = shared_data() else {
        println!("skipped: shared data not found (set PRT_SHARED_DATA)");
        return;
    };
    for name in ["city", "forest", "studio"] {
        let small = energy(
            &load_environment(asset(&format!("env/{name}_64x32.exr")), Layout::Auto).unwrap(),
        );
        let big_path = dir.join(format!("env/polyhaven-1024/{name}.exr"));
        let t = std::time::Instant::now();
        let big = load_environment(&big_path, Layout::Auto).unwrap();
        println!(
            "{name}: 1024×512 dwab in {:.1} ms",
            t.elapsed().as_secs_f64() * 1e3
        );
        assert_eq!((big.width, big.height), (1024, 512));
        let big = energy(&big);
        for k in 0..3 {
            let rel = (big[k] - small[k]).abs() / small[k];
            assert!(
                rel < 0.02,
                "{name} channel {k}: {} vs {} ({rel})",
                big[k],
                small[k]
            );
        }
    }
    for entry in std::fs::read_dir(dir.join("env/polyhaven-512")).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "exr") {
            let (m, r) = load_environment_with(&p, &EnvLoadOptions::default()).unwrap();
            assert_eq!((m.width, m.height), (512, 256), "{}", p.display());
            m.validate().unwrap();
            println!(
                "{}: {} negatives clamped, min {}",
                p.display(),
                r.clamped.n_negative,
                r.clamped.most_negative
            );
        }
    }
}

#[test]
fn every_layout_loads_back_to_the_same_sky() {
    let spot = Vec3::new(-0.5, 0.6, 0.62).normalize();
    let src = test_map(spot);
    let e0 = energy(&src);
    let dir = scratch("layouts");
    let cube = prt_envmap::cube_from_latlong(&src, 32, 2);
    let files: Vec<(&str, RgbImage, Layout)> = vec![
        ("latlong.exr", src.to_image(), Layout::LatLong),
        (
            "probe.exr",
            prt_envmap::probe_from_latlong(&src, 128, 3),
            Layout::Probe,
        ),
        (
            "cross.exr",
            prt_envmap::cross_from_latlong(&src, 32, 2),
            Layout::VerticalCross,
        ),
        (
            "hstrip.hdr",
            prt_envmap::strip_from_cube(&cube, true),
            Layout::CubeStrip,
        ),
        (
            "vstrip.exr",
            prt_envmap::strip_from_cube(&cube, false),
            Layout::CubeStrip,
        ),
    ];
    for (name, img, layout) in files {
        let p = dir.join(name);
        if name.ends_with(".hdr") {
            write_hdr(&p, &img).unwrap();
        } else {
            write_exr(&p, &img).unwrap();
        }
        let opts = EnvLoadOptions {
            output_width: Some(128),
            ..EnvLoadOptions::default()
        };
        let (m, report) = load_environment_with(&p, &opts).unwrap();
        assert_eq!(report.layout, layout, "{name}: auto-detected layout");
        assert_eq!((m.width, m.height), (128, 64), "{name}");
        let e = energy(&m);
        println!(
            "{name}: energy error {:.2e}",
            (0..3)
                .map(|k| ((e[k] - e0[k]) / e0[k]).abs())
                .fold(0.0, f64::max)
        );
        for k in 0..3 {
            assert!(
                ((e[k] - e0[k]) / e0[k]).abs() < TOL_LAYOUT_ENERGY,
                "{name}: {e:?} vs {e0:?}"
            );
        }
        assert!(
            argmax_dir(&m).dot(spot) > 0.99,
            "{name}: spot moved to {}",
            argmax_dir(&m)
        );
        // The explicit layout gives the same map as auto-detection.
        let explicit = EnvLoadOptions { layout, ..opts };
        assert_eq!(load_environment_with(&p, &explicit).unwrap().0, m, "{name}");
    }
    // Six separate face files.
    let faces: Vec<_> = (0..6)
        .map(|k| {
            let p = dir.join(format!("face{k}.exr"));
            let n = cube.face_size;
            write_exr(
                &p,
                &RgbImage {
                    width: n,
                    height: n,
                    texels: cube.faces[k].clone(),
                },
            )
            .unwrap();
            p
        })
        .collect();
    let faces: [_; 6] = faces.try_into().unwrap();
    let opts = EnvLoadOptions {
        output_width: Some(128),
        ..EnvLoadOptions::default()
    };
    let (m, _) = load_environment_cube_faces(&faces, &opts).unwrap();
    assert!(argmax_dir(&m).dot(spot) > 0.99);
}

#[test]
fn layout_errors_are_clear() {
    let dir = scratch("layout_errors");
    let p = dir.join("odd.exr");
    write_exr(&p, &RgbImage::filled(30, 50, [1.0; 3])).unwrap();
    let e = load_environment(&p, Layout::Auto).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Unsupported);
    assert!(
        e.to_string().contains("odd.exr") && e.to_string().contains("30×50"),
        "{e}"
    );
    let p = dir.join("wide.exr");
    write_exr(&p, &RgbImage::filled(64, 32, [1.0; 3])).unwrap();
    let e = load_environment(&p, Layout::VerticalCross).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Invalid);
    assert!(
        e.to_string().contains("wide.exr") && e.to_string().contains("3N×4N"),
        "{e}"
    );
    // An angular probe must be square (a 2:1 image used to be resampled as one).
    let e = load_environment(&p, Layout::Probe).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Invalid);
    assert!(
        e.to_string().contains("wide.exr") && e.to_string().contains("probe is square"),
        "{e}"
    );
    let small = Limits {
        max_pixels: 1000,
        ..Limits::default()
    };
    let e = load_environment_with(
        &p,
        &EnvLoadOptions {
            limits: small,
            ..EnvLoadOptions::default()
        },
    )
    .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Limit, "{e}");
}

#[test]
fn nan_inf_and_negative_pixels_are_zeroed_and_counted() {
    let dir = scratch("clamp");
    let p = dir.join("bad.exr");
    let mut img = RgbImage::filled(4, 2, [1.0; 3]);
    img.texels[0] = [f32::NAN, -2.0, f32::INFINITY];
    img.texels[5] = [-0.5, 1.0, f32::NEG_INFINITY];
    write_exr(&p, &img).unwrap();
    let (m, r) = load_environment_with(&p, &EnvLoadOptions::default()).unwrap();
    assert_eq!(r.clamped.n_negative, 2);
    assert_eq!(r.clamped.n_non_finite, 3);
    assert_eq!(r.clamped.most_negative, -2.0);
    assert_eq!(m.texels[0], [0.0, 0.0, 0.0]);
    assert_eq!(m.texels[5], [0.0, 1.0, 0.0]);
    m.validate().unwrap();
}

#[test]
fn writers_round_trip_and_leave_no_temporary_files() {
    let dir = scratch("writers");
    let img = RgbImage {
        width: 5,
        height: 3,
        texels: (0..15)
            .map(|k| [k as f32 * 0.07, 0.5, 1e3 / (1.0 + k as f32)])
            .collect(),
    };
    write_exr(dir.join("a.exr"), &img).unwrap();
    let (back, _) = load_rgb_image(dir.join("a.exr"), &Limits::default()).unwrap();
    assert_eq!(back, img, "exr float32 is exact");
    write_hdr(dir.join("a.hdr"), &img).unwrap();
    let (back, _) = load_rgb_image(dir.join("a.hdr"), &Limits::default()).unwrap();
    for (a, b) in img.texels.iter().zip(&back.texels) {
        let scale = a.iter().fold(0.0f32, |m, &x| m.max(x));
        assert!(
            (0..3).all(|k| (a[k] - b[k]).abs() <= TOL_RGBE * scale),
            "{a:?} vs {b:?}"
        );
    }
    // PNG: linear 0.5 is sRGB 188 (0.7354 · 255), 1 and above saturate, negatives are 0.
    let png = RgbImage {
        width: 2,
        height: 2,
        texels: vec![
            [0.5, 1.0, 7.0],
            [-1.0, 0.0, 0.0031308],
            [0.22, 0.0, 0.0],
            [f32::NAN; 3],
        ],
    };
    write_png_srgb(dir.join("a.png"), &png).unwrap();
    let dec = image::load_from_memory(&std::fs::read(dir.join("a.png")).unwrap())
        .unwrap()
        .to_rgb8();
    assert_eq!(dec.get_pixel(0, 0).0, [188, 255, 255]);
    assert_eq!(dec.get_pixel(1, 0).0, [0, 0, 10]);
    assert_eq!(dec.get_pixel(0, 1).0, [129, 0, 0]);
    assert_eq!(dec.get_pixel(1, 1).0, [0, 0, 0]);
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(names, ["a.exr", "a.hdr", "a.png"]);
    // A failed write (missing folder) reports the path and leaves nothing behind.
    let e = write_exr(dir.join("missing/b.exr"), &img).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Io);
    assert!(e.to_string().contains("missing/b.exr"));
    // A texel count that does not match the size is refused before touching the disk.
    let bad = RgbImage {
        width: 3,
        height: 3,
        texels: vec![[0.0; 3]; 4],
    };
    assert_eq!(
        write_png_srgb(dir.join("c.png"), &bad).unwrap_err().kind(),
        ErrorKind::Invalid
    );
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 3);
}

#[test]
fn latlong_orientation_of_loaded_maps_is_the_mitsuba_one() {
    // A map written with a spot at +X (u = 0.25 in the file) is read back with the spot
    // at +X: the loader neither flips nor shifts.
    let dir = scratch("orientation");
    let src = test_map(Vec3::X);
    let p = dir.join("x.exr");
    write_exr(&p, &src).unwrap();
    let m = load_environment(&p, Layout::LatLong).unwrap();
    let d = argmax_dir(&m);
    assert!(d.dot(Vec3::X) > 0.99, "{d}");
    let (u, v) = prt_scene::latlong_uv(d);
    assert!((u - 0.25).abs() < 0.02 && (v - 0.5).abs() < 0.03);
}

#[test]
fn hdr_assets_are_unbiased_against_their_exr_twins() {
    // Writers truncate RGBE mantissas; reading at bucket centres removes the bias
    // (0.35 % dark without it, measured).
    for name in ["city", "forest", "studio"] {
        let exr = energy(
            &load_environment(asset(&format!("env/{name}_64x32.exr")), Layout::Auto).unwrap(),
        );
        let hdr = energy(
            &load_environment(asset(&format!("env/{name}_64x32.hdr")), Layout::Auto).unwrap(),
        );
        for k in 0..3 {
            let ratio = hdr[k] / exr[k];
            assert!(
                (ratio - 1.0).abs() < 1e-3,
                "{name} channel {k}: hdr/exr = {ratio}"
            );
        }
    }
}

#[test]
fn tiny_hdr_claiming_a_huge_image_is_rejected_before_allocating() {
    // 61 bytes that claim 10⁸ pixels: decoding would allocate 1.2 GB.
    let dir = std::env::temp_dir().join(format!("prt-io-hostile-hdr-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("huge.hdr");
    std::fs::write(
        &path,
        b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 1 +X 100000000\n\x01\x01\x01\x01",
    )
    .unwrap();
    let err = prt_io::load_environment(&path, prt_io::Layout::LatLong).unwrap_err();
    assert_eq!(err.kind(), prt_io::ErrorKind::Invalid);
    let msg = err.to_string();
    assert!(msg.contains("huge.hdr") && msg.contains("pixels"), "{msg}");
    std::fs::remove_dir_all(&dir).ok();
}
