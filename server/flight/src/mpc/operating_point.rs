//! The MPC's operating point: the locked rigid body the prediction model linearises about
//! (thrust map, Λ, inertia, momenta in body axes) and the measured state it starts from. The
//! controller evaluates it on its own model of the robot ([`NominalModel`]) at the state the
//! plant measures ([`PlantMeasurement`]), so the plant it flies may differ from that model.

use nalgebra::{DVector, Matrix3, SMatrix, SVector, Vector3};

use jc_dynamics::{
    Data, JOINT_Q_OFFSET, JOINT_V_OFFSET, Model, ReferenceFrame,
    centroidal_matrix_and_com_jacobian, centroidal_momentum_and_matrix, frame_joint_columns,
    frame_placement, frame_velocity, joint_axis_world,
};
use jc_model::Robot;

use crate::jets::{JetLinearisation, NUM_JETS};
use crate::mpc::MpcError;
use crate::mpc::controller::Measurement;
use crate::mpc::model::{MpcModel, OperatingPoint};
use crate::plant::{ARM_JOINTS, PlantMeasurement};
use crate::sizes::{NS, NV};

/// The MPC's operating point with the measured CoM, momentum (chest axes) and arm angles.
#[derive(Debug, Clone, Copy)]
pub struct OperatingMeasurement {
    pub op: OperatingPoint,
    pub com_m: Vector3<f64>,
    pub linear_momentum_body: Vector3<f64>,
    pub angular_momentum_body: Vector3<f64>,
    pub arm_joints_rad: SVector<f64, NS>,
    /// Roll, pitch, yaw of the chest itself (`op.rpy` is the locked body's).
    pub chest_rpy: Vector3<f64>,
}

/// The controller's own dynamics model of the robot, its nominal model, with the workspace the
/// operating point is evaluated in. Allocation-free after construction.
pub struct NominalModel {
    pub model: Model,
    data: Data,
    base_frame: usize,
    jet_frames: [usize; NUM_JETS],
    arm_joints: [usize; NS],
    /// Range of each joint command (configuration order), as the servos clamp it.
    lower: DVector<f64>,
    upper: DVector<f64>,
    /// Joint angles (configuration order) at which the locked-body attitude equals the chest's:
    /// the posture measured at the start.
    posture_ref: DVector<f64>,
    q_lin: DVector<f64>,
    /// The joints (ascending) on the chest's path to the root: the only ones that turn the chest
    /// with the floating base held.
    chest_chain: Vec<usize>,
    /// Per arm joint: the jet's angular-rate column relative to the chest (chest axes) and its
    /// CoM-offset column (world axes), of the jet being linearised.
    jet_rate_columns: [Vector3<f64>; NS],
    jet_offset_columns: [Vector3<f64>; NS],
}

impl NominalModel {
    /// The model of `robot`, with the locked body's reference posture taken from `start`.
    pub fn new(robot: &Robot, start: &PlantMeasurement) -> Result<Self, MpcError> {
        let model = Model::from_robot(robot)?;
        if robot.jets.len() != NUM_JETS || robot.base_frame.is_empty() {
            return Err(MpcError::Roles);
        }
        let mut jet_frames = [0; NUM_JETS];
        for (k, name) in robot.jets.iter().enumerate() {
            jet_frames[k] = model.frame_index(name)?;
        }
        let base_frame = model.frame_index(&robot.base_frame)?;
        let mut arm_joints = [0; NS];
        for (k, name) in ARM_JOINTS.iter().enumerate() {
            arm_joints[k] = model.joint_index(name)?;
        }
        let n = model.n_joints;
        let mut lower = DVector::from_element(n, f64::NEG_INFINITY);
        let mut upper = DVector::from_element(n, f64::INFINITY);
        for k in 0..n {
            if let Some(l) = model.joint_limits[k] {
                lower[k] = l.lower_rad;
                upper[k] = l.upper_rad;
            }
        }
        Self::check(&model, start)?;
        let mut chest_chain = Vec::new();
        let mut body = model.frames[base_frame].body;
        while body != 0 {
            chest_chain.push(body - 1);
            body = model.parent[body];
        }
        chest_chain.reverse();
        Ok(Self {
            data: Data::new(&model),
            base_frame,
            jet_frames,
            arm_joints,
            lower,
            upper,
            posture_ref: DVector::from_column_slice(&start.q[JOINT_Q_OFFSET..]),
            q_lin: DVector::from_column_slice(start.q),
            jet_rate_columns: [Vector3::zeros(); NS],
            jet_offset_columns: [Vector3::zeros(); NS],
            chest_chain,
            model,
        })
    }

