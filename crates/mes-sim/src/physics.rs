//! The rapier world both robots start from: Z up under Earth's gravity,
//! stepped at the PD rate.

use rapier3d::prelude::*;

/// An empty world with gravity along -z that steps `dt` s, each step in
/// `substeps` solver iterations (rapier's `num_solver_iterations`).
pub(crate) fn physics_world(dt: f64, substeps: usize) -> PhysicsWorld {
    let mut pw = PhysicsWorld { gravity: Vector::new(0.0, 0.0, -9.81), ..PhysicsWorld::default() };
    pw.integration_parameters.dt = dt as Real;
    pw.integration_parameters.num_solver_iterations = substeps;
    pw
}
