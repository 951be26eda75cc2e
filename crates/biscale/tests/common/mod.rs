//! Shared by the integration tests: a deterministic hash and a made-up material.

#![allow(dead_code)]

use glam::Vec3;
use prt_biscale::btf::DirSampling;
use prt_biscale::frame::Material;
use prt_biscale::lobes::LobeRtt;
use prt_biscale::rtt::Rtt;

/// A deterministic value in `[0, 1)` of `i`.
pub fn hash(i: u64) -> f32 {
    let mut x = i.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x1234_5678;
    x ^= x >> 29;
    x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x ^= x >> 32;
    (x >> 40) as f32 / (1u64 << 24) as f32
}

/// A material with made-up RTT and lobes (the comparison does not depend on their values).
pub fn material(nb: usize, nl: usize, seed: u64) -> Material {
    let view = DirSampling::EqualArea {
        n_theta: 2,
        n_phi: 4,
    };
    let res = 4u32;
    let cells = (res * res) as usize * view.len();
    let rtt = Rtt {
        res_u: res,
        res_v: res,
        view,
        n_bands: nb as u32,
        coeffs: (0..cells * nb * nb)
            .map(|i| [0, 1, 2].map(|c| hash(seed + (i * 3 + c) as u64) - 0.3))
            .collect(),
    };
    let axes = (0..cells * nl)
        .map(|i| {
            let s = seed + 7 * i as u64;
            Vec3::new(hash(s) - 0.5, hash(s + 1) - 0.5, hash(s + 2) + 0.2)
                .normalize()
                .to_array()
        })
        .collect();
    let lobes = LobeRtt {
        res_u: res,
        res_v: res,
        view,
        n_bands: nb as u32,
        n_lobes: nl as u32,
        axes,
        zh: (0..cells * nl * nb)
            .map(|i| [0, 1, 2].map(|c| hash(seed + 5000 + (i * 3 + c) as u64)))
            .collect(),
        error: vec![0.0; cells],
    };
    Material::new(rtt, lobes).unwrap()
}