    /// A measurement must be of a robot with this model's joints.
    fn check(model: &Model, m: &PlantMeasurement) -> Result<(), MpcError> {
        for (what, got, expected) in [
            ("configuration", m.q.len(), model.nq),
            ("velocity", m.v.len(), model.nv),
            ("joint targets", m.joint_targets_rad.len(), model.n_joints),
            (
                "servo deflections",
                m.servo_deflection_rad.len(),
                model.n_joints,
            ),
        ] {
            if got != expected {
                return Err(MpcError::Measurement(format!(
                    "{what} has {got} entries, the MPC's model {expected}"
                )));
            }
        }
        Ok(())
    }

    /// The controller's measurement: the measured state and the operating point of prediction
    /// model `kind` (Λ at `thrusts_for_lambda`).
    pub fn measure(
        &mut self,
        kind: MpcModel,
        m: &PlantMeasurement,
        thrusts_for_lambda: &[f64; NUM_JETS],
    ) -> Result<Measurement, MpcError> {
        let point = self.operating_point_as(kind, m, thrusts_for_lambda)?;
        Ok(Measurement {
            time_s: m.time_s,
            com_m: point.com_m,
            linear_momentum_body: point.linear_momentum_body,
            rpy: point.op.rpy,
            angular_momentum_body: point.angular_momentum_body,
            jets: m.jets,
            arm_joints_rad: point.arm_joints_rad,
            alpha_g: 1.0,
            op: point.op,
        })
    }

    /// The MPC's operating point and the measured state at the measured configuration.
    ///
    /// The MPC models the robot as one locked rigid body (`docs/flight.md`, "The MPC"), but the plant's
    /// chest rocks on the light torso and hip servos (≈ 5–7 Hz, barely damped) while the total
    /// angular momentum stays put: at hover ≈ 98 % of the chest's angular rate is such internal
    /// motion. Handed the chest's instantaneous pose, the MPC freezes one phase of that rocking
    /// over its 1.1 s horizon (a ±0.05 rad chest tilt reads as a ±30 N sustained side force through
    /// Rᵀg), answers with the arms and throttles, and so pumps the rocking until the flight
    /// diverges. So the operating point is taken on the robot made rigid at its commanded posture
    /// (every joint at its servo target: the MPC's joint increments are added to the commands, so
    /// this is also the configuration they are increments of), plus each servo's slowly varying
    /// sag under load (the deflection the plant low-passes with
    /// [`crate::plant::SERVO_DEFLECTION_TAU_S`]; without it the
    /// ≈ 5 mrad torso sag alone biases the modelled thrust by ≈ 3 N), and turned so that its locked-body
    /// attitude equals the measured one ([`Self::locked_body_turn`]). B is the chest of that rigid
    /// robot: thrust map, Λ and inertia are evaluated in it, momenta are measured (exactly, in the
    /// world) and expressed in its axes, ω is the locked-body rate I⁻¹k and φ (`op.rpy`) is the
    /// measured locked-body attitude. CoM and momenta are the measured state's, unaffected by the
    /// choice.
    pub fn operating_point(
        &mut self,
        m: &PlantMeasurement,
        thrust_for_lambda: &[f64; NUM_JETS],
    ) -> Result<OperatingMeasurement, MpcError> {
        self.operating_point_as(MpcModel::Attitude, m, thrust_for_lambda)
    }

