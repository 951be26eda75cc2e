//! Ground truth for SHEXP by deterministic quadrature (no Monte Carlo noise), with the
//! same band-limited lighting, so that each source of error separates:
//!
//! - [`raytrace_spheres`]: binary visibility against the receiver's *culled and
//!   shrunk* sphere set (exactly the blockers SHEXP sees). SHEXP's difference from it
//!   is SH truncation plus the exponentiation method.
//! - [`raytrace_mesh`]: binary visibility against the true triangle meshes. Its
//!   difference from `raytrace_spheres` is the sphere approximation (and culling).
//! - [`projected_visibility`]: the sphere visibility projected onto `n` bands (and
//!   shaded through `LH` by the caller): SHEXP's difference from it is the
//!   exponentiation alone; its difference from `raytrace_spheres` is SH truncation.
//!
//! # The rules
//!
//! Every seen cap lies in the closed upper hemisphere of the receiver (the cull of
//! [`crate::cull`] keeps only spheres above the tangent plane, shrunk to touch it at
//! most), so the occluded set is the union `U` of the seen caps and
//!
//! - `∫_{S²} V y_i = √(4π) δ_{i0} − ∫_U y_i` ([`projected_visibility`]),
//! - `(1/π) ∫_{H} L V cos = (1/π) ∫_{H} L cos − (1/π) ∫_U L cos` ([`raytrace_spheres`]).
//!
//! `∫_H L cos` uses the product rule [`hemisphere_rule`] about the normal
//! (Gauss–Legendre in `cos θ` on `[0, 1]`, midpoints in `φ`): about the normal the
//! cosine is zonal, so the rule is exact for band-limited `L` once it has more `φ`
//! nodes than `L` has bands and `⌈(n + 1)/2⌉` `cos θ` nodes. `∫_U` is a sum over caps
//! of the cap's own product rule ([`cap_rule`]: Gauss–Legendre in `cos γ` on
//! `[cos α, 1]` about the cap axis, midpoints in `φ`), a node counting only where no
//! earlier cap covers it (so the caps partition `U`). On one cap the integrands are
//! polynomials of degree ≤ n, which these rules integrate exactly: a single cap's
//! projection is its closed-form ZH rotated, to rounding (tested). Where caps overlap
//! the partition is discontinuous on the rule, which converges at first order in the
//! node spacing; [`raytrace_mesh`] (binary visibility of triangles, no closed form) uses
//! the cosine-weighted hemisphere rule with a ray per node and converges the same way.
//! The residual of each truth is estimated by the rule with half the nodes per axis
//! ([`TruthConfig::halved`]): [`crate::ShexpScene::accuracy`] reports it beside each row.

use crate::cull::effective_sphere;
use glam::{Vec2, Vec3};
use prt_accel::Occluder;
use prt_bake::{BakeSettings, Receivers, bake_items, no_progress};
use prt_geom::{Ray, Rng, Sphere};
use prt_sh::{MAX_COEFFS, SQRT_4PI, ShLight, eval_basis, linalg::gauss_legendre, n_coeffs};
use std::f64::consts::PI;

/// Quadrature settings of the ground truth.
#[derive(Clone, Copy, Debug)]
pub struct TruthConfig {
    /// Nodes per rule, about: each rule has `n_z = max(4, ⌈√(n/2)⌉)` nodes in `cos θ`
    /// and `n_φ = 2 n_z` in `φ` (1024 → 23 × 46 = 1058).
    pub n_samples: usize,
    /// Unused by the deterministic rules (kept so that callers' settings stay valid).
    pub seed: u64,
    /// Ray origin offset along the normal, in scene units ([`raytrace_mesh`]).
    pub offset: f32,
}

impl Default for TruthConfig {
    fn default() -> Self {
        TruthConfig {
            n_samples: 1024,
            seed: 7,
            offset: 1e-4,
        }
    }
}

impl TruthConfig {
    /// `(n_z, n_φ)` of every rule.
    pub fn rule_size(&self) -> (usize, usize) {
        let n_z = ((self.n_samples as f64 / 2.0).sqrt().ceil() as usize).max(4);
        (n_z, 2 * n_z)
    }

    /// The same truth with half the nodes per axis (a quarter of the nodes): the
    /// difference of the two estimates bounds the residual of this rule wherever the
    /// rule converges at least at first order.
    pub fn halved(&self) -> TruthConfig {
        let (n_z, _) = self.rule_size();
        let half = (n_z / 2).max(2);
        TruthConfig {
            n_samples: 2 * half * half,
            ..*self
        }
    }
}

/// The spheres receiver `(p, n)` sees after culling, shrink and fade.
fn seen_spheres(p: Vec3, n: Vec3, spheres: &[Sphere]) -> Vec<Sphere> {
    spheres
        .iter()
        .filter_map(|s| {
            effective_sphere(p, n, s.center, s.radius).map(|(c, r)| Sphere {
                center: c,
                radius: r,
            })
        })
        .collect()
}

