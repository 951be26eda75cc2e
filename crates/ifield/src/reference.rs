//! Slow, obvious references: every triangle against one line with the exact test.

use crate::exact::{P3, crossing, line_parameter};
use crate::scan::Crossing;
use crate::space::{LineCoord, LineSpace};

/// The sorted crossings of line `l` with every triangle of `tris` (quantised), by testing
/// each triangle: no projection, no bounding boxes, no slices.
pub fn line_crossings(space: &LineSpace, tris: &[[P3; 3]], l: &LineCoord) -> Vec<Crossing> {
    let (e, g) = space.endpoints(l);
    let [a, u, v] = space.slabs[l.family as usize].axes();
    let mut out: Vec<Crossing> = tris
        .iter()
        .enumerate()
        .filter_map(|(ti, t)| {
            crossing(e, g, t, u, v).map(|s| Crossing {
                triangle: ti as u32,
                t: line_parameter(e, g, t, a),
                front: s < 0,
            })
        })
        .collect();
    out.sort_by(|x, y| x.t.total_cmp(&y.t).then(x.triangle.cmp(&y.triangle)));
    out
}
