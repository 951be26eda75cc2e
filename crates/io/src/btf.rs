//! BTF and RTT files: bake archives of kind [`ArchiveKind::Biscale`], and a directory of
//! images in the Bonn UBO2003 layout.
//!
//! # Archives
//!
//! Items are texels (`t_v * res_u + t_u`). Parameters: `content` (`btf` or `rtt`), `res_u`,
//! `res_v`, `view` and `light` ([`DirSampling::label`]), plus free-form `source.*` lines.
//! - BTF: tensor `btf`, `[n_texels, n_view · n_light · 3]` (view-major, then light, then RGB).
//! - RTT: tensor `rtt`, `[n_texels, n_view · n_bands² · 3]`; when lobes are present
//!   (`n_lobes` > 0) also `axes` `[n_texels, n_view · n_lobes · 3]`, `zh`
//!   `[n_texels, n_view · n_lobes · n_bands · 3]` and `error` `[n_texels, n_view]`.
//!
//! # UBO2003 directory
//!
//! The Bonn BTF database (Sattler, Sarlette, Klein 2003) ships one rectified image per pair
//! of its 81 view and 81 light directions ([`DirSampling::Ubo81`]). This module writes and
//! reads such a directory: files `tl{θ_l:03}_pl{φ_l:03}_tv{θ_v:03}_pv{φ_v:03}.png` (angles in
//! whole degrees), each `res_u × res_v` RGB, 16-bit linear PNG, where the stored value is
//! `b / scale` with `scale` in the file `ubo2003.txt` (`scale=…`, default 1). 8-bit PNGs are
//! read as sRGB-encoded (as measured photographs are). The file naming follows our reading of
//! the database's convention and is not verified against a download (none is reachable here);
//! JPEG images are not read (the image decoder is built without JPEG).

use std::path::{Path, PathBuf};

use prt_biscale::btf::{Btf, DirSampling, UBO81_RINGS};
use prt_biscale::lobes::LobeRtt;
use prt_biscale::rtt::{MAX_RTT_BANDS, Rtt};

use crate::archive::{
    Archive, ArchiveExpect, ArchiveHeader, ArchiveKind, Tensor, read_archive, write_archive,
};
use crate::{IoError, Limits};

fn header(content: &str, res_u: u32, res_v: u32, view: DirSampling) -> ArchiveHeader {
    let mut h = ArchiveHeader::new(ArchiveKind::Biscale);
    let n = res_u as u64 * res_v as u64;
    h.n_items = n;
    h.n_items_total = n;
    h.tool_version = format!("prt {}", env!("CARGO_PKG_VERSION"));
    h.params.push(("content".into(), content.into()));
    h.params.push(("res_u".into(), res_u.to_string()));
    h.params.push(("res_v".into(), res_v.to_string()));
    h.params.push(("view".into(), view.label()));
    h
}

fn flatten(v: &[[f32; 3]]) -> Vec<f32> {
    v.iter().flatten().copied().collect()
}

fn unflatten(v: &[f32]) -> Vec<[f32; 3]> {
    v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// Writes `btf` as a bake archive; `source` adds `source.KEY=VALUE` parameters (how it was made).
pub fn write_btf(path: &Path, btf: &Btf, source: &[(String, String)]) -> Result<(), IoError> {
    let mut h = header("btf", btf.res_u, btf.res_v, btf.view);
    h.params.push(("light".into(), btf.light.label()));
    for (k, v) in source {
        h.params.push((format!("source.{k}"), v.replace('\n', " ")));
    }
    let row = btf.view.len() * btf.light.len() * 3;
    write_archive(
        path,
        &Archive {
            header: h,
            tensors: vec![Tensor::f32_rows("btf", row, flatten(&btf.data))],
        },
    )
}

fn param<'a>(path: &Path, a: &'a Archive, key: &str) -> Result<&'a str, IoError> {
    a.header
        .param(key)
        .ok_or_else(|| IoError::invalid(path, format!("biscale archive has no parameter {key:?}")))
}