/// The caps `(axis, cos α)` of the seen spheres, in f64.
fn seen_caps(p: Vec3, n: Vec3, spheres: &[Sphere]) -> Vec<([f64; 3], f64)> {
    seen_spheres(p, n, spheres)
        .iter()
        .map(|s| {
            let v = (s.center - p).as_dvec3();
            let d = v.length();
            if d.is_nan() || d <= 0.0 {
                return (n.as_dvec3().to_array(), 0.0);
            }
            let sin_a = (s.radius as f64 / d).min(1.0);
            ((v / d).to_array(), (1.0 - sin_a * sin_a).max(0.0).sqrt())
        })
        .collect()
}

/// Stratum `s` of a `side × side` grid over [0,1)², jittered (the self-visibility bake
/// samples with it).
pub(crate) fn stratum(s: usize, side: usize, rng: &mut Rng) -> Vec2 {
    let j = rng.uniform_vec2();
    let u = Vec2::new(
        ((s % side) as f32 + j.x) / side as f32,
        ((s / side) as f32 + j.y) / side as f32,
    );
    u.min(Vec2::splat(1.0 - f32::EPSILON))
}

/// The driver settings of a truth: every receiver, the config's node count and offset.
fn settings(config: &TruthConfig, offset: f32) -> BakeSettings {
    BakeSettings {
        n_samples: config.n_samples as u32,
        seed: config.seed,
        ray_offset: offset,
        ..BakeSettings::default()
    }
}

/// Two unit vectors completing the unit `a` to an orthonormal frame, in f64 (Duff et
/// al. 2017, "Building an orthonormal basis, revisited").
fn frame_f64(a: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let sign = 1.0f64.copysign(a[2]);
    let p = -1.0 / (sign + a[2]);
    let q = a[0] * a[1] * p;
    (
        [1.0 + sign * a[0] * a[0] * p, sign * q, -sign * a[0]],
        [q, sign + a[1] * a[1] * p, -a[1]],
    )
}

/// The product rule over the cap `{ω : ω·a ≥ cos α}`: `n_z` Gauss–Legendre nodes in
/// `cos γ ∈ [cos α, 1]` times `n_φ` midpoints in `φ`, as `(direction, solid-angle
/// weight)`. Exact for polynomials of degree `< min(2 n_z, n_φ)` on the sphere.
pub fn cap_rule(axis: [f64; 3], cos_alpha: f64, n_z: usize, n_phi: usize) -> Vec<([f64; 3], f64)> {
    let (t, b) = frame_f64(axis);
    let (xs, ws) = gauss_legendre(n_z);
    let h = 1.0 - cos_alpha;
    let mut out = Vec::with_capacity(n_z * n_phi);
    for (&x, &w) in xs.iter().zip(&ws) {
        let z = cos_alpha + 0.5 * h * (x + 1.0);
        let r = (1.0 - z * z).max(0.0).sqrt();
        let wz = 0.5 * h * w * 2.0 * PI / n_phi as f64;
        for j in 0..n_phi {
            let phi = 2.0 * PI * (j as f64 + 0.5) / n_phi as f64;
            let (c, s) = (r * phi.cos(), r * phi.sin());
            let d = [0, 1, 2].map(|k| c * t[k] + s * b[k] + z * axis[k]);
            out.push((d, wz));
        }
    }
    out
}

