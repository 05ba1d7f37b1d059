//! The preallocated workspace of the algorithms (Pinocchio's `Data`): created once per model,
//! reused for every call, never reallocated.
//!
//! Internally spatial quantities are expressed in the frame G with world axes and origin at the
//! current base position: independent of how far the robot has flown, so precision does not
//! degrade with the distance from the world origin.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Vector3, Vector6};

use crate::model::Model;
use crate::spatial::{Se3, SpatialInertia};

/// Buffers and results of the algorithms. Public fields are results; which call fills each one is
/// stated on the field.
#[derive(Debug, Clone)]
pub struct Data {
    /// World placement of every body (any algorithm that takes `q`).
    pub body_placements: Vec<Se3>,
    /// Joint-space inertia matrix M(q), full and symmetric (`crba`).
    pub mass_matrix: DMatrix<f64>,
    /// Generalised acceleration (`aba`).
    pub ddq: DVector<f64>,
    /// Generalised force (`rnea`).
    pub tau: DVector<f64>,
    /// Total mass (kg).
    pub mass_kg: f64,
    /// Centre of mass in the world (`center_of_mass`, `com_jacobian`, `centroidal_*`).
    pub com: Vector3<f64>,
    /// CoM Jacobian, 3 × nv, world axes: ċ = J v (`com_jacobian`).
    pub com_jacobian: DMatrix<f64>,
    /// Centroidal momentum matrix A_G, 6 × nv: h_G = A_G v, `[linear; angular]` about the CoM,
    /// world axes (`centroidal_momentum_matrix`).
    pub centroidal_matrix: DMatrix<f64>,
    /// Centroidal momentum h_G `[linear; angular]` about the CoM, world axes (`centroidal_momentum`).
    pub centroidal_momentum: Vector6<f64>,
    /// Composite (locked) rotational inertia about the CoM, world axes (`centroidal_momentum_matrix`).
    pub centroidal_inertia: Matrix3<f64>,

    // Kinematics in G (world axes, origin at the base position).
    pub(crate) base_position: Vector3<f64>,
    /// Body origin relative to the base origin, world axes.
    pub(crate) rel_position: Vec<Vector3<f64>>,
    /// Joint motion subspace of each body (index 0 unused), in G.
    pub(crate) subspace: Vec<Vector6<f64>>,
    /// Spatial velocity of each body, in G.
    pub(crate) velocity: Vec<Vector6<f64>>,
    pub(crate) velocities_current: bool,
    pub(crate) com_jacobian_current: bool,

    // Algorithm scratch.
    pub(crate) inertia: Vec<SpatialInertia>,
    pub(crate) articulated: Vec<Matrix6<f64>>,
    pub(crate) bias: Vec<Vector6<f64>>,
    pub(crate) coriolis: Vec<Vector6<f64>>,
    pub(crate) u_vec: Vec<Vector6<f64>>,
    pub(crate) d_inv: Vec<f64>,
    pub(crate) u_scalar: Vec<f64>,
    pub(crate) accel: Vec<Vector6<f64>>,
    pub(crate) force: Vec<Vector6<f64>>,
    pub(crate) subtree_mass: Vec<f64>,
    pub(crate) subtree_moment: Vec<Vector3<f64>>,
}

impl Data {
    /// Allocates every buffer for `model`.
    pub fn new(model: &Model) -> Self {
        let nb = model.n_bodies();
        let nv = model.nv;
        Self {
            body_placements: vec![Se3::identity(); nb],
            mass_matrix: DMatrix::zeros(nv, nv),
            ddq: DVector::zeros(nv),
            tau: DVector::zeros(nv),
            mass_kg: model.total_mass_kg,
            com: Vector3::zeros(),
            com_jacobian: DMatrix::zeros(3, nv),
            centroidal_matrix: DMatrix::zeros(6, nv),
            centroidal_momentum: Vector6::zeros(),
            centroidal_inertia: Matrix3::zeros(),
            base_position: Vector3::zeros(),
            rel_position: vec![Vector3::zeros(); nb],
            subspace: vec![Vector6::zeros(); nb],
            velocity: vec![Vector6::zeros(); nb],
            velocities_current: false,
            com_jacobian_current: false,
            inertia: vec![SpatialInertia::zero(); nb],
            articulated: vec![Matrix6::zeros(); nb],
            bias: vec![Vector6::zeros(); nb],
            coriolis: vec![Vector6::zeros(); nb],
            u_vec: vec![Vector6::zeros(); nb],
            d_inv: vec![0.0; nb],
            u_scalar: vec![0.0; nb],
            accel: vec![Vector6::zeros(); nb],
            force: vec![Vector6::zeros(); nb],
            subtree_mass: vec![0.0; nb],
            subtree_moment: vec![Vector3::zeros(); nb],
        }
    }
}
