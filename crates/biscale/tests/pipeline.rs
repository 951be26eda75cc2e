//! The frame driver's switches (`prt_biscale::pipeline::Pipeline`), as the viewer uses
//! them: macro shadows off gives exactly the unshadowed lighting (`g` of no blocker is the
//! unit visibility, so `f = g ⋆ L = L`), on darkens the receivers under the cloth's sphere;
//! fewer lobes are the truncation of the full fit and the full count restores it bit for
//! bit; one material or all in bands; bad switches are errors, not panics.

mod common;

use prt_biscale::pipeline::{MaterialLayout, Pipeline, PipelineError};
use prt_biscale::scenes::{BiscaleScene, ClothConfig};
use prt_scene::EnvironmentMap;

/// `f = L` up to the exponentiation's rounding of `exp(0)` (HYB of a zero log).
const TOL_UNSHADOWED: f32 = 1e-5;

/// A small waving cloth under its circling sphere, two made-up materials (3 lobes, 4
/// bands), a sky brighter towards +Y so the lighting has more than a DC term.
fn pipeline() -> Pipeline {
    let scene = BiscaleScene::Cloth(ClothConfig {
        n: 17,
        ..ClothConfig::default()
    });
    let env = EnvironmentMap::from_fn(64, 32, |d| {
        let k = 0.3 + d.y.max(0.0);
        [k, 0.9 * k, 0.8 * k]
    });
    Pipeline::new(
        scene,
        vec![common::material(4, 3, 1), common::material(4, 3, 2)],
        env,
    )
    .expect("pipeline")
}

#[test]
fn macro_shadows_off_is_the_unshadowed_light_and_on_darkens() {
    let mut p = pipeline();
    let nc = 16;
    p.macro_shadows = false;
    let off = p.light_frame(0.0);
    let l: [&[f32]; 3] = std::array::from_fn(|c| p.light.channel(c));
    for v in 0..off.posed.receiver.positions.len() {
        for c in 0..3 {
            for i in 0..nc {
                let f = off.lighting.f[(v * 3 + c) * nc + i];
                assert!(
                    (f - l[c][i]).abs() <= TOL_UNSHADOWED * l[c][0].abs(),
                    "vertex {v} channel {c} coefficient {i}: f {f} but L {}",
                    l[c][i]
                );
            }
        }
    }
    p.macro_shadows = true;
    let on = p.light_frame(0.0);
    let dc = |v: usize| on.lighting.f[v * 3 * nc] / l[0][0];
    let n = on.posed.receiver.positions.len();
    let darkest = (0..n).map(dc).fold(f32::INFINITY, f32::min);
    // The sphere (radius 0.3 over a 2 × 2 cloth) hides a good part of the sky of the
    // receivers under it; HYB may overshoot the unit visibility only by its rounding.
    assert!(
        darkest < 0.8,
        "no receiver is shadowed (darkest DC ratio {darkest})"
    );
    let brightest = (0..n).map(dc).fold(0.0f32, f32::max);
    println!(
        "DC of f / DC of L with macro shadows: darkest {darkest:.3}, brightest {brightest:.5}"
    );
    assert!(
        brightest <= 1.0 + 1e-3,
        "DC ratio {brightest} above the unshadowed light"
    );
}

#[test]
fn lobe_count_truncates_the_fit_and_restores_it() {
    let mut p = pipeline();
    assert_eq!((p.lobes(), p.max_lobes()), (3, 3));
    let full = p.materials[0].lobes.clone();
    p.set_lobes(1).expect("one lobe");
    assert_eq!(p.lobes(), 1);
    let one = &p.materials[1].lobes;
    assert_eq!(one.n_lobes, 1);
    assert_eq!(
        one.axes.len(),
        p.materials[1].rtt.coeffs.len() / 16,
        "one axis per cell"
    );
    let direct = prt_biscale::lobes::truncate_lobes(&full, &p.materials[0].rtt, 1);
    assert_eq!(p.materials[0].lobes.axes, direct.axes);
    assert_eq!(p.materials[0].lobes.zh, direct.zh);
    p.set_lobes(3).expect("all lobes");
    assert_eq!(p.materials[0].lobes.axes, full.axes);
    assert_eq!(p.materials[0].lobes.zh, full.zh);
    for bad in [0, 4] {
        assert!(matches!(p.set_lobes(bad), Err(PipelineError::Invalid(_))));
    }
    assert_eq!(p.lobes(), 3, "a refused count changes nothing");
}