/// The cosine-weighted rule over the hemisphere about `n`: the nodes of
/// [`cap_rule`]`(n, 0, …)` with weights `w · cos θ / π` (they sum to 1).
pub fn hemisphere_rule(n: [f64; 3], n_z: usize, n_phi: usize) -> Vec<([f64; 3], f64)> {
    cap_rule(n, 0.0, n_z, n_phi)
        .into_iter()
        .map(|(d, w)| {
            let c = d[0] * n[0] + d[1] * n[1] + d[2] * n[2];
            (d, w * c.max(0.0) / PI)
        })
        .collect()
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Calls `f(direction, solid-angle weight)` on the nodes of the partition of the union
/// of `caps` (each cap's rule, nodes inside an earlier cap skipped).
fn for_each_occluded_node(
    caps: &[([f64; 3], f64)],
    n_z: usize,
    n_phi: usize,
    mut f: impl FnMut([f64; 3], f64),
) {
    for (j, &(a, c)) in caps.iter().enumerate() {
        // The earlier caps that can overlap this one: angle between axes < α_i + α_j.
        let alpha = c.clamp(-1.0, 1.0).acos();
        let earlier: Vec<([f64; 3], f64)> = caps[..j]
            .iter()
            .filter(|(b, cb)| {
                dot(a, *b).clamp(-1.0, 1.0).acos() < alpha + cb.clamp(-1.0, 1.0).acos()
            })
            .copied()
            .collect();
        for (d, w) in cap_rule(a, c, n_z, n_phi) {
            if !earlier.iter().any(|(b, cb)| dot(d, *b) > *cb) {
                f(d, w);
            }
        }
    }
}

/// `(1/π) ∫_H L cos` about `n`, exact for band-limited `L` (see the module notes).
fn unshadowed(lighting: &ShLight, n: Vec3, n_z: usize, n_phi: usize) -> [f64; 3] {
    let mut sum = [0.0f64; 3];
    for (d, w) in hemisphere_rule(n.as_dvec3().to_array(), n_z, n_phi) {
        let l = lighting.eval(d.map(|x| x as f32));
        for c in 0..3 {
            sum[c] += w * l[c] as f64;
        }
    }
    sum
}

/// Exit radiance (albedo 1) with binary visibility against each receiver's culled and
/// shrunk spheres: the exact unshadowed integral minus the caps' union (module notes).
pub fn raytrace_spheres(
    lighting: &ShLight,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    config: &TruthConfig,
) -> Vec<[f32; 3]> {
    let receivers = Receivers::new(positions, normals);
    let (n_z, n_phi) = config.rule_size();
    // The unshadowed part needs only a rule exact for the light's bands.
    let bands = lighting.n_bands().max(1);
    let (u_z, u_phi) = (bands.div_ceil(2) + 1, bands + 2);
    bake_items(&receivers, &settings(config, 0.0), &no_progress, |r, _| {
        let (p, n) = (r.position, r.normal);
        let nd = n.as_dvec3().to_array();
        let mut sum = unshadowed(lighting, n, u_z, u_phi);
        let caps = seen_caps(p, n, spheres);
        for_each_occluded_node(&caps, n_z, n_phi, |d, w| {
            let l = lighting.eval(d.map(|x| x as f32));
            let k = w * dot(d, nd).max(0.0) / PI;
            for c in 0..3 {
                sum[c] -= k * l[c] as f64;
            }
        });
        sum.map(|s| s as f32)
    })
}

/// Exit radiance (albedo 1) with binary visibility against the triangles of `accel`: one
/// ray per node of the cosine-weighted [`hemisphere_rule`].
pub fn raytrace_mesh(
    lighting: &ShLight,
    accel: &dyn Occluder,
    positions: &[Vec3],
    normals: &[Vec3],
    config: &TruthConfig,
) -> Vec<[f32; 3]> {
    let receivers = Receivers::new(positions, normals);
    let (n_z, n_phi) = config.rule_size();
    bake_items(
        &receivers,
        &settings(config, config.offset),
        &no_progress,
        |r, _| {
            let mut sum = [0.0f64; 3];
            for (d, w) in hemisphere_rule(r.normal.as_dvec3().to_array(), n_z, n_phi) {
                let dir = Vec3::from_array(d.map(|x| x as f32));
                if !accel.occluded(&Ray::new(r.origin, dir), f32::INFINITY) {
                    let l = lighting.eval(dir.to_array());
                    for c in 0..3 {
                        sum[c] += w * l[c] as f64;
                    }
                }
            }
            sum.map(|s| s as f32)
        },
    )
}

/// The binary visibility of the caps `(axis, cos α)` projected onto `n_bands` bands by
/// the cap-partition rule with `(n_z, n_φ)` nodes per cap, in f64: exact for one cap.
pub fn project_cap_union(
    n_bands: usize,
    caps: &[([f64; 3], f64)],
    n_z: usize,
    n_phi: usize,
) -> Vec<f64> {
    let nc = n_coeffs(n_bands);
    let mut out = vec![0.0f64; nc];
    out[0] = SQRT_4PI;
    let mut y = [0.0f32; MAX_COEFFS];
    for_each_occluded_node(caps, n_z, n_phi, |d, w| {
        eval_basis(n_bands, d.map(|x| x as f32), &mut y[..nc]);
        for (o, &yi) in out.iter_mut().zip(&y[..nc]) {
            *o -= w * yi as f64;
        }
    });
    out
}

/// The visibility against each receiver's culled spheres, projected onto `n_bands`
/// bands over the whole sphere by [`project_cap_union`] (no samples below the horizon
/// are needed: nothing is occluded there). Returns `n²` coefficients per receiver.
pub fn projected_visibility(
    n_bands: usize,
    positions: &[Vec3],
    normals: &[Vec3],
    spheres: &[Sphere],
    config: &TruthConfig,
) -> Vec<Vec<f32>> {
    let receivers = Receivers::new(positions, normals);
    let (n_z, n_phi) = config.rule_size();
    bake_items(&receivers, &settings(config, 0.0), &no_progress, |r, _| {
        let caps = seen_caps(r.position, r.normal, spheres);
        project_cap_union(n_bands, &caps, n_z, n_phi)
            .into_iter()
            .map(|x| x as f32)
            .collect()
    })
}
