//! The scenes of `prt bench shexp`, `prt bench gpu` and this crate's `grid_frame` and
//! `bunny_frame` examples, in one place: a grid of receivers under spheres that bob and
//! drift every frame, or a mesh whose fitted spheres turn with it about the vertical. Every
//! benchmark poses the same scene the same way per frame.

use glam::{Quat, Vec3};
use prt_geom::{Rng, Sphere};

/// A blocker's rest centre, radius and motion phase.
pub type RestSphere = (Vec3, f32, f32);

/// One benchmark scene: receivers at rest, blocker spheres at rest, and how they move.
pub struct BenchScene {
    /// For tables: `grid N x B` or `<mesh> V x S`.
    pub name: String,
    /// Receiver positions at rest.
    pub positions: Vec<Vec3>,
    /// Unit receiver normals at rest.
    pub normals: Vec<Vec3>,
    /// Blockers at rest.
    pub rest: Vec<RestSphere>,
    /// `true`: a mesh turning with its spheres; `false`: the grid's drifting spheres.
    pub moving_mesh: bool,
}

impl BenchScene {
    /// A square grid of about `receivers` receivers on the ground (normal +Y) of
    /// `[-2, 2]²` under `blockers` spheres seeded by `seed`.
    pub fn grid(receivers: usize, blockers: usize, seed: u64) -> Self {
        let side = (receivers as f64).sqrt().ceil() as usize;
        let positions: Vec<Vec3> = (0..side * side)
            .map(|i| {
                Vec3::new(
                    (i % side) as f32 / side as f32 * 4.0 - 2.0,
                    0.0,
                    (i / side) as f32 / side as f32 * 4.0 - 2.0,
                )
            })
            .collect();
        let normals = vec![Vec3::Y; positions.len()];
        let mut rng = Rng::new(seed);
        let rest = (0..blockers)
            .map(|_| {
                let c = Vec3::new(
                    rng.uniform_f32() * 4.0 - 2.0,
                    0.1 + rng.uniform_f32() * 0.8,
                    rng.uniform_f32() * 4.0 - 2.0,
                );
                (
                    c,
                    0.05 + 0.15 * rng.uniform_f32(),
                    rng.uniform_f32() * std::f32::consts::TAU,
                )
            })
            .collect();
        BenchScene {
            name: format!("grid {} x {blockers}", side * side),
            positions,
            normals,
            rest,
            moving_mesh: false,
        }
    }

    /// A mesh (its vertices are the receivers, normals made unit) with `spheres` fitted to
    /// it, turning about +Y.
    pub fn mesh(name: &str, mesh: prt_scene::TriangleMesh, spheres: &[Sphere]) -> Self {
        BenchScene {
            name: format!("{name} {} x {}", mesh.positions.len(), spheres.len()),
            normals: mesh
                .normals
                .iter()
                .map(|n| n.normalize_or(Vec3::Y))
                .collect(),
            positions: mesh.positions,
            rest: spheres.iter().map(|s| (s.center, s.radius, 0.0)).collect(),
            moving_mesh: true,
        }
    }

    /// The blockers at `frame` ([`posed_spheres`]).
    pub fn spheres(&self, frame: usize) -> Vec<Sphere> {
        posed_spheres(&self.rest, self.moving_mesh, frame)
    }

    /// The receivers at `frame` ([`posed_receivers`]; `None`: the rest ones).
    pub fn receivers(&self, frame: usize) -> Option<(Vec<Vec3>, Vec<Vec3>)> {
        posed_receivers(&self.positions, &self.normals, self.moving_mesh, frame)
    }
}

/// The mesh's turn at `frame`: `0.3 sin(0.05 frame)` radians about +Y.
pub fn turn(frame: usize) -> Quat {
    Quat::from_rotation_y(0.3 * (frame as f32 * 0.05).sin())
}

/// The grid sphere with phase `phase` at `frame` is displaced by this from its rest centre.
pub fn drift(phase: f32, frame: usize) -> Vec3 {
    let t = frame as f32 * 0.05;
    Vec3::new(
        0.2 * (t + phase).sin(),
        0.1 * (2.0 * t + phase).cos(),
        0.2 * (t + phase).cos(),
    )
}

/// Blockers at `frame`: on the grid each bobs and drifts ([`drift`]); a mesh's turn with
/// it ([`turn`]).
pub fn posed_spheres(rest: &[RestSphere], moving_mesh: bool, frame: usize) -> Vec<Sphere> {
    let q = turn(frame);
    rest.iter()
        .map(|&(c, r, phase)| Sphere {
            center: if moving_mesh {
                q * c
            } else {
                c + drift(phase, frame)
            },
            radius: r,
        })
        .collect()
}

/// Receivers at `frame`: a mesh's turn ([`turn`]); `None` for the grid (at rest). Posed on
/// every thread of the pool (the same values as one thread), so that the other cores do not
/// idle while a mesh's vertices are posed inside a timed frame; every bench row poses alike.
pub fn posed_receivers(
    positions: &[Vec3],
    normals: &[Vec3],
    moving_mesh: bool,
    frame: usize,
) -> Option<(Vec<Vec3>, Vec<Vec3>)> {
    use rayon::prelude::*;
    moving_mesh.then(|| {
        let q = turn(frame);
        (
            positions.par_iter().map(|&p| q * p).collect(),
            normals.par_iter().map(|&n| q * n).collect(),
        )
    })
}
