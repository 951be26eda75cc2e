//! The bake against brute force, closed-mesh parity, storage round trips, shards and
//! determinism.

use glam::{Quat, Vec3};
use prt_ifield::scan::scan_slice;
use prt_ifield::{
    IFieldBake, IFieldConfig, IntersectionField, LineCoord, bake, cornell, merge_shards,
    quantised_triangles, reference,
};

/// An octahedron subdivided `levels` times onto the unit sphere (closed, consistently
/// oriented, outward).
fn sphere(levels: u32, rot: Quat, centre: Vec3) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut p = vec![Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
    let mut t: Vec<[u32; 3]> = vec![
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ];
    for _ in 0..levels {
        let mut mid = std::collections::HashMap::new();
        let mut m = |a: u32, b: u32, p: &mut Vec<Vec3>| -> u32 {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                p.push((p[a as usize] + p[b as usize]).normalize());
                (p.len() - 1) as u32
            })
        };
        let mut nt = Vec::new();
        for [a, b, c] in t {
            let (ab, bc, ca) = (m(a, b, &mut p), m(b, c, &mut p), m(c, a, &mut p));
            nt.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        t = nt;
    }
    (p.into_iter().map(|x| rot * x + centre).collect(), t)
}

fn cube(rot: Quat) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let s = cornell::cornell_box();
    let m = &s.objects[5].mesh; // the small box: closed
    (
        m.positions.iter().map(|&p| rot * p).collect(),
        m.triangles.clone(),
    )
}

fn cornell_mesh() -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let s = cornell::cornell_box();
    let m = prt_scene::TriangleMesh::concat(s.objects.iter().map(|o| &o.mesh));
    (m.positions, m.triangles)
}

fn whole(res: u32) -> IFieldConfig {
    IFieldConfig { res, slices: None }
}

fn all_lines(b: &IFieldBake) -> Vec<LineCoord> {
    let mut v = Vec::new();
    for s in &b.space.slabs {
        for j in 0..s.n[1] {
            for i in 0..s.n[0] {
                for m in 0..s.n[1] {
                    for k in 0..s.n[0] {
                        v.push(LineCoord {
                            family: s.axis,
                            i,
                            j,
                            k,
                            m,
                        });
                    }
                }
            }
        }
    }
    v
}

/// Every line's scan-converted crossings (triangle, T, facing) equal brute force, and the
/// stored runs decode to the same triangle sequences.
fn check_against_brute_force(positions: &[Vec3], triangles: &[[u32; 3]], res: u32) -> usize {
    let b = bake(positions, triangles, &whole(res), &|_, _| {}).unwrap();
    b.validate().unwrap();
    let tris = quantised_triangles(&b.space, positions, triangles).unwrap();
    let field = IntersectionField::new(&b, positions, triangles).unwrap();
    let mut n_crossings = 0;
    type SliceLines = Vec<Vec<prt_ifield::Crossing>>;
    let mut slice_cache: Option<((u8, u32, u32), SliceLines)> = None;
    for l in all_lines(&b) {
        let key = (l.family, l.i, l.j);
        if slice_cache.as_ref().map(|c| c.0) != Some(key) {
            slice_cache = Some((key, scan_slice(&b.space, &tris, l.family, l.i, l.j)));
        }
        let slab = &b.space.slabs[l.family as usize];
        let scanned = &slice_cache.as_ref().unwrap().1[(l.m * slab.n[0] + l.k) as usize];
        let brute = reference::line_crossings(&b.space, &tris, &l);
        assert_eq!(scanned, &brute, "line {l:?}");
        let ids: Vec<u32> = brute.iter().map(|c| c.triangle).collect();
        assert_eq!(b.line(&l).unwrap(), ids, "decoded line {l:?}");
        assert_eq!(field.line(&l), &ids[..], "indexed line {l:?}");
        n_crossings += ids.len();
    }
    n_crossings
}

#[test]
fn scan_conversion_equals_brute_force_on_the_cornell_box() {
    // Axis-aligned walls and grid samples on their edges: the tie rule at work.
    let (p, t) = cornell_mesh();
    let n = check_against_brute_force(&p, &t, 10);
    assert!(n > 1000, "only {n} crossings");
}

