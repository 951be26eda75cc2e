//! The library half of the `prt shexp` demo: blocker spheres for every object of a scene
//! (a variational fit with an octree fallback for moving objects, one large proxy sphere
//! for a flat static ground), the exposure choice, the ray-cast reference image of a
//! frame with the ground as a blocker, and the summary tables.
//!
//! # The ground as a blocker
//!
//! A receiver at height `h` above an infinite plane sees it as a 90° cap (the lower
//! hemisphere). SHEXP blockers are spheres, so the plane is represented by one sphere of
//! radius `R` tangent to the ground's centre from below ([`ground_proxy`]): a receiver at
//! height `h` above the tangent point sees a cap of half angle `asin(R / (R + h))`, which
//! tends to the plane's 90° as `R → ∞`. [`GROUND_PROXY_RADIUS_REL`] is the radius chosen by
//! measuring both against ray tracing with the ground's triangles as blockers
//! (`tests/ground_proxy.rs`: the near-plane radius 10⁴·s against 2·s, 8·s and no ground).

use glam::Vec3;
use prt_geom::Sphere;
use prt_scene::{AnimatedScene, TriangleMesh, luminance};
use prt_sphereset::{OctreeConfig, VariationalConfig, fit_octree, fit_variational};

use crate::scene::{AccuracyRow, ShadedFrame, ShexpError, ShexpScene};
use crate::truth::{TruthConfig, raytrace_mesh};

/// Radius of the ground's proxy sphere in units of the ground's half side (measured in
/// `tests/ground_proxy.rs`; see the module docs).
pub const GROUND_PROXY_RADIUS_REL: f32 = 1.0e4;

/// The proxy sphere of a flat ground mesh (all vertices at one height): radius
/// `radius_rel ×` its half side, tangent from below at the centre of its box. `None` when
/// the mesh is empty or not flat in y.
pub fn ground_proxy(ground: &TriangleMesh, radius_rel: f32) -> Option<Sphere> {
    let (lo, hi) = ground.bounding_box()?;
    let half = 0.5 * (hi - lo).max_element();
    if hi.y - lo.y > 1e-6 * half.max(1.0) || half <= 0.0 {
        return None;
    }
    let r = radius_rel * half;
    let c = 0.5 * (lo + hi);
    Some(Sphere::new(Vec3::new(c.x, hi.y - r, c.z), r))
}

/// How an object's blocker spheres were obtained.
#[derive(Clone, Debug, PartialEq)]
pub enum BlockerSource {
    /// The variational fit ([`fit_variational`]).
    Variational,
    /// The octree fit, after the variational one failed with this message.
    OctreeFallback(String),
    /// The ground's proxy sphere ([`ground_proxy`]).
    GroundProxy,
}

/// `n` blocker spheres for `mesh`: the variational fit (quick settings), or the octree fit
/// if that fails (e.g. an open mesh such as the teapot).
pub fn fit_blocker_spheres(
    mesh: &TriangleMesh,
    n: usize,
) -> Result<(Vec<Sphere>, BlockerSource), ShexpError> {
    // Fewer iterations and a coarser fitting grid than the defaults: the demo fits every
    // moving object at start-up (sphereset's tests measure E at these settings).
    let config = VariationalConfig {
        n_spheres: n,
        iterations: 12,
        n_surface_samples: 3000,
        grid_resolution: 40,
        cover_resolution: 64,
        ..VariationalConfig::default()
    };
    match fit_variational(mesh, &config, &|_, _| {}) {
        Ok(set) => Ok((set.spheres, BlockerSource::Variational)),
        Err(e) => {
            let set = fit_octree(
                mesh,
                &OctreeConfig {
                    n_spheres: n,
                    ..OctreeConfig::default()
                },
            )
            .map_err(|e2| ShexpError::Options(format!("fitting spheres: {e}; octree: {e2}")))?;
            Ok((set.spheres, BlockerSource::OctreeFallback(e.to_string())))
        }
    }
}