fn param_u32(path: &Path, a: &Archive, key: &str) -> Result<u32, IoError> {
    param(path, a, key)?
        .parse()
        .map_err(|_| IoError::invalid(path, format!("parameter {key:?} is not a count")))
}

fn sampling(path: &Path, a: &Archive, key: &str) -> Result<DirSampling, IoError> {
    DirSampling::parse(param(path, a, key)?)
        .map_err(|e| IoError::invalid(path, format!("parameter {key:?}: {e}")))
}

fn open(path: &Path, content: &str) -> Result<Archive, IoError> {
    let a = read_archive(
        path,
        &ArchiveExpect {
            kind: Some(ArchiveKind::Biscale),
            mesh_hash: None,
        },
    )?;
    let c = param(path, &a, "content")?;
    if c != content {
        return Err(IoError::invalid(
            path,
            format!("biscale archive holds a {c}, expected a {content}"),
        ));
    }
    Ok(a)
}

/// The `source.*` parameters of a biscale archive.
pub fn source_params(a: &Archive) -> Vec<(String, String)> {
    a.header
        .params
        .iter()
        .filter_map(|(k, v)| k.strip_prefix("source.").map(|k| (k.to_owned(), v.clone())))
        .collect()
}

/// Reads a BTF archive written by [`write_btf`]; returns it and its `source.*` parameters.
pub fn read_btf(path: &Path) -> Result<(Btf, Vec<(String, String)>), IoError> {
    let a = open(path, "btf")?;
    let res_u = param_u32(path, &a, "res_u")?;
    let res_v = param_u32(path, &a, "res_v")?;
    let view = sampling(path, &a, "view")?;
    let light = sampling(path, &a, "light")?;
    let n = Btf::checked_len(res_u, res_v, view, light).map_err(|e| IoError::invalid(path, e))?;
    let row = view.len() * light.len() * 3;
    let v = a.f32_rows(path, "btf", row)?;
    if v.len() != n * 3 {
        return Err(IoError::invalid(
            path,
            format!(
                "tensor \"btf\" has {} values, the header implies {}",
                v.len(),
                n * 3
            ),
        ));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(IoError::invalid(
            path,
            format!("tensor \"btf\": value {i} is not finite"),
        ));
    }
    let src = source_params(&a);
    Ok((
        Btf {
            res_u,
            res_v,
            view,
            light,
            data: unflatten(v),
        },
        src,
    ))
}

/// Writes an RTT and (optionally) its lobes.
pub fn write_rtt(
    path: &Path,
    rtt: &Rtt,
    lobes: Option<&LobeRtt>,
    source: &[(String, String)],
) -> Result<(), IoError> {
    let mut h = header("rtt", rtt.res_u, rtt.res_v, rtt.view);
    h.n_bands = rtt.n_bands;
    h.params
        .push(("n_lobes".into(), lobes.map_or(0, |l| l.n_lobes).to_string()));
    for (k, v) in source {
        h.params.push((format!("source.{k}"), v.replace('\n', " ")));
    }
    let nv = rtt.view.len();
    let mut tensors = vec![Tensor::f32_rows(
        "rtt",
        nv * rtt.n_coeffs() * 3,
        flatten(&rtt.coeffs),
    )];
    if let Some(l) = lobes {
        if l.res_u != rtt.res_u
            || l.res_v != rtt.res_v
            || l.n_bands != rtt.n_bands
            || l.view != rtt.view
        {
            return Err(IoError::invalid(path, "lobes and rtt differ in shape"));
        }
        let nl = l.n_lobes as usize;
        tensors.push(Tensor::f32_rows("axes", nv * nl * 3, flatten(&l.axes)));
        tensors.push(Tensor::f32_rows(
            "zh",
            nv * nl * l.n_bands as usize * 3,
            flatten(&l.zh),
        ));
        tensors.push(Tensor::f32_rows("error", nv, l.error.clone()));
    }
    write_archive(path, &Archive { header: h, tensors })
}

