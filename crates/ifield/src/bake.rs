//! The bake: scan-convert every slice (in parallel, deterministic) and run-length encode it.

use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};

use glam::Vec3;
use rayon::prelude::*;

use crate::exact::P3;
use crate::scan::scan_slice;
use crate::space::{LineSpace, SpaceError};
use crate::store::{IFieldBake, StoreError, encode_slice};

/// Settings of [`bake`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct IFieldConfig {
    /// Samples along the largest plane side (see [`crate::space`]).
    pub res: u32,
    /// The slices to bake (a shard); `None` for all.
    pub slices: Option<Range<u64>>,
}

/// Why a bake failed.
#[derive(Debug, thiserror::Error)]
pub enum BakeError {
    /// The mesh is empty, malformed or out of range.
    #[error("invalid mesh: {0}")]
    Mesh(String),
    /// The line space could not be made.
    #[error(transparent)]
    Space(#[from] SpaceError),
    /// The result could not be encoded.
    #[error(transparent)]
    Store(#[from] StoreError),
}

/// Lines of the default field: 2²² ≈ 4.2M, 1/22 of the published 93M (76×127 samples per
/// plane), so that a default bake takes about a second and ~10 MB on this project's 2-core
/// machine; the Cornell box gets res 34 (34×34 samples per plane), whose corner-refined
/// mismatch is below the 1 % target.
pub const DEFAULT_LINES: u64 = 1 << 22;

/// The default resolution for a scene of box `[lo, hi]`: the largest `res` whose field has
/// at most [`DEFAULT_LINES`] lines. The planes' grids then follow the scene's aspect ratio,
/// as the published 76×127 did (a flat or long scene gets more samples along its long
/// side, fewer across), and every scene gets about the same memory.
pub fn default_res(lo: Vec3, hi: Vec3) -> u32 {
    let lines = |res: u32| LineSpace::new(lo, hi, res).map_or(u64::MAX, |s| s.n_lines());
    let (mut a, mut b) = (1u32, crate::space::MAX_RES);
    if lines(a) > DEFAULT_LINES {
        return a;
    }
    while a < b {
        let mid = (a + b).div_ceil(2);
        if lines(mid) <= DEFAULT_LINES {
            a = mid;
        } else {
            b = mid - 1;
        }
    }
    a
}

/// The line space a mesh of `positions` is baked in at `res`.
pub fn space_for(positions: &[Vec3], res: u32) -> Result<LineSpace, BakeError> {
    let (lo, hi) = bounds(positions)?;
    Ok(LineSpace::new(lo, hi, res)?)
}

fn bounds(positions: &[Vec3]) -> Result<(Vec3, Vec3), BakeError> {
    if positions.is_empty() {
        return Err(BakeError::Mesh("no vertices".into()));
    }
    if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
        return Err(BakeError::Mesh(format!("vertex {i} is not finite")));
    }
    let lo = positions.iter().fold(Vec3::INFINITY, |a, &p| a.min(p));
    let hi = positions.iter().fold(Vec3::NEG_INFINITY, |a, &p| a.max(p));
    Ok((lo, hi))
}

/// The triangles in integer quanta of `space`.
pub fn quantised_triangles(
    space: &LineSpace,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
) -> Result<Vec<[P3; 3]>, BakeError> {
    let q: Vec<P3> = positions.iter().map(|&p| space.quantise(p)).collect();
    triangles
        .iter()
        .enumerate()
        .map(|(i, t)| {
            if t.iter().any(|&v| v as usize >= q.len()) {
                return Err(BakeError::Mesh(format!(
                    "triangle {i} has an index out of range: {t:?}"
                )));
            }
            Ok([q[t[0] as usize], q[t[1] as usize], q[t[2] as usize]])
        })
        .collect()
}

/// Bakes the intersection field of the mesh `(positions, triangles)`: two-step scan
/// conversion of every slice in `cfg.slices` (parallel over slices with rayon, results in
/// slice order, so the bytes do not depend on the thread count), then run-length encoding.
/// `progress(done, total)` is called as slices finish (from worker threads).
pub fn bake(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    cfg: &IFieldConfig,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<IFieldBake, BakeError> {
    if triangles.len() >= u32::MAX as usize {
        return Err(BakeError::Mesh("more than 2³² − 1 triangles".into()));
    }
    let space = space_for(positions, cfg.res)?;
    let tris = quantised_triangles(&space, positions, triangles)?;
    let all = 0..space.n_slices();
    let range = cfg.slices.clone().unwrap_or(all.clone());
    if range.start > range.end || range.end > all.end {
        return Err(BakeError::Mesh(format!(
            "slice range {range:?} outside 0..{}",
            all.end
        )));
    }
    let total = range.end - range.start;
    let done = AtomicU64::new(0);
    type Chunk = (Vec<u32>, Vec<u32>, Vec<u32>);
    let chunks: Vec<Result<Chunk, StoreError>> = (range.start..range.end)
        .into_par_iter()
        .map(|s| {
            let (f, i, j) = space.slice_coord(s);
            let lines = scan_slice(&space, &tris, f, i, j);
            let mut c: Chunk = (Vec::new(), Vec::new(), Vec::new());
            encode_slice(
                &lines,
                space.slabs[f as usize].n[0] as usize,
                &mut c.0,
                &mut c.1,
                &mut c.2,
            )?;
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
            Ok(c)
        })
        .collect();
    let mut out = IFieldBake {
        space,
        res: cfg.res,
        n_triangles: triangles.len() as u32,
        first_slice: range.start,
        n_slices: total,
        page_runs: Vec::new(),
        runs: Vec::new(),
        ids: Vec::new(),
    };
    for c in chunks {
        let (p, r, i) = c?;
        out.page_runs.extend(p);
        out.runs.extend(r);
        out.ids.extend(i);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_resolution_follows_the_extent_within_the_line_budget() {
        let cube = default_res(Vec3::splat(-1.0), Vec3::splat(1.0));
        let lines = |lo, hi, r| LineSpace::new(lo, hi, r).unwrap().n_lines();
        assert!(lines(Vec3::splat(-1.0), Vec3::splat(1.0), cube) <= DEFAULT_LINES);
        assert!(lines(Vec3::splat(-1.0), Vec3::splat(1.0), cube + 1) > DEFAULT_LINES);
        assert!((30..=40).contains(&cube), "cube res {cube}");
        // A long, flat room: more samples along its length than across.
        let (lo, hi) = (Vec3::new(-4.0, 0.0, -1.0), Vec3::new(4.0, 1.0, 1.0));
        let r = default_res(lo, hi);
        let s = LineSpace::new(lo, hi, r).unwrap();
        assert!(s.n_lines() <= DEFAULT_LINES);
        let y = s.slabs[1]; // planes y = const: axes (z, x)
        assert!(y.n[1] > 2 * y.n[0], "{:?}", y.n);
    }
}
