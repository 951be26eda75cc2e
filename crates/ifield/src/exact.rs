//! The exact, watertight line–triangle crossing test shared by the scan conversion and the
//! brute-force reference.
//!
//! Every point is integer quanta (|coordinate| < 2²⁶, see [`crate::space`]), so the edge
//! function of edge `(A, B)` for the line `E → G`,
//!
//! `f_AB(G) = ((A − E) × (B − E)) · (G − E)`,
//!
//! the signed volume that decides on which side of the plane through `E, A, B` the point `G`
//! lies, is computed exactly in `i128` (differences < 2²⁷, cross products < 2⁵⁵, dot
//! products < 2⁸⁴). Seen from the eye `E` it is the edge function of the triangle projected
//! onto the second plane, up to a positive factor: the first step of the scan conversion.
//!
//! Ties (`f = 0`: the line runs exactly through an edge or a vertex) are broken by simulation
//! of simplicity (Edelsbrunner & Mücke 1990): `G` is perturbed by `(ε, ε²)` along the plane
//! axes `(u, v)`, so the sign is that of `f`, else of `∂f/∂G_u = c_u`, else of `c_v`, with
//! `c = (A − E) × (B − E)`. Because `f_BA = −f_AB` exactly, two triangles sharing an edge
//! see opposite signs for every line: a line through a shared edge or vertex of a consistently
//! oriented mesh crosses exactly one of the triangles around it, never none, never two.
//!
//! The line crosses the triangle when the three perturbed signs agree (either facing). The
//! sum of the three edge functions is `n · (G − E)` with `n = (B − A) × (C − A)`, so the common
//! sign is the facing: negative when the line, running from `E` to `G`, enters against the
//! normal (a front face).

/// Integer point in quanta.
pub type P3 = [i64; 3];

#[inline(always)]
fn sub(a: P3, b: P3) -> P3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
fn cross(a: P3, b: P3) -> [i128; 3] {
    let w = |x: i64| x as i128;
    [
        w(a[1]) * w(b[2]) - w(a[2]) * w(b[1]),
        w(a[2]) * w(b[0]) - w(a[0]) * w(b[2]),
        w(a[0]) * w(b[1]) - w(a[1]) * w(b[0]),
    ]
}

#[inline(always)]
fn dot(c: [i128; 3], d: P3) -> i128 {
    c[0] * d[0] as i128 + c[1] * d[1] as i128 + c[2] * d[2] as i128
}

/// The per-eye edge coefficients `c = (A − E) × (B − E)` of one edge: `f(G) = c · (G − E)`.
#[inline]
pub fn edge_coefficients(e: P3, a: P3, b: P3) -> [i128; 3] {
    cross(sub(a, e), sub(b, e))
}

/// The perturbed sign (−1, 0 or 1) of the edge function value `f` with coefficients `c`;
/// `u`, `v` are the plane axes of the family. 0 only for a degenerate edge (`E`, `A`, `B`
/// collinear).
#[inline(always)]
pub fn perturbed_sign(f: i128, c: &[i128; 3], u: usize, v: usize) -> i8 {
    if f != 0 {
        f.signum() as i8
    } else if c[u] != 0 {
        c[u].signum() as i8
    } else {
        c[v].signum() as i8
    }
}

/// Whether the line `E → G` (of a family with plane axes `u`, `v`) crosses triangle `t`, and
/// if so the facing sign (−1: enters the front face, +1: the back face).
pub fn crossing(e: P3, g: P3, t: &[P3; 3], u: usize, v: usize) -> Option<i8> {
    let d = sub(g, e);
    let mut s = [0i8; 3];
    for (k, sk) in s.iter_mut().enumerate() {
        let c = edge_coefficients(e, t[k], t[(k + 1) % 3]);
        *sk = perturbed_sign(dot(c, d), &c, u, v);
    }
    (s[0] != 0 && s[0] == s[1] && s[1] == s[2]).then_some(s[0])
}

/// The parameter `T ∈ [0, 1]` (0 at `E`, 1 at `G`) where the line `E → G` meets the plane of
/// triangle `t`: `T = n·(A − E) / n·(G − E)`, both terms exact, one rounding in the division.
/// A line lying in the triangle's plane (possible only through the tie rule) gets the T of
/// the centroid's α coordinate (`axis`).
pub fn line_parameter(e: P3, g: P3, t: &[P3; 3], axis: usize) -> f64 {
    let n = cross(sub(t[1], t[0]), sub(t[2], t[0]));
    let den = dot(n, sub(g, e));
    if den != 0 {
        dot(n, sub(t[0], e)) as f64 / den as f64
    } else {
        let c = (t[0][axis] + t[1][axis] + t[2][axis]) as f64 / 3.0;
        (c - e[axis] as f64) / (g[axis] - e[axis]) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_through_shared_edge_crosses_exactly_one_triangle() {
        // A square (0,0)-(4,4) at z = 5 split along its diagonal; lines along z from z = 0.
        let q = |x: i64, y: i64| [x, y, 5];
        let a = [q(0, 0), q(4, 0), q(4, 4)];
        let b = [q(0, 0), q(4, 4), q(0, 4)];
        for x in -1..=5 {
            for y in -1..=5 {
                let (e, g) = ([x, y, 0], [x, y, 10]);
                let n = [a, b]
                    .iter()
                    .filter(|t| crossing(e, g, t, 0, 1).is_some())
                    .count();
                let inside = (0..=4).contains(&x) && (0..=4).contains(&y);
                // The closed square [0,4]² under the perturbation (ε, ε²) keeps x = 0 and
                // y = 0 but loses x = 4 and y = 4 (half-open, like a top-left rule).
                let expect = usize::from(inside && x < 4 && y < 4);
                assert_eq!(n, expect, "line at ({x}, {y})");
            }
        }
    }
}
