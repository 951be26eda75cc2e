//! A receiver order that keeps each SIMD block of receivers spatially coherent.
//!
//! The frame kernels ([`crate::shade`]) process receivers in blocks of 8 or 16 lanes, and
//! a block skips a sphere only when it is below the tangent plane of *every* lane (and
//! runs HYB's squarings until its slowest lane is done). A mesh's vertex order is whatever
//! its file gives; where neighbouring indices are far apart on the surface, or face
//! different ways, every block sees nearly every sphere. Shading the receivers in the
//! order of [`receiver_order`] (the vertex-buffer reordering a renderer does once per
//! mesh) groups receivers that are close and face alike, so the per-block culling and
//! the squaring counts get close to the per-receiver ones. The shaded values do not
//! change, only which receivers share a block.

use glam::Vec3;

/// A permutation of `0..positions.len()`: receivers sorted by the cube face their normal
/// points to, then by the Morton (Z-order) code of their position in the bounding box
/// (10 bits per axis). Ties keep their input order; deterministic.
pub fn receiver_order(positions: &[Vec3], normals: &[Vec3]) -> Vec<u32> {
    assert_eq!(positions.len(), normals.len(), "one normal per receiver");
    assert!(
        positions.len() <= u32::MAX as usize,
        "at most 2³² receivers"
    );
    let (lo, hi) = positions.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &p| {
            if p.is_finite() {
                (lo.min(p), hi.max(p))
            } else {
                (lo, hi)
            }
        },
    );
    let scale = (hi - lo).max(Vec3::splat(f32::MIN_POSITIVE)).recip() * 1023.0;
    let mut keyed: Vec<(u64, u32)> = positions
        .iter()
        .zip(normals)
        .enumerate()
        .map(|(i, (&p, &n))| {
            let q = if p.is_finite() {
                ((p - lo) * scale).clamp(Vec3::ZERO, Vec3::splat(1023.0))
            } else {
                Vec3::ZERO
            };
            let code = morton3(q.x as u32, q.y as u32, q.z as u32);
            ((normal_face(n) << 30) | code, i as u32)
        })
        .collect();
    keyed.sort_by_key(|&(k, i)| (k, i));
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// The cube face (0..6) the normal points to: its largest axis and that axis's sign.
fn normal_face(n: Vec3) -> u64 {
    let a = n.abs();
    let (axis, sign) = if a.x >= a.y && a.x >= a.z {
        (0, n.x < 0.0)
    } else if a.y >= a.z {
        (1, n.y < 0.0)
    } else {
        (2, n.z < 0.0)
    };
    2 * axis + sign as u64
}

/// Interleaves the low 10 bits of `x`, `y`, `z` (x lowest).
fn morton3(x: u32, y: u32, z: u32) -> u64 {
    let mut code = 0u64;
    for bit in 0..10 {
        code |= (((x >> bit) & 1) as u64) << (3 * bit);
        code |= (((y >> bit) & 1) as u64) << (3 * bit + 1);
        code |= (((z >> bit) & 1) as u64) << (3 * bit + 2);
    }
    code
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_is_a_permutation_grouped_by_normal_face() {
        let mut positions = Vec::new();
        let mut normals = Vec::new();
        for i in 0..200 {
            let t = i as f32 * 0.37;
            positions.push(Vec3::new(t.sin(), t.cos(), (2.0 * t).sin()));
            normals.push(if i % 2 == 0 { Vec3::Y } else { -Vec3::X });
        }
        let order = receiver_order(&positions, &normals);
        let mut seen = order.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..200).collect::<Vec<u32>>());
        // Each normal face forms one contiguous run.
        let faces: Vec<u64> = order
            .iter()
            .map(|&i| normal_face(normals[i as usize]))
            .collect();
        let changes = faces.windows(2).filter(|w| w[0] != w[1]).count();
        assert_eq!(changes, 1);
    }

    #[test]
    fn morton_code_interleaves_bits() {
        assert_eq!(morton3(1, 0, 0), 0b001);
        assert_eq!(morton3(0, 1, 0), 0b010);
        assert_eq!(morton3(0, 0, 1), 0b100);
        assert_eq!(morton3(3, 0, 0), 0b001_001);
        assert_eq!(morton3(1023, 1023, 1023), (1u64 << 30) - 1);
    }

    #[test]
    fn non_finite_positions_do_not_panic() {
        let positions = [Vec3::new(f32::NAN, 0.0, 0.0), Vec3::ONE, Vec3::ZERO];
        let normals = [Vec3::Y; 3];
        let order = receiver_order(&positions, &normals);
        assert_eq!(order.len(), 3);
    }
}
