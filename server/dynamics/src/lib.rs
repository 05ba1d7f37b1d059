//! Floating-base rigid-body dynamics for jetcodesign, Pinocchio-style: an immutable [`Model`]
//! built from a `jc_model::Robot`, a preallocated [`Data`] workspace, and one algorithm per module
//! as free functions `algorithm(&model, &mut data, q, v, ...)`, allocation-free after `Data::new`.
//!
//! Conventions (as Pinocchio's, so results compare directly):
//! - `q = [p_base (world), quaternion (x, y, z, w), joint angles]`, `v = [base linear velocity,
//!   base angular velocity (both base axes), joint rates]`; see [`model`].
//! - Spatial motion vectors are `[linear; angular]`, wrenches `[force; torque]`.
//! - Jacobians are 6 × nv (`[linear; angular]` rows) at the frame origin, in the frame's axes
//!   ([`ReferenceFrame::Local`]) or the world's ([`ReferenceFrame::LocalWorldAligned`]).
//! - Centroidal quantities are about the CoM in world axes. Gravity is (0, 0, −9.81) m/s².
//! - Algorithms that take `q` refresh the body kinematics in `data`; frame getters
//!   (`frame_placement`, `frame_jacobian`, …) read that state.

pub mod aba;
pub mod centroidal;
pub mod com;
pub mod crba;
pub mod data;
pub mod error;
pub mod forces;
pub mod jacobian;
pub mod kinematics;
pub mod model;
pub mod rnea;
pub mod spatial;

pub use aba::{aba, aba_with_armature};
pub use centroidal::{
    centroidal_matrix_and_com_jacobian, centroidal_momentum, centroidal_momentum_and_matrix,
    centroidal_momentum_matrix,
};
pub use com::{center_of_mass, com_jacobian};
pub use crba::crba;
pub use data::Data;
pub use error::DynamicsError;
pub use forces::ExternalForces;
pub use jacobian::{
    frame_com_offset_jacobian, frame_jacobian, frame_joint_columns, relative_frame_jacobian,
};
pub use kinematics::{
    ReferenceFrame, forward_kinematics, frame_placement, frame_velocity, joint_axis_world,
};
pub use model::{Frame, JOINT_Q_OFFSET, JOINT_V_OFFSET, Model, base_pose, set_base_pose};
pub use rnea::rnea;
pub use spatial::Se3;
