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
//!
//! The order is a Z-order curve in six dimensions, position and normal together: on
//! `bunny00` with 63 fitted spheres a receiver keeps 21.1 spheres on average, a block of
//! 16 receivers 47.8 in file order, 31.2 sorted by the normal's cube face and then by a
//! position Morton code (this function's order until round 8), and 28.6 in this order.

use glam::Vec3;

/// A permutation of `0..positions.len()`: receivers sorted by the 6D Morton (Z-order) code
/// of their position in the bounding box (divided by the box's longest side, so that
/// lengths keep their ratios) and their normal (`(n + 1) / 2` per axis), 10 bits per
/// dimension, the six interleaved (x, y, z of the position, then of the normal, from the
/// lowest bit). Ties keep their input order; deterministic.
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
    let extent = (hi - lo).max_element().max(f32::MIN_POSITIVE);
    let quantise = |v: f32| (v.clamp(0.0, 1.0) * 1023.0) as u32;
    let mut keyed: Vec<(u64, u32)> = positions
        .iter()
        .zip(normals)
        .enumerate()
        .map(|(i, (&p, &n))| {
            let q = if p.is_finite() {
                (p - lo) / extent
            } else {
                Vec3::ZERO
            };
            let m = if n.is_finite() {
                (n + Vec3::ONE) * 0.5
            } else {
                Vec3::splat(0.5)
            };
            let dims = [q.x, q.y, q.z, m.x, m.y, m.z].map(quantise);
            (morton6(dims), i as u32)
        })
        .collect();
    keyed.sort_by_key(|&(k, i)| (k, i));
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// Interleaves the low 10 bits of the six coordinates (`d[0]` lowest): bit `b` of `d[j]`
/// goes to bit `6b + j`.
fn morton6(d: [u32; 6]) -> u64 {
    let mut code = 0u64;
    for bit in 0..10 {
        for (j, &v) in d.iter().enumerate() {
            code |= (((v >> bit) & 1) as u64) << (6 * bit + j);
        }
    }
    code
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_is_a_permutation_that_separates_opposite_normals() {
        let mut positions = Vec::new();
        let mut normals = Vec::new();
        for i in 0..200 {
            let t = i as f32 * 0.37;
            positions.push(Vec3::new(t.sin(), t.cos(), (2.0 * t).sin()));
            normals.push(if i % 2 == 0 { Vec3::Y } else { -Vec3::Y });
        }
        let order = receiver_order(&positions, &normals);
        let mut seen = order.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..200).collect::<Vec<u32>>());
        // The normal's y is the most significant dimension that differs here (bit 58 of
        // the code): each normal forms one contiguous run.
        let up: Vec<bool> = order.iter().map(|&i| normals[i as usize].y > 0.0).collect();
        let changes = up.windows(2).filter(|w| w[0] != w[1]).count();
        assert_eq!(changes, 1);
    }

    #[test]
    fn morton_code_interleaves_bits() {
        assert_eq!(morton6([1, 0, 0, 0, 0, 0]), 0b000_001);
        assert_eq!(morton6([0, 1, 0, 0, 0, 0]), 0b000_010);
        assert_eq!(morton6([0, 0, 0, 0, 0, 1]), 0b100_000);
        assert_eq!(morton6([3, 0, 0, 0, 0, 0]), 0b000_001_000_001);
        assert_eq!(morton6([1023; 6]), (1u64 << 60) - 1);
    }

    #[test]
    fn non_finite_positions_do_not_panic() {
        let positions = [Vec3::new(f32::NAN, 0.0, 0.0), Vec3::ONE, Vec3::ZERO];
        let normals = [Vec3::Y; 3];
        let order = receiver_order(&positions, &normals);
        assert_eq!(order.len(), 3);
    }
}