/// Binds blockers to every object of `shexp`'s scene: `n_spheres` fitted spheres to each
/// moving object, and for each flat static object (a ground) its proxy sphere of radius
/// `ground_radius_rel` half sides (none when `ground_radius_rel` is `None`). Returns, per
/// object, its sphere count and source (`None` for objects left without blockers).
pub fn bind_demo_blockers(
    shexp: &mut ShexpScene,
    n_spheres: usize,
    ground_radius_rel: Option<f32>,
) -> Result<Vec<Option<(usize, BlockerSource)>>, ShexpError> {
    let objects = shexp.scene().objects.clone();
    let mut out = Vec::with_capacity(objects.len());
    for (i, o) in objects.iter().enumerate() {
        if o.motion.is_static() {
            let proxy = ground_radius_rel.and_then(|r| ground_proxy(&o.mesh, r));
            if let Some(s) = proxy {
                shexp.bind_spheres(i, &[s])?;
                out.push(Some((1, BlockerSource::GroundProxy)));
            } else {
                out.push(None);
            }
            continue;
        }
        let (spheres, source) = fit_blocker_spheres(&o.mesh, n_spheres)?;
        shexp.bind_spheres(i, &spheres)?;
        out.push(Some((spheres.len(), source)));
    }
    Ok(out)
}

/// Exposure in stops that maps the 95th percentile of the luminance of `colors` to 0.9.
pub fn auto_exposure(colors: &[[f32; 3]]) -> f32 {
    let mut lum: Vec<f32> = colors.iter().map(|c| luminance(*c)).collect();
    lum.sort_by(f32::total_cmp);
    let p95 = lum.get(lum.len() * 95 / 100).copied().unwrap_or(1.0);
    (0.9 / p95.max(1e-6)).log2()
}

/// Ray-cast exit radiance (albedo 1) at every vertex of `frame`, in object order: rays
/// against the triangles of every posed object that has blockers bound (so the ground,
/// when its proxy is bound, blocks too), under `shexp`'s windowed light on `n_bands`.
pub fn raytrace_frame(
    shexp: &ShexpScene,
    frame: &ShadedFrame,
    n_bands: usize,
    n_samples: usize,
) -> Result<Vec<[f32; 3]>, ShexpError> {
    let ctx = shexp.context(n_bands)?;
    let scene = shexp.scene();
    let mut blockers = TriangleMesh::default();
    for (i, (o, p)) in scene.objects.iter().zip(&frame.meshes).enumerate() {
        if frame.owners.contains(&i) {
            blockers.append(&p.to_mesh(&o.mesh));
        }
    }
    let positions: Vec<Vec3> = frame
        .meshes
        .iter()
        .flat_map(|m| m.positions.iter().copied())
        .collect();
    let normals: Vec<Vec3> = frame
        .meshes
        .iter()
        .flat_map(|m| m.normals.iter().copied())
        .collect();
    let accel = prt_accel::Bvh::build(
        &prt_accel::Geometry {
            positions: &blockers.positions,
            triangles: &blockers.triangles,
            spheres: &[],
        },
        prt_accel::Backend::Obvhs,
    )
    .map_err(|e| ShexpError::Accel(e.to_string()))?;
    let config = TruthConfig {
        n_samples,
        offset: TriangleMesh {
            positions: positions.clone(),
            ..TriangleMesh::default()
        }
        .ray_offset(),
        ..TruthConfig::default()
    };
    Ok(raytrace_mesh(
        &ctx.lighting,
        &accel,
        &positions,
        &normals,
        &config,
    ))
}

/// The relative RMS luminance error `√mean((a−b)²) / mean(b)` of `a` against `b`.
pub fn rel_rms(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    let lum = |c: [f32; 3]| f64::from(luminance(c));
    let n = b.len().max(1) as f64;
    let mean_b = b.iter().map(|&x| lum(x)).sum::<f64>() / n;
    let mse = a
        .iter()
        .zip(b)
        .map(|(&x, &y)| (lum(x) - lum(y)).powi(2))
        .sum::<f64>()
        / n;
    mse.sqrt() / mean_b.max(f64::MIN_POSITIVE)
}

