//! Generated code stays in sync with its generator, and agrees with the reference.

use prt_sh::{TripleProduct, product::generated_kernels_source};

#[test]
fn generated_kernels_are_up_to_date() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/product_generated.rs");
    let want = generated_kernels_source();
    let have = std::fs::read_to_string(&path).unwrap_or_default();
    if have != want {
        if std::env::var_os("PRT_UPDATE_GENERATED").is_some() {
            std::fs::write(&path, &want).expect("writing src/product_generated.rs");
        } else {
            panic!(
                "src/product_generated.rs is stale: run PRT_UPDATE_GENERATED=1 cargo test -p prt-sh --test generated"
            );
        }
    }
}

#[test]
fn generated_kernels_match_the_sparse_loop() {
    let mut s = 17u64;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 40) as f32 / (1u64 << 24) as f32) - 0.5
    };
    for n in prt_sh::product::GENERATED_BANDS {
        let tp = TripleProduct::new(n);
        let nc = n * n;
        for _ in 0..10 {
            let f: Vec<f32> = (0..nc).map(|_| next()).collect();
            let g: Vec<f32> = (0..nc).map(|_| next()).collect();
            let (mut a, mut b) = (vec![0.0; nc], vec![0.0; nc]);
            tp.product(&f, &g, &mut a);
            tp.product_sparse(&f, &g, &mut b);
            assert_eq!(a, b, "product n={n}: same operations in the same order");
            tp.square(&f, &mut a);
            tp.square_sparse(&f, &mut b);
            assert_eq!(a, b, "square n={n}");
            // One lane of the lane-generic kernel is the scalar kernel.
            let (fl, gl) = (f.clone(), g.clone());
            let mut lanes = vec![0.0f32; nc];
            tp.product_lanes::<f32>(&fl, &gl, &mut lanes);
            tp.product(&f, &g, &mut a);
            assert_eq!(lanes, a, "lanes n={n}");
        }
    }
}