#[test]
fn material_layout_single_and_bands() {
    let mut p = pipeline();
    let bands = p.tri_material.clone();
    assert!(
        bands.contains(&0) && bands.contains(&1),
        "both materials in bands"
    );
    p.assign_materials(MaterialLayout::Single(1))
        .expect("material 1");
    assert!(p.tri_material.iter().all(|&m| m == 1));
    assert!(p.assign_materials(MaterialLayout::Single(2)).is_err());
    p.assign_materials(MaterialLayout::Bands).expect("bands");
    assert_eq!(p.tri_material, bands);
}

#[test]
fn bad_materials_are_errors() {
    let scene = || {
        BiscaleScene::Cloth(ClothConfig {
            n: 5,
            ..ClothConfig::default()
        })
    };
    let env = EnvironmentMap::constant(16, 8, [1.0; 3]);
    assert!(matches!(
        Pipeline::new(scene(), vec![], env.clone()),
        Err(PipelineError::NoMaterial)
    ));
    assert!(matches!(
        Pipeline::new(
            scene(),
            vec![common::material(4, 2, 1), common::material(3, 2, 2)],
            env
        ),
        Err(PipelineError::Materials)
    ));
    let hot = EnvironmentMap::constant(16, 8, [f32::MAX; 3]);
    assert!(matches!(
        Pipeline::new(scene(), vec![common::material(4, 2, 1)], hot),
        Err(PipelineError::LightNotFinite)
    ));
}

/// Single precision of a sum of 16–36 products of order-one terms.
const TOL_NORMAL_MAP_LOBES: f32 = 1e-5;

#[test]
fn normal_map_as_one_lobe_equals_the_normal_map_kernel() {
    use glam::{Mat3, Vec3};
    use prt_biscale::shade::{shade_lobes, shade_normal_mapped};
    for nb in [3usize, 4, 6] {
        let m = common::material(nb, 2, 40 + nb as u64);
        let lobes = m.normal_map_lobes();
        assert_eq!(lobes.n_lobes, 1);
        assert_eq!(
            lobes.axes.len(),
            m.normal_map.normals.len() * m.rtt.view.len()
        );
        let nc = nb * nb;
        let mut scratch = vec![0.0f32; 64];
        for k in 0..40u64 {
            let axis = Vec3::new(
                common::hash(k) - 0.5,
                common::hash(k + 99) - 0.5,
                common::hash(k + 7) - 0.5,
            )
            .normalize();
            let frame = Mat3::from_axis_angle(axis, 3.0 * common::hash(k + 3));
            let f: Vec<Vec<f32>> = (0..3)
                .map(|c| {
                    (0..nc)
                        .map(|i| common::hash(1000 * k + 10 * i as u64 + c) - 0.3)
                        .collect()
                })
                .collect();
            let fc = [&f[0][..], &f[1][..], &f[2][..]];
            let texel = (k as usize * 7) % m.normal_map.normals.len();
            let view = k as usize % m.rtt.view.len();
            let a = shade_lobes(
                &lobes,
                texel * m.rtt.view.len() + view,
                &frame,
                fc,
                &mut scratch,
            );
            let n_world = (frame * Vec3::from(m.normal_map.normals[texel])).normalize();
            let b = shade_normal_mapped(
                m.normal_map.albedo[texel],
                n_world,
                &m.cosine_zh,
                fc,
                &mut scratch,
            );
            let scale = b.iter().map(|x| x.abs()).fold(1e-3f32, f32::max);
            for c in 0..3 {
                assert!(
                    (a[c] - b[c]).abs() <= TOL_NORMAL_MAP_LOBES * scale,
                    "{nb} bands, case {k}, channel {c}: lobe {} vs normal map {}",
                    a[c],
                    b[c]
                );
            }
        }
    }
}