/// What `summary.md` of `prt shexp` reports.
#[derive(Clone, Debug)]
pub struct DemoSummary {
    /// Scene name, e.g. `MovingObjects`.
    pub scene: String,
    /// SH bands.
    pub n_bands: usize,
    /// The frames' method label, with `+ hierarchy` / `+ self-visibility` suffixes.
    pub method: String,
    /// Where the environment came from.
    pub environment: String,
    /// Object names.
    pub objects: Vec<String>,
    /// Receivers shaded per frame.
    pub n_receivers: usize,
    /// Blocker spheres (the ground's proxy included).
    pub n_spheres: usize,
    /// Spheres asked per moving object.
    pub spheres_asked: usize,
    /// Whether the ground blocks (its proxy sphere is bound).
    pub ground_blocks: bool,
    /// Setup seconds.
    pub setup_s: f64,
    /// Per-frame shading milliseconds.
    pub shade_ms: Vec<f64>,
    /// Rayon threads.
    pub threads: usize,
    /// Receivers and rays of the ground truth.
    pub truth_receivers: usize,
    /// Rays per receiver of the ground truth.
    pub truth_samples: usize,
    /// `(frame, row)` of every accuracy measurement.
    pub accuracy: Vec<(usize, AccuracyRow)>,
    /// Error of the side-by-side strip's frame, `(frame, HYB vs ray tracing, products vs
    /// ray tracing)`, over every vertex.
    pub strip: Option<(usize, f64, f64)>,
}

impl DemoSummary {
    /// `accuracy.csv`: one row per frame and method.
    pub fn accuracy_csv(&self) -> String {
        let mut s = String::from(
            "frame,method,rel_rms_vs_mesh,rel_rms_vs_spheres,mean_ratio_vs_mesh,\
             noise_vs_mesh,noise_vs_spheres,receivers\n",
        );
        for (f, r) in &self.accuracy {
            s.push_str(&format!(
                "{f},{},{:.4},{:.4},{:.4},{:.4},{:.4},{}\n",
                r.method,
                r.rel_rms_vs_mesh,
                r.rel_rms_vs_spheres,
                r.mean_ratio_vs_mesh,
                r.noise_vs_mesh,
                r.noise_vs_spheres,
                r.n_receivers
            ));
        }
        s
    }

    /// `summary.md` (starts with `# prt shexp`).
    pub fn markdown(&self) -> String {
        let mut t = self.shade_ms.clone();
        t.sort_by(f64::total_cmp);
        let median = t.get(t.len() / 2).copied().unwrap_or(0.0);
        let ground = if self.ground_blocks {
            "the ground blocks through one proxy sphere tangent below it (a receiver above it sees \
             a cap of almost 90°), and the ray-cast truth includes its triangles"
        } else {
            "static objects such as the ground are receivers only"
        };
        let mut s = format!(
            "# prt shexp: {}, {} bands, method {}\n\n\
             - environment: {}\n- objects: {}\n- receivers (vertices of every object): {}\n\
             - blocker spheres: {} ({} asked per moving object{})\n\
             - setup (load, SH projection, sphere fitting and binding): {:.2} s\n\
             - shading: median {median:.2} ms per frame ({:.1} frames/s, {} threads), {} frames\n\n\
             ## Accuracy against ray-cast ground truth\n\n\
             Relative RMS error of the per-vertex luminance (√mean((a−b)²) / mean(b)) over {} \
             receivers (every k-th vertex), each truth a deterministic quadrature of about {} nodes \
             per receiver (no Monte Carlo noise; the `noise` columns are the change from a rule with \
             half the nodes per axis), same windowed SH lighting; `vs mesh` casts rays against the true \
             triangles of the moving objects ({ground}), `vs spheres` against each receiver's culled and \
             shrunk spheres, so their gap is the sphere approximation and the rest is SH truncation and \
             exponentiation (`sh-truncation` shades the ray-cast sphere visibility projected on {} bands).\n\n\
             | frame | method | rel. RMS vs mesh | rel. RMS vs spheres | mean ratio vs mesh | noise vs mesh | noise vs spheres |\n\
             |---|---|---|---|---|---|---|\n",
            self.scene,
            self.n_bands,
            self.method,
            self.environment,
            self.objects.join(", "),
            self.n_receivers,
            self.n_spheres,
            self.spheres_asked,
            if self.ground_blocks {
                ", plus the ground's proxy"
            } else {
                ""
            },
            self.setup_s,
            1e3 / median.max(1e-9),
            self.threads,
            self.shade_ms.len(),
            self.accuracy
                .first()
                .map_or(self.truth_receivers, |(_, r)| r.n_receivers),
            self.truth_samples,
            self.n_bands,
        );
        for (f, r) in &self.accuracy {
            s.push_str(&format!(
                "| {f} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} |\n",
                r.method,
                r.rel_rms_vs_mesh,
                r.rel_rms_vs_spheres,
                r.mean_ratio_vs_mesh,
                r.noise_vs_mesh,
                r.noise_vs_spheres
            ));
        }
        if let Some((f, hyb, prod)) = self.strip {
            s.push_str(&format!(
                "\n## Side by side (`strip.png`, frame {f})\n\n\
                 HYB, per-blocker products and ray tracing (every vertex, the ground blocking), then \
                 |HYB − ray tracing| ×4. Relative RMS over every vertex: HYB {hyb:.4}, products {prod:.4}.\n"
            ));
        }
        s
    }
}

