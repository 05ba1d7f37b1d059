//! External forces on the bodies (jets, pushes, drag), stored as one wrench per body in the
//! body's own frame `[force; torque]` at the body origin (Pinocchio's `fext` convention). A
//! force given in a frame's axes at its origin is then independent of the configuration.

use nalgebra::{Vector3, Vector6};

use crate::data::Data;
use crate::error::DynamicsError;
use crate::kinematics::check_frame;
use crate::model::Model;
use crate::spatial::{angular, linear, spatial};

/// One external wrench per body (body frame, at the body origin, `[force; torque]`).
#[derive(Debug, Clone, PartialEq)]
pub struct ExternalForces {
    wrenches: Vec<Vector6<f64>>,
}

impl ExternalForces {
    /// No forces, sized for `model`.
    pub fn new(model: &Model) -> Self {
        Self {
            wrenches: vec![Vector6::zeros(); model.n_bodies()],
        }
    }

    /// Removes every force (keeps the buffer).
    pub fn clear(&mut self) {
        self.wrenches.fill(Vector6::zeros());
    }

    /// The wrench on each body (body frame, at its origin).
    pub fn wrenches(&self) -> &[Vector6<f64>] {
        &self.wrenches
    }

    /// Adds a wrench on a body, body frame at its origin.
    pub fn add_body_wrench(
        &mut self,
        body: usize,
        wrench: &Vector6<f64>,
    ) -> Result<(), DynamicsError> {
        let count = self.wrenches.len();
        let w = self.wrenches.get_mut(body).ok_or(DynamicsError::Index {
            kind: "body",
            index: body,
            count,
        })?;
        *w += wrench;
        Ok(())
    }

    /// Adds a force applied at a frame's origin, given in the frame's axes (N).
    pub fn add_frame_force(
        &mut self,
        model: &Model,
        frame: usize,
        force: &Vector3<f64>,
    ) -> Result<(), DynamicsError> {
        self.add_frame_wrench(model, frame, &spatial(force, &Vector3::zeros()))
    }

    /// Adds a wrench `[force; torque]` at a frame's origin in the frame's axes.
    pub fn add_frame_wrench(
        &mut self,
        model: &Model,
        frame: usize,
        wrench: &Vector6<f64>,
    ) -> Result<(), DynamicsError> {
        check_frame(model, frame)?;
        let f = &model.frames[frame];
        let rot = f.placement.rotation;
        let force = rot * linear(wrench);
        let torque = rot * angular(wrench) + f.placement.translation.cross(&force);
        self.wrenches[f.body] += spatial(&force, &torque);
        Ok(())
    }

    /// Adds a jet's thrust: `thrust_n` along the frame's −z axis at its origin.
    pub fn add_thrust(
        &mut self,
        model: &Model,
        frame: usize,
        thrust_n: f64,
    ) -> Result<(), DynamicsError> {
        self.add_frame_force(model, frame, &Vector3::new(0.0, 0.0, -thrust_n))
    }

    /// Adds a force given in world axes at a frame's origin, using the placements of the last
    /// kinematics update (so call it at the configuration the force is meant for).
    pub fn add_world_force_at_frame(
        &mut self,
        model: &Model,
        data: &Data,
        frame: usize,
        force_world: &Vector3<f64>,
    ) -> Result<(), DynamicsError> {
        check_frame(model, frame)?;
        let body_rot = data.body_placements[model.frames[frame].body].rotation;
        let frame_rot = body_rot * model.frames[frame].placement.rotation;
        self.add_frame_force(model, frame, &(frame_rot.transpose() * force_world))
    }
}
