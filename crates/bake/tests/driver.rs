//! The driver's contracts: shard parsing and tiling, and bit-identical results across
//! shard splits and thread counts.

use glam::Vec3;
use prt_bake::{
    BakeSettings, MAX_SHARDS, Receivers, Shard, ShardError, bake_items, bake_records, no_progress,
};
use std::sync::Mutex;

#[test]
fn shard_parses_and_refuses_clearly() {
    assert_eq!(Shard::parse("2/4"), Ok(Shard { index: 2, count: 4 }));
    assert_eq!(Shard::parse(" 0/1 "), Ok(Shard::WHOLE));
    assert_eq!("3/8".parse::<Shard>().unwrap().to_string(), "3/8");
    for bad in ["", "1", "1/", "/4", "a/4", "-1/4", "1/4/2", "1.0/4", "+1/4"] {
        assert!(
            matches!(Shard::parse(bad), Err(ShardError::Syntax(_))),
            "{bad:?}"
        );
    }
    assert_eq!(Shard::parse("0/0"), Err(ShardError::Count(0)));
    assert_eq!(
        Shard::parse(&format!("0/{}", MAX_SHARDS + 1)),
        Err(ShardError::Count(MAX_SHARDS + 1))
    );
    let e = Shard::parse("4/4").unwrap_err();
    assert_eq!(e, ShardError::Index { index: 4, count: 4 });
    assert!(e.to_string().contains("0/4 to 3/4"), "{e}");
    assert!(Shard::parse("99999999999/4").is_err());
}

#[test]
fn shards_tile_the_receivers_in_order() {
    for n in [0usize, 1, 5, 7, 64, 1000, 1001] {
        for count in [1u32, 2, 3, 4, 7, 16] {
            let mut next = 0;
            for index in 0..count {
                let r = Shard::new(index, count).unwrap().range(n);
                assert_eq!(r.start, next, "n {n} shard {index}/{count}");
                assert!(r.len() <= n / count as usize + 1);
                next = r.end;
            }
            assert_eq!(next, n);
        }
    }
    // No overflow for huge counts.
    let r = Shard::new(MAX_SHARDS - 1, MAX_SHARDS)
        .unwrap()
        .range(usize::MAX);
    assert_eq!(r.end, usize::MAX);
}

fn receivers(n: usize) -> (Vec<Vec3>, Vec<Vec3>) {
    let p = (0..n).map(|i| Vec3::new(i as f32, 0.5, -1.0)).collect();
    let nrm = (0..n).map(|_| Vec3::Y).collect();
    (p, nrm)
}

/// A record that depends on the receiver, its origin and many draws of its stream.
fn record(r: &prt_bake::Receiver, rng: &mut prt_geom::Rng, out: &mut [f32]) {
    for (k, o) in out.iter_mut().enumerate() {
        let mut acc = r.origin.y as f64 + r.index as f64;
        for _ in 0..r.n_samples {
            acc += rng.uniform_f32() as f64 * (k + 1) as f64;
        }
        *o = acc as f32;
    }
}

#[test]
fn shards_and_thread_counts_give_identical_records() {
    let (p, n) = receivers(1003);
    let rec = Receivers::new(&p, &n);
    let settings = BakeSettings {
        n_samples: 17,
        seed: 42,
        ray_offset: 0.25,
        shard: Shard::WHOLE,
    };
    let whole = bake_records(&rec, &settings, 3, &no_progress, record);
    assert_eq!(whole.len(), 1003 * 3);
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        for count in [1u32, 2, 4, 7] {
            let mut joined = Vec::new();
            for index in 0..count {
                let s = BakeSettings {
                    shard: Shard::new(index, count).unwrap(),
                    ..settings
                };
                joined.extend(pool.install(|| bake_records(&rec, &s, 3, &no_progress, record)));
            }
            assert_eq!(
                joined.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                whole.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                "{threads} threads, {count} shards"
            );
        }
    }
    // bake_items sees the same receivers and streams.
    let items = bake_items(&rec, &settings, &no_progress, |r, rng| {
        let mut o = [0.0f32; 3];
        record(r, rng, &mut o);
        o
    });
    assert_eq!(items.concat(), whole);
}

#[test]
fn receivers_carry_global_index_and_offset_origin() {
    let (p, n) = receivers(10);
    let rec = Receivers::new(&p, &n);
    let s = BakeSettings {
        ray_offset: 0.5,
        shard: Shard::parse("1/2").unwrap(),
        ..BakeSettings::default()
    };
    let got = bake_items(&rec, &s, &no_progress, |r, _| (r.index, r.origin));
    assert_eq!(got.len(), 5);
    for (k, (g, o)) in got.into_iter().enumerate() {
        assert_eq!(g, 5 + k);
        assert_eq!(o, p[g] + Vec3::Y * 0.5);
    }
}

#[test]
fn progress_reaches_the_shard_total() {
    let (p, n) = receivers(500);
    let rec = Receivers::new(&p, &n);
    let s = BakeSettings {
        shard: Shard::parse("0/2").unwrap(),
        ..BakeSettings::default()
    };
    let seen = Mutex::new(Vec::new());
    let cb = |d: usize, t: usize| seen.lock().unwrap().push((d, t));
    bake_records(&rec, &s, 1, &cb, |_, _, o: &mut [f32]| o[0] = 1.0);
    let seen = seen.into_inner().unwrap();
    assert!(seen.contains(&(250, 250)), "{seen:?}");
    assert!(seen.len() <= 101 + 1);
}