#[test]
fn scan_conversion_equals_brute_force_on_spheres() {
    let (p, t) = sphere(
        2,
        Quat::from_euler(glam::EulerRot::XYZ, 0.3, 0.7, 0.1),
        Vec3::ZERO,
    );
    assert!(check_against_brute_force(&p, &t, 9) > 1000);
    // Unrotated: vertices and edges on grid lines.
    let (p, t) = sphere(1, Quat::IDENTITY, Vec3::new(0.25, 0.0, 0.0));
    check_against_brute_force(&p, &t, 8);
}

/// Closed meshes: every line crosses an even number of times, alternating front and back
/// in ascending T (starting with a front face: the line enters from outside).
fn check_parity(positions: &[Vec3], triangles: &[[u32; 3]], res: u32) {
    let b = bake(positions, triangles, &whole(res), &|_, _| {}).unwrap();
    let tris = quantised_triangles(&b.space, positions, triangles).unwrap();
    let mut crossed = 0;
    for f in 0..3u8 {
        let s = b.space.slabs[f as usize];
        for j in 0..s.n[1] {
            for i in 0..s.n[0] {
                for line in scan_slice(&b.space, &tris, f, i, j) {
                    assert_eq!(line.len() % 2, 0, "odd count {line:?}");
                    for (q, c) in line.iter().enumerate() {
                        assert_eq!(c.front, q % 2 == 0, "facing does not alternate: {line:?}");
                    }
                    crossed += usize::from(!line.is_empty());
                }
            }
        }
    }
    assert!(crossed > 100, "only {crossed} lines cross the mesh");
}

#[test]
fn closed_meshes_give_even_alternating_crossings() {
    check_parity(
        &sphere(2, Quat::IDENTITY, Vec3::ZERO).0,
        &sphere(2, Quat::IDENTITY, Vec3::ZERO).1,
        12,
    );
    let r = Quat::from_euler(glam::EulerRot::YXZ, 0.4, -0.9, 0.2);
    let (p, t) = sphere(3, r, Vec3::new(0.1, 0.2, -0.3));
    check_parity(&p, &t, 10);
    let (p, t) = cube(Quat::IDENTITY);
    check_parity(&p, &t, 14);
    let (p, t) = cube(r);
    check_parity(&p, &t, 11);
}

#[test]
fn shards_merge_into_the_whole_bake() {
    let (p, t) = cornell_mesh();
    let w = bake(&p, &t, &whole(9), &|_, _| {}).unwrap();
    let n = w.space.n_slices();
    let cuts = [0, n / 3, n / 2 + 1, n];
    let shards: Vec<IFieldBake> = cuts
        .windows(2)
        .rev()
        .map(|c| {
            bake(
                &p,
                &t,
                &IFieldConfig {
                    res: 9,
                    slices: Some(c[0]..c[1]),
                },
                &|_, _| {},
            )
            .unwrap()
        })
        .collect();
    for s in &shards {
        s.validate().unwrap();
    }
    assert_eq!(merge_shards(shards.clone()).unwrap(), w);
    assert!(
        merge_shards(shards[..2].to_vec()).is_err(),
        "a missing shard must be refused"
    );
    let mut dup = shards.clone();
    dup.push(shards[0].clone());
    assert!(
        merge_shards(dup).is_err(),
        "a doubled shard must be refused"
    );
}

#[test]
fn bake_does_not_depend_on_the_thread_count() {
    let (p, t) = sphere(2, Quat::from_rotation_y(0.3), Vec3::ZERO);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| bake(&p, &t, &whole(12), &|_, _| {}).unwrap())
    };
    assert_eq!(run(1), run(3));
}

#[test]
fn compressed_is_smaller_than_raw_and_the_index_refuses_bad_bakes() {
    let (p, t) = cornell_mesh();
    let b = bake(&p, &t, &whole(16), &|_, _| {}).unwrap();
    let m = b.memory();
    assert_eq!(m.n_lines, b.space.n_lines());
    assert!(m.compressed_bytes < m.raw_bytes, "{m:?}");
    println!(
        "cornell res 16: {} lines, {} records, raw {} B, compressed {} B ({:.1} %)",
        m.n_lines,
        m.n_records,
        m.raw_bytes,
        m.compressed_bytes,
        100.0 * m.ratio()
    );
    let mut bad = b.clone();
    bad.runs[3] += 1 << 16;
    assert!(bad.validate().is_err());
    let mut bad = b.clone();
    bad.ids[0] = 10_000;
    assert!(IntersectionField::new(&bad, &p, &t).is_err());
    assert!(IntersectionField::new(&b, &p, &t[1..]).is_err());
}