/// The bounding box of `scene`'s moving objects at `frame` with a 10 % margin, for a camera.
pub fn framing_bounds(frame: &ShadedFrame, scene: &AnimatedScene) -> (Vec3, Vec3) {
    let (lo, hi) = frame
        .moving_bounds(scene)
        .unwrap_or((-Vec3::ONE, Vec3::ONE));
    (lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo))
}

/// A Phong-glossy object of the demo: `(1 − k_s)·ρ·diffuse + k_s·glossy` at its vertices,
/// the glossy term from the product-free cube map of the lobe times the lighting per
/// exponent ([`crate::lighting::GlossyCubeMap`], dissertation §3.6.3, eq. 3.49) looked up at
/// the reflected view direction, with the same SH visibility as the diffuse term.
#[derive(Debug)]
pub struct GlossyObject {
    /// Object index.
    pub object: usize,
    /// Specular weight `k_s` in `[0, 1]`.
    pub specular: f32,
    map: crate::lighting::GlossyCubeMap,
}

impl GlossyObject {
    /// Object `object` of `shexp` with Phong exponent `exponent` on `n_bands`.
    pub fn new(
        shexp: &ShexpScene,
        n_bands: usize,
        object: usize,
        exponent: f32,
        specular: f32,
    ) -> Result<Self, ShexpError> {
        let ctx = shexp.context(n_bands)?;
        Ok(GlossyObject {
            object,
            specular: specular.clamp(0.0, 1.0),
            map: crate::lighting::GlossyCubeMap::for_frame(ctx, exponent),
        })
    }

    /// The Phong exponent.
    pub fn exponent(&self) -> f32 {
        self.map.exponent()
    }
}

/// Every vertex's colour at `frame` in object order: the diffuse radiance times `albedo`,
/// and for `glossy` (seen from `eye`) its mix with the glossy term. `method` must be a
/// visibility method (the glossy object keeps its diffuse colour otherwise).
pub fn vertex_colors(
    shexp: &ShexpScene,
    frame: &ShadedFrame,
    options: &crate::ShadeOptions,
    albedo: f32,
    glossy: Option<(&GlossyObject, Vec3)>,
) -> Result<Vec<[f32; 3]>, ShexpError> {
    let mut per_object: Vec<Vec<[f32; 3]>> = frame
        .radiance
        .iter()
        .map(|r| r.iter().map(|c| c.map(|x| (x * albedo).max(0.0))).collect())
        .collect();
    if let Some((g, eye)) = glossy
        && let crate::ShadeMethod::Visibility(method) = options.method
        && let Some(mesh) = frame.meshes.get(g.object)
    {
        let ctx = shexp.context(options.n_bands)?;
        let n = mesh.positions.len();
        let (mut diffuse, mut spec) = (vec![[0.0f32; 3]; n], vec![[0.0f32; 3]; n]);
        crate::glossy::shade_glossy(
            ctx,
            method,
            &g.map,
            eye,
            &mesh.positions,
            &mesh.normals,
            &frame.spheres,
            None,
            &mut diffuse,
            &mut spec,
        );
        let ks = g.specular;
        per_object[g.object] = diffuse
            .iter()
            .zip(&spec)
            .map(|(d, s)| {
                std::array::from_fn(|c| ((1.0 - ks) * albedo * d[c] + ks * s[c]).max(0.0))
            })
            .collect();
    }
    Ok(per_object.into_iter().flatten().collect())
}