/// `source.*` parameters: (key, value) in the writer's order.
pub type SourceParams = Vec<(String, String)>;

/// Reads an RTT archive: the RTT, its lobes when stored, and the `source.*` parameters.
pub fn read_rtt(path: &Path) -> Result<(Rtt, Option<LobeRtt>, SourceParams), IoError> {
    let a = open(path, "rtt")?;
    let res_u = param_u32(path, &a, "res_u")?;
    let res_v = param_u32(path, &a, "res_v")?;
    let view = sampling(path, &a, "view")?;
    let nb = a.header.n_bands as usize;
    if !(1..=MAX_RTT_BANDS).contains(&nb) {
        return Err(IoError::invalid(
            path,
            format!("n_bands {nb} outside 1..={MAX_RTT_BANDS}"),
        ));
    }
    Btf::checked_len(
        res_u,
        res_v,
        view,
        DirSampling::EqualArea {
            n_theta: 1,
            n_phi: 1,
        },
    )
    .map_err(|e| IoError::invalid(path, e))?;
    let n_texels = res_u as usize * res_v as usize;
    let nv = view.len();
    let expect_len = |name: &str, v: &[f32], want: usize| {
        if v.len() != want {
            Err(IoError::invalid(
                path,
                format!(
                    "tensor {name:?} has {} values, the header implies {want}",
                    v.len()
                ),
            ))
        } else if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            Err(IoError::invalid(
                path,
                format!("tensor {name:?}: value {i} is not finite"),
            ))
        } else {
            Ok(())
        }
    };
    let coeffs = a.f32_rows(path, "rtt", nv * nb * nb * 3)?;
    expect_len("rtt", coeffs, n_texels * nv * nb * nb * 3)?;
    let rtt = Rtt {
        res_u,
        res_v,
        view,
        n_bands: nb as u32,
        coeffs: unflatten(coeffs),
    };
    let nl = param_u32(path, &a, "n_lobes")? as usize;
    let lobes = if nl == 0 {
        None
    } else {
        if nl > prt_biscale::lobes::MAX_LOBES {
            return Err(IoError::invalid(
                path,
                format!("n_lobes {nl} above the maximum"),
            ));
        }
        let axes = a.f32_rows(path, "axes", nv * nl * 3)?;
        expect_len("axes", axes, n_texels * nv * nl * 3)?;
        let zh = a.f32_rows(path, "zh", nv * nl * nb * 3)?;
        expect_len("zh", zh, n_texels * nv * nl * nb * 3)?;
        let err = a.f32_rows(path, "error", nv)?;
        expect_len("error", err, n_texels * nv)?;
        Some(LobeRtt {
            res_u,
            res_v,
            view,
            n_bands: nb as u32,
            n_lobes: nl as u32,
            axes: unflatten(axes),
            zh: unflatten(zh),
            error: err.to_vec(),
        })
    };
    Ok((rtt, lobes, source_params(&a)))
}

/// Whole-degree (θ, φ) of each [`DirSampling::Ubo81`] direction, in index order.
pub fn ubo81_angles() -> Vec<(u32, u32)> {
    let mut out = Vec::with_capacity(81);
    for (theta, n) in UBO81_RINGS {
        for k in 0..n {
            out.push((theta as u32, 360 * k / n));
        }
    }
    out
}

fn ubo_name(l: (u32, u32), v: (u32, u32)) -> String {
    format!("tl{:03}_pl{:03}_tv{:03}_pv{:03}.png", l.0, l.1, v.0, v.1)
}