    /// The operating point of a prediction model: [`MpcModel::Attitude`] is
    /// [`Self::operating_point`]; [`MpcModel::Lab`] is the lab's (§1.2): everything evaluated on
    /// the measured configuration, B the chest itself, R its rotation, ω its measured angular
    /// rate and φ its attitude.
    pub fn operating_point_as(
        &mut self,
        kind: MpcModel,
        m: &PlantMeasurement,
        thrust_for_lambda: &[f64; NUM_JETS],
    ) -> Result<OperatingMeasurement, MpcError> {
        Self::check(&self.model, m)?;
        let lab = kind == MpcModel::Lab;
        let (q, v) = (m.q, m.v);
        // One pass of the kinematics at the measured state gives the momentum, the body
        // velocities the gyro reads and the centroidal matrix of the locked-body attitude.
        centroidal_momentum_and_matrix(&self.model, &mut self.data, q, v)?;
        let measured_com = self.data.com;
        let h = self.data.centroidal_momentum;
        let mut chest_omega_body = Vector3::zeros();
        if lab {
            // The gyro: the chest's angular velocity in its own axes.
            let twist = frame_velocity(
                &self.model,
                &self.data,
                self.base_frame,
                ReferenceFrame::Local,
            )?;
            chest_omega_body = twist.fixed_rows::<3>(3).into_owned();
        }
        // Locked-body attitude of the measured configuration.
        let chest_rot = frame_placement(&self.model, &self.data, self.base_frame)?.rotation;
        let locked_rot = if lab {
            chest_rot
        } else {
            let turn = self.locked_body_turn(m.q, false)?;
            nalgebra::Rotation3::new(-turn).into_inner() * chest_rot
        };
        let mut arms = SVector::<f64, NS>::zeros();
        for (c, &k) in self.arm_joints.iter().enumerate() {
            arms[c] = m.q[JOINT_Q_OFFSET + k];
        }
        self.q_lin.copy_from_slice(m.q);
        if !lab {
            for k in 0..self.model.n_joints {
                let target = m.joint_targets_rad[k].clamp(self.lower[k], self.upper[k]);
                self.q_lin[JOINT_Q_OFFSET + k] = target + m.servo_deflection_rad[k];
            }
        }
        let q = self.q_lin.as_slice();
        centroidal_matrix_and_com_jacobian(&self.model, &mut self.data, q)?;
        let lin_chest_rot = frame_placement(&self.model, &self.data, self.base_frame)?.rotation;
        let rot = if lab {
            lin_chest_rot
        } else {
            let lin_turn = self.locked_body_turn(m.q, true)?;
            // The rigid robot turned as a whole so that its locked attitude is the measured one;
            // body-axes quantities of the rigid robot are invariant under that turn.
            let lin_locked_rot = nalgebra::Rotation3::new(-lin_turn).into_inner() * lin_chest_rot;
            locked_rot * lin_locked_rot.transpose() * lin_chest_rot
        };
        let rt = rot.transpose();
        let lrt = lin_chest_rot.transpose();
        let com = self.data.com;
        let lin_body = rt * h.fixed_rows::<3>(0);
        let ang_body = rt * h.fixed_rows::<3>(3);
        let inertia_body = lrt * self.data.centroidal_inertia * lin_chest_rot;
        let omega_body = if lab {
            chest_omega_body
        } else {
            inertia_body.try_inverse().unwrap_or_else(Matrix3::zeros) * ang_body
        };
        let mut thrust_map = SMatrix::<f64, 6, NV>::zeros();
        let mut joint_map = SMatrix::<f64, 6, NS>::zeros();
        for (i, &f) in self.jet_frames.iter().enumerate() {
            let p = frame_placement(&self.model, &self.data, f)?;
            let a = lrt * (-p.rotation.column(2).into_owned());
            let r = lrt * (p.translation - com);
            thrust_map.fixed_view_mut::<3, 1>(0, i).copy_from(&a);
            thrust_map
                .fixed_view_mut::<3, 1>(3, i)
                .copy_from(&r.cross(&a));
            // Λ = ∂(A_B(s) T₀)/∂s: d a = −S(a) J_ω ds, d r = (J_p − J_G) ds, both in chest axes
            // (J_ω: the jet's angular rate relative to the chest, J_p − J_G: the jet's offset
            // from the CoM; only the arm joints' columns).
            frame_joint_columns(
                &self.model,
                &self.data,
                f,
                self.base_frame,
                &self.arm_joints,
                &mut self.jet_rate_columns,
                &mut self.jet_offset_columns,
            )?;
            let s_a = jc_dynamics::spatial::skew(&a);
            let t0 = thrust_for_lambda[i];
            for c in 0..NS {
                let jw = self.jet_rate_columns[c];
                let jp = lrt * self.jet_offset_columns[c];
                let da = -s_a * jw;
                let dr = jp;
                let lin = da * t0;
                let ang = (dr.cross(&a) + r.cross(&da)) * t0;
                for row in 0..3 {
                    joint_map[(row, c)] += lin[row];
                    joint_map[(3 + row, c)] += ang[row];
                }
            }
        }
        let op = OperatingPoint {
            mass_kg: self.data.mass_kg,
            rotation: rot,
            omega_body,
            inertia_body,
            rpy: rpy_of(&locked_rot),
            thrust_map,
            joint_map,
            jets: [JetLinearisation {
                h_thrust: 0.0,
                h_rate: 0.0,
                input_gain: 0.0,
                affine: 0.0,
            }; NUM_JETS],
            gravity: self.model.gravity,
        };
        Ok(OperatingMeasurement {
            op,
            com_m: measured_com,
            linear_momentum_body: lin_body,
            angular_momentum_body: ang_body,
            arm_joints_rad: arms,
            chest_rpy: rpy_of(&chest_rot),
        })
    }