/// The panels of the demo's side-by-side strip at frame 0 ([`strip`]).
#[derive(Debug)]
pub struct Strip {
    /// The frame shaded by the frames' method (its meshes are what to rasterize).
    pub frame: ShadedFrame,
    /// Vertex colours: the frames' method, per-blocker products, ray tracing (the ground
    /// blocking, [`raytrace_frame`]), and `4 |method − ray tracing|`.
    pub panels: [Vec<[f32; 3]>; 4],
    /// Relative RMS luminance error against ray tracing of the method and of products.
    pub rel_rms: [f64; 2],
}

/// [`Strip`] at time 0: `options`' method and products (no hierarchy) through
/// [`vertex_colors`], and ray tracing with `n_samples` rays per vertex.
pub fn strip(
    shexp: &ShexpScene,
    options: &crate::ShadeOptions,
    albedo: f32,
    glossy: Option<(&GlossyObject, Vec3)>,
    n_samples: usize,
) -> Result<Strip, ShexpError> {
    let products = crate::ShadeOptions {
        method: crate::ShadeMethod::Visibility(crate::VisibilityMethod::Products),
        hierarchy: false,
        ..*options
    };
    let frame = shexp.shade(0.0, options)?;
    let ours = vertex_colors(shexp, &frame, options, albedo, glossy)?;
    let prod_frame = shexp.shade(0.0, &products)?;
    let prod = vertex_colors(shexp, &prod_frame, &products, albedo, glossy)?;
    let truth: Vec<[f32; 3]> = raytrace_frame(shexp, &frame, options.n_bands, n_samples)?
        .iter()
        .map(|c| c.map(|x| (x * albedo).max(0.0)))
        .collect();
    let error: Vec<[f32; 3]> = ours
        .iter()
        .zip(&truth)
        .map(|(a, b)| std::array::from_fn(|c| 4.0 * (a[c] - b[c]).abs()))
        .collect();
    let rel_rms = [rel_rms(&ours, &truth), rel_rms(&prod, &truth)];
    Ok(Strip {
        frame,
        panels: [ours, prod, truth, error],
        rel_rms,
    })
}

/// Images of one height side by side, left to right (an empty image for none).
pub fn side_by_side(panels: &[prt_scene::RgbImage]) -> prt_scene::RgbImage {
    let height = panels.iter().map(|p| p.height).max().unwrap_or(0);
    let width: u32 = panels.iter().map(|p| p.width).sum();
    let mut texels = vec![[0.0f32; 3]; width as usize * height as usize];
    let mut x0 = 0usize;
    for p in panels {
        for y in 0..p.height as usize {
            let row = &p.texels[y * p.width as usize..(y + 1) * p.width as usize];
            let at = y * width as usize + x0;
            texels[at..at + row.len()].copy_from_slice(row);
        }
        x0 += p.width as usize;
    }
    prt_scene::RgbImage {
        width,
        height,
        texels,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ground_proxy_is_tangent_below_the_centre() {
        let g = prt_scene::ground_grid(Vec3::new(1.0, 0.5, -2.0), 3.0, 4);
        let s = ground_proxy(&g, 10.0).unwrap();
        assert!((s.radius - 30.0).abs() < 1e-4, "{s:?}");
        assert!((s.center - Vec3::new(1.0, 0.5 - 30.0, -2.0)).length() < 1e-4);
        let mut bumpy = g.clone();
        bumpy.positions[0].y += 0.1;
        assert!(ground_proxy(&bumpy, 10.0).is_none());
    }

    #[test]
    fn auto_exposure_maps_the_95th_percentile_to_0_9() {
        let colors: Vec<[f32; 3]> = (0..100).map(|i| [i as f32 / 10.0; 3]).collect();
        let e = auto_exposure(&colors);
        assert!((9.5 * e.exp2() - 0.9).abs() < 1e-4, "{e}");
    }
}