/// Writes `btf` (view and light sampling both [`DirSampling::Ubo81`]) as a UBO2003
/// directory (see the module docs). `dir` must not exist yet: the images go to a temporary
/// sibling directory that is renamed to `dir` when complete (no partial output). `scale`
/// maps the largest value to the 16-bit range unless given.
pub fn write_ubo2003(dir: &Path, btf: &Btf, scale: Option<f32>) -> Result<(), IoError> {
    if btf.view != DirSampling::Ubo81 || btf.light != DirSampling::Ubo81 {
        return Err(IoError::unsupported(
            dir,
            "ubo2003 layout needs the ubo81 view and light sampling",
        ));
    }
    if dir.exists() {
        return Err(IoError::invalid(dir, "output directory exists already"));
    }
    let name = dir
        .file_name()
        .ok_or_else(|| IoError::invalid(dir, "output directory has no name"))?
        .to_string_lossy()
        .into_owned();
    let tmp = dir.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).map_err(|e| IoError::io(&tmp, e))?;
    let result = write_ubo_images(&tmp, btf, scale)
        .and_then(|()| std::fs::rename(&tmp, dir).map_err(|e| IoError::io(dir, e)));
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    result
}

fn write_ubo_images(dir: &Path, btf: &Btf, scale: Option<f32>) -> Result<(), IoError> {
    let max = btf.data.iter().flatten().fold(0.0f32, |m, &x| m.max(x));
    let scale = scale.unwrap_or(if max > 0.0 { max } else { 1.0 });
    let angles = ubo81_angles();
    let (w, h) = (btf.res_u, btf.res_v);
    for (vi, va) in angles.iter().enumerate() {
        for (li, la) in angles.iter().enumerate() {
            let path = dir.join(ubo_name(*la, *va));
            let mut px = Vec::with_capacity((w * h * 6) as usize);
            for tv in 0..h {
                for tu in 0..w {
                    let b = btf.get(tu, tv, vi, li);
                    for c in b {
                        let q = ((c / scale).clamp(0.0, 1.0) * 65535.0).round() as u16;
                        px.extend_from_slice(&q.to_be_bytes());
                    }
                }
            }
            let mut bytes = Vec::new();
            {
                let mut enc = png::Encoder::new(&mut bytes, w, h);
                enc.set_color(png::ColorType::Rgb);
                enc.set_depth(png::BitDepth::Sixteen);
                let mut writer = enc
                    .write_header()
                    .map_err(|e| IoError::invalid(&path, format!("png: {e}")))?;
                writer
                    .write_image_data(&px)
                    .map_err(|e| IoError::invalid(&path, format!("png: {e}")))?;
                writer
                    .finish()
                    .map_err(|e| IoError::invalid(&path, format!("png: {e}")))?;
            }
            std::fs::write(&path, &bytes).map_err(|e| IoError::io(&path, e))?;
        }
    }
    let meta = dir.join("ubo2003.txt");
    std::fs::write(&meta, format!("scale={scale:e}\n")).map_err(|e| IoError::io(&meta, e))
}

fn srgb_to_linear(x: f32) -> f32 {
    if x <= 0.04045 {
        x / 12.92
    } else {
        ((x + 0.055) / 1.055).powf(2.4)
    }
}