    /// How far (world axes, rad) the joints' displacement from the start posture has turned the
    /// chest relative to the locked body, for the measured (`rigid` false) or the commanded
    /// configuration. The locked body turns at I⁻¹k by definition, and with the floating base held
    /// a joint motion q̇ turns the chest by J_c q̇ and the locked body by I⁻¹ A_j q̇ (J_c: the
    /// chest's angular Jacobian, A_j: the joint columns of the angular rows of the centroidal
    /// momentum matrix), so to first order the turn is (J_c − I⁻¹ A_j)(q − q_start).
    /// Needs the kinematics and the centroidal matrix current at that configuration.
    fn locked_body_turn(
        &mut self,
        measured_q: &[f64],
        rigid: bool,
    ) -> Result<Vector3<f64>, MpcError> {
        let inertia_inv = self
            .data
            .centroidal_inertia
            .try_inverse()
            .unwrap_or_else(Matrix3::zeros);
        let q = if rigid {
            self.q_lin.as_slice()
        } else {
            measured_q
        };
        // J_c's joint columns are the world axes of the chest's chain and zero elsewhere; a zero
        // term would add nothing, so only the chain is summed (in the same ascending order).
        let mut chest_turn = Vector3::zeros();
        let mut momentum = Vector3::zeros();
        let mut chain = self.chest_chain.iter().peekable();
        for k in 0..self.model.n_joints {
            let dq = q[JOINT_Q_OFFSET + k] - self.posture_ref[k];
            if chain.next_if_eq(&&k).is_some() {
                let axis = joint_axis_world(&self.model, &self.data, k)?;
                for r in 0..3 {
                    chest_turn[r] += axis[r] * dq;
                }
            }
            let col = JOINT_V_OFFSET + k;
            for r in 0..3 {
                momentum[r] += self.data.centroidal_matrix[(3 + r, col)] * dq;
            }
        }
        Ok(chest_turn - inertia_inv * momentum)
    }
}

/// Roll, pitch, yaw of R = Rz(yaw) Ry(pitch) Rx(roll).
pub fn rpy_of(rot: &Matrix3<f64>) -> Vector3<f64> {
    let r = nalgebra::Rotation3::from_matrix_unchecked(*rot);
    let (a, b, c) = r.euler_angles();
    Vector3::new(a, b, c)
}
