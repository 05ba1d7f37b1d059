//! Robot description for jetcodesign: the kinematic tree (links, joints, frames), URDF import,
//! the built-in iRonCub-Mk3 description, meshes and mass properties, the 8 design parameters
//! applied as geometric variations, and URDF/MJCF export. Beside them, the workspace's
//! [`named_enum!`] for enums known by name (the lowest crate every user of it depends on).

pub mod builtin;
pub mod collada;
pub mod description;
pub mod error;
pub mod export;
pub mod inertia;
pub mod kinematics;
pub mod mesh;
pub mod names;
pub mod params;
pub mod primitives;
pub mod robot;
pub mod spatial;
pub mod urdf;
pub mod variation;

pub use error::ModelError;
pub use inertia::Inertial;
pub use params::{DesignParams, PARAMETERS, ParamSpec};
pub use robot::{
    Geometry, Joint, JointKind, JointLimits, JointSpec, Link, MeshStretch, Robot, ServoGains,
    Visual,
};