/// Reads a UBO2003 directory (see the module docs). Every image must exist and share one
/// size; `limits.max_pixels` bounds the image size and the total entry count is bounded by
/// [`prt_biscale::btf::MAX_ENTRIES`].
pub fn read_ubo2003(dir: &Path, limits: &Limits) -> Result<Btf, IoError> {
    let meta = dir.join("ubo2003.txt");
    let scale = match std::fs::read_to_string(&meta) {
        Ok(t) => {
            let mut s = 1.0f32;
            for (i, line) in t.lines().enumerate() {
                if let Some(v) = line.trim().strip_prefix("scale=") {
                    s = v
                        .parse()
                        .ok()
                        .filter(|x: &f32| x.is_finite() && *x > 0.0)
                        .ok_or_else(|| {
                            IoError::invalid(&meta, format!("line {}: bad scale {v:?}", i + 1))
                        })?;
                }
            }
            s
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => 1.0,
        Err(e) => return Err(IoError::io(&meta, e)),
    };
    let angles = ubo81_angles();
    let mut size: Option<(u32, u32)> = None;
    let mut data: Vec<[f32; 3]> = Vec::new();
    // Images are (light, view) pairs; entries are stored texel-major, so fill per image.
    for (vi, va) in angles.iter().enumerate() {
        for (li, la) in angles.iter().enumerate() {
            let path: PathBuf = dir.join(ubo_name(*la, *va));
            let bytes = crate::read_file(&path, limits)?;
            let dec = png::Decoder::new(std::io::Cursor::new(&bytes[..]));
            let mut reader = dec
                .read_info()
                .map_err(|e| IoError::invalid(&path, format!("png: {e}")))?;
            let info = reader.info();
            let (w, h) = (info.width, info.height);
            limits.check_pixels(&path, w as u64, h as u64)?;
            match size {
                None => {
                    let n = Btf::checked_len(w, h, DirSampling::Ubo81, DirSampling::Ubo81)
                        .map_err(|e| IoError::limit(&path, e))?;
                    data = vec![[0.0; 3]; n];
                    size = Some((w, h));
                }
                Some(s) if s != (w, h) => {
                    return Err(IoError::invalid(
                        &path,
                        format!("image is {w}x{h}, the first image was {}x{}", s.0, s.1),
                    ));
                }
                Some(_) => {}
            }
            let (ct, depth) = (info.color_type, info.bit_depth);
            let channels = match ct {
                png::ColorType::Rgb => 3,
                png::ColorType::Rgba => 4,
                _ => {
                    return Err(IoError::unsupported(
                        &path,
                        format!("png colour type {ct:?}; expected rgb or rgba"),
                    ));
                }
            };
            let bps = match depth {
                png::BitDepth::Eight => 1,
                png::BitDepth::Sixteen => 2,
                _ => {
                    return Err(IoError::unsupported(
                        &path,
                        format!("png bit depth {depth:?}"),
                    ));
                }
            };
            let mut buf = vec![0u8; reader.output_buffer_size().unwrap_or(0)];
            let frame = reader
                .next_frame(&mut buf)
                .map_err(|e| IoError::invalid(&path, format!("png: {e}")))?;
            let need = (w * h) as usize * channels * bps;
            if frame.buffer_size() < need {
                return Err(IoError::invalid(&path, "png data shorter than its size"));
            }
            let btf_shape = Btf {
                res_u: w,
                res_v: h,
                view: DirSampling::Ubo81,
                light: DirSampling::Ubo81,
                data: Vec::new(),
            };
            for tv in 0..h {
                for tu in 0..w {
                    let p = ((tv * w + tu) as usize) * channels * bps;
                    let mut rgb = [0.0f32; 3];
                    for c in 0..3 {
                        rgb[c] = if bps == 2 {
                            u16::from_be_bytes([buf[p + 2 * c], buf[p + 2 * c + 1]]) as f32
                                / 65535.0
                                * scale
                        } else {
                            srgb_to_linear(buf[p + c] as f32 / 255.0) * scale
                        };
                    }
                    data[btf_shape.index(tu, tv, vi, li)] = rgb;
                }
            }
        }
    }
    let (res_u, res_v) = size.unwrap_or((0, 0));
    Ok(Btf {
        res_u,
        res_v,
        view: DirSampling::Ubo81,
        light: DirSampling::Ubo81,
        data,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use prt_biscale::btf::{MicroBrdf, Pattern, SynthConfig, synthesize};
    use prt_biscale::lobes::{FitConfig, fit_lobes};
    use prt_biscale::rtt::project_rtt;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("prt-io-btf-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn small(view: DirSampling, light: DirSampling) -> Btf {
        synthesize(&SynthConfig {
            pattern: Pattern::Bumps,
            brdf: MicroBrdf::Phong {
                kd: 0.6,
                ks: 0.3,
                exponent: 10.0,
            },
            grid: 16,
            res: 3,
            view,
            light,
            spp: 1,
            ..SynthConfig::default()
        })
    }

    #[test]
    fn btf_and_rtt_archives_round_trip() {
        let d = scratch("archive");
        let btf = small(
            DirSampling::EqualArea {
                n_theta: 2,
                n_phi: 3,
            },
            DirSampling::default(),
        );
        let src = vec![("pattern".to_owned(), "bumps".to_owned())];
        write_btf(&d.join("a.btf"), &btf, &src).unwrap();
        let (back, s) = read_btf(&d.join("a.btf")).unwrap();
        assert_eq!(back, btf);
        assert_eq!(s, src);
        let rtt = project_rtt(&btf, 3);
        let (lobes, _) = fit_lobes(
            &rtt,
            &FitConfig {
                n_lobes: 2,
                coherence: true,
            },
        );
        write_rtt(&d.join("a.rtt"), &rtt, Some(&lobes), &[]).unwrap();
        let (r2, l2, _) = read_rtt(&d.join("a.rtt")).unwrap();
        assert_eq!(r2, rtt);
        assert_eq!(l2.as_ref(), Some(&lobes));
        // A BTF is not an RTT.
        let e = read_rtt(&d.join("a.btf")).unwrap_err();
        assert!(e.to_string().contains("expected a rtt"), "{e}");
        // A flipped byte is caught.
        let mut bytes = std::fs::read(d.join("a.btf")).unwrap();
        let k = bytes.len() - 5;
        bytes[k] ^= 0x40;
        std::fs::write(d.join("bad.btf"), &bytes).unwrap();
        assert!(read_btf(&d.join("bad.btf")).is_err());
        let _ = std::fs::remove_dir_all(&d);
    }

    /// 16-bit quantisation of values scaled to the maximum: half an LSB of the range, plus
    /// f32 rounding of the scaling (measured 3.3e-6 at a maximum of 0.4): one LSB.
    const TOL_UBO_QUANT: f32 = 1.0 / 65535.0;

    #[test]
    fn ubo2003_directory_round_trips() {
        let root = scratch("ubo");
        let d = root.join("ubo");
        let btf = small(DirSampling::Ubo81, DirSampling::Ubo81);
        write_ubo2003(&d, &btf, None).unwrap();
        assert_eq!(
            std::fs::read_dir(&d).unwrap().count(),
            81 * 81 + 1,
            "one image per pair plus ubo2003.txt"
        );
        assert!(d.join("tl075_pl345_tv000_pv000.png").exists());
        let back = read_ubo2003(&d, &Limits::default()).unwrap();
        let max = btf.data.iter().flatten().fold(0.0f32, |m, &x| m.max(x));
        assert_eq!((back.res_u, back.res_v), (3, 3));
        for (a, b) in back.data.iter().zip(&btf.data) {
            for c in 0..3 {
                assert!((a[c] - b[c]).abs() <= TOL_UBO_QUANT * max, "{a:?} vs {b:?}");
            }
        }
        // A missing image names the file; a mismatched size is refused.
        std::fs::remove_file(d.join("tl030_pl090_tv015_pv060.png")).unwrap();
        let e = read_ubo2003(&d, &Limits::default()).unwrap_err();
        assert!(e.to_string().contains("tl030_pl090_tv015_pv060.png"), "{e}");
        // The writer refuses other samplings.
        let other = small(DirSampling::default(), DirSampling::default());
        assert!(write_ubo2003(&d.join("x"), &other, None).is_err());
        assert!(write_ubo2003(&d, &btf, None).is_err(), "existing directory");
        let _ = std::fs::remove_dir_all(&root);
    }
}
