//! Two-step scan conversion of one slice (the pencil of lines through one sample `E` of the
//! first plane), after the slides' "object space → screen space → line space".
//!
//! Step 1 (object → screen): every triangle is projected centrally from `E` onto the second
//! plane (all vertices lie beyond the first plane, so the projection is a proper perspective
//! one) and rasterised on that plane's grid: the projected bounding box, widened by one
//! sample to stay conservative under rounding, bounds the candidate samples, and each
//! candidate is decided by the exact, tie-broken edge functions of [`crate::exact`]. Along a
//! row the edge functions grow by the exact constant `h·c_u`, so each sample costs three
//! `i128` additions. Every covered sample is kept (an A-buffer, not a z-buffer).
//!
//! Step 2 (screen → line space): each covered sample `(k, m)` is the line `E → G(k, m)`; its
//! exact parameter `T` on the triangle's plane is computed ([`crate::exact::line_parameter`]),
//! then each line's fragments are sorted by `(T, triangle)`.

use crate::exact::{P3, edge_coefficients, line_parameter, perturbed_sign};
use crate::space::LineSpace;

/// One crossing of one line: the triangle, its parameter along the line and its facing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crossing {
    /// Triangle index in the mesh.
    pub triangle: u32,
    /// Line parameter (0 on plane α₀, 1 on α₁).
    pub t: f64,
    /// The line (from α₀ to α₁) enters the triangle's front face.
    pub front: bool,
}

/// The sorted crossings of every line of slice `(family, i, j)`: `lines[m·n_u + k]`.
pub fn scan_slice(
    space: &LineSpace,
    tris: &[[P3; 3]],
    family: u8,
    i: u32,
    j: u32,
) -> Vec<Vec<Crossing>> {
    let slab = &space.slabs[family as usize];
    let [a, u, v] = slab.axes();
    let e = slab.point(0, i, j);
    let (nu, nv) = (slab.n[0] as i64, slab.n[1] as i64);
    let h = slab.step;
    let g00 = slab.point(1, 0, 0);
    let depth = (slab.planes[1] - slab.planes[0]) as f64;
    let mut frags: Vec<(u32, f64, u32, bool)> = Vec::new();
    for (ti, t) in tris.iter().enumerate() {
        // Step 1: project from E onto plane α₁, bound in grid coordinates.
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in t {
            let s = depth / (p[a] - e[a]) as f64;
            let pu = e[u] as f64 + s * (p[u] - e[u]) as f64;
            let pv = e[v] as f64 + s * (p[v] - e[v]) as f64;
            let gx = (pu - slab.lo[0] as f64) / h as f64 - 0.5;
            let gy = (pv - slab.lo[1] as f64) / h as f64 - 0.5;
            x0 = x0.min(gx);
            x1 = x1.max(gx);
            y0 = y0.min(gy);
            y1 = y1.max(gy);
        }
        let k0 = ((x0.floor() as i64) - 1).max(0);
        let k1 = ((x1.ceil() as i64) + 1).min(nu - 1);
        let m0 = ((y0.floor() as i64) - 1).max(0);
        let m1 = ((y1.ceil() as i64) + 1).min(nv - 1);
        if k0 > k1 || m0 > m1 {
            continue;
        }
        let c = [
            edge_coefficients(e, t[0], t[1]),
            edge_coefficients(e, t[1], t[2]),
            edge_coefficients(e, t[2], t[0]),
        ];
        // f(G) = c·(G − E); G(k, m) = G(0, 0) + h·(k ê_u + m ê_v).
        let d00 = [g00[0] - e[0], g00[1] - e[1], g00[2] - e[2]];
        let f00 =
            |c: &[i128; 3]| c[0] * d00[0] as i128 + c[1] * d00[1] as i128 + c[2] * d00[2] as i128;
        let base = [f00(&c[0]), f00(&c[1]), f00(&c[2])];
        let du = [
            c[0][u] * h as i128,
            c[1][u] * h as i128,
            c[2][u] * h as i128,
        ];
        let dv = [
            c[0][v] * h as i128,
            c[1][v] * h as i128,
            c[2][v] * h as i128,
        ];
        for m in m0..=m1 {
            let mut f = [0i128; 3];
            for q in 0..3 {
                f[q] = base[q] + dv[q] * m as i128 + du[q] * k0 as i128;
            }
            for k in k0..=k1 {
                let s0 = perturbed_sign(f[0], &c[0], u, v);
                let s1 = perturbed_sign(f[1], &c[1], u, v);
                let s2 = perturbed_sign(f[2], &c[2], u, v);
                if s0 != 0 && s0 == s1 && s1 == s2 {
                    // Step 2: the exact line parameter of this fragment.
                    let g = slab.point(1, k as u32, m as u32);
                    let tt = line_parameter(e, g, t, a);
                    frags.push(((m * nu + k) as u32, tt, ti as u32, s0 < 0));
                }
                for q in 0..3 {
                    f[q] += du[q];
                }
            }
        }
    }
    frags.sort_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)).then(x.2.cmp(&y.2)));
    let mut lines = vec![Vec::new(); (nu * nv) as usize];
    for (l, t, tri, front) in frags {
        lines[l as usize].push(Crossing {
            triangle: tri,
            t,
            front,
        });
    }
    lines
}
