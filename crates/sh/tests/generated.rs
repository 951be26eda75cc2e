//! The generated kernels agree bit for bit with the reference loop. (That they are what
//! the generator emits now is checked by `cargo nextest run -p prt-xtask`.)

use prt_sh::TripleProduct;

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
