//! The simulated robot (the plant): the full floating-base multibody with all joints on PD
//! servos, joint and base damping, jets whose thrust acts at their frames along −z, integrated
//! at 1 ms by semi-implicit Euler on ABA. Allocation-free after construction.
//!
//! What the controller reads off it is a [`PlantMeasurement`]; files: `start` (the plant at
//! trim), `log` (the replay log), `power` (the thrust power P).

mod jet_errors;
mod log;
mod power;
pub mod sensors;
mod start;

use nalgebra::{DVector, Isometry3, Matrix3, Vector3};

use jc_dynamics::{
    Data, DynamicsError, ExternalForces, JOINT_Q_OFFSET, JOINT_V_OFFSET, Model, ReferenceFrame,
    aba_with_armature, center_of_mass, centroidal_momentum, forward_kinematics, frame_placement,
    frame_velocity, rnea,
};
use jc_model::Robot;

use crate::jets::{JetModel, JetState, NUM_JETS};
use crate::lab_jet::LabJets;
use crate::sizes::NS;
use crate::trim::TrimError;

pub use jet_errors::JetErrors;
pub(crate) use log::log_sample;
pub use log::{FlightLog, LogSample};
pub use power::{ThrustPowerError, thrust_power_w};
pub use start::{home_posture, settled_plant, trimmed_plant};

/// The 8 joints the MPC moves, in its input order.
pub const ARM_JOINTS: [&str; NS] = [
    "l_shoulder_pitch",
    "l_shoulder_roll",
    "l_shoulder_yaw",
    "l_elbow",
    "r_shoulder_pitch",
    "r_shoulder_roll",
    "r_shoulder_yaw",
    "r_elbow",
];

/// Viscous damping on the 6 base DoF (as the lab's MuJoCo free joint), N·s/m and N·m·s/rad.
pub const BASE_DAMPING: f64 = 2.0;
/// Physics step (s).
pub const PHYSICS_DT_S: f64 = 0.001;
/// Time constant (s) of the low-pass estimate of each servo's deflection from its target: it cuts
/// the ≈ 14 Hz arm ringing and damps the ≈ 5–7 Hz body rocking (×0.3) yet follows the sag as it
/// builds up from the rigid trim (10 s hover max CoM error, measured before the MPC's attitude
/// terms and the settled start of [`settled_plant`]: 15.5 mm at 0.03 s, 17.8 mm at 0.1 s,
/// 22.7 mm at 0.25 s, the lag of the sag estimate acting as a thrust bias; see the MPC's
/// operating point, `mpc/operating_point.rs`).
pub const SERVO_DEFLECTION_TAU_S: f64 = 0.1;

/// How the jets are driven.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JetDrive {
    /// Throttle commands (%) through the jet dynamics (closed loop).
    Throttle([f64; NUM_JETS]),
    /// Thrusts held fixed (N) (open-loop plant runs).
    FixedThrust([f64; NUM_JETS]),
}

/// The jet model the plant integrates under [`JetDrive::Throttle`].
#[derive(Debug, Clone)]
pub enum JetPlant {
    /// The polynomial model; the plant's jet state is the model's state.
    Polynomial(JetModel),
    /// The lab's network with its EKF; the plant's jet state (applied force, measured thrust)
    /// is the filter's estimate.
    LabNn(Box<LabJets>),
}

/// Errors building or running the plant.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Dynamics(#[from] DynamicsError),
    #[error("robot has no servo gains for joint '{0}'")]
    NoServo(String),
    #[error("robot must name 4 jets and a base frame")]
    Roles,
    #[error(transparent)]
    Trim(#[from] TrimError),
}

/// The plant's state and workspace.
pub struct Plant {
    pub model: Model,
    pub data: Data,
    pub q: DVector<f64>,
    pub v: DVector<f64>,
    pub time_s: f64,
    /// Joint position commands in configuration order (rad).
    pub joint_targets: DVector<f64>,
    pub jets: [JetState; NUM_JETS],
    pub drive: JetDrive,
    /// An extra force on the base frame's origin, world axes (pushes in tests).
    pub push_force_world: Vector3<f64>,
    /// A scenario's wind and gust force on the base frame's origin, world axes, on top of the
    /// push.
    pub wind_force_world: Vector3<f64>,
    /// ∫|P| dt of the thrust power (the objective's P) at the physics rate (J), a diagnostic
    /// next to the objective's 0.1 s samples.
    pub thrust_energy_j: f64,
    jet_plant: JetPlant,
    /// How the plant's jets differ from their model (`None`: they are the model).
    jet_errors: Option<JetErrors>,
    /// The jet model's own state under [`Self::jet_errors`] (the polynomial's; `jets` is then
    /// what the jets produce).
    model_jets: [JetState; NUM_JETS],
    kp: DVector<f64>,
    kv: DVector<f64>,
    damping: DVector<f64>,
    lower: DVector<f64>,
    upper: DVector<f64>,
    tau: DVector<f64>,
    armature: DVector<f64>,
    fext: ExternalForces,
    jet_frames: [usize; NUM_JETS],
    base_frame: usize,
    arm_joints: [usize; NS],
    /// Low-passed q − target per joint (configuration order).
    servo_deflection: DVector<f64>,
}

/// What the flight loop reads off the plant and hands to the controller: the state and the jets
/// as they are, and each servo's command and deflection (configuration order). The deflection is
/// the read-out the plant low-passes at its 1 ms rate ([`SERVO_DEFLECTION_TAU_S`]).
#[derive(Debug, Clone, Copy)]
pub struct PlantMeasurement<'a> {
    pub time_s: f64,
    /// Configuration q (base pose, then joints; jc_dynamics layout).
    pub q: &'a [f64],
    /// Velocity v (base twist, then joints).
    pub v: &'a [f64],
    /// Joint commands in force (rad), before the servos clamp them to the joint range.
    pub joint_targets_rad: &'a [f64],
    /// Low-passed q − clamped command per joint (rad).
    pub servo_deflection_rad: &'a [f64],
    pub jets: [JetState; NUM_JETS],
}

/// A kinematic snapshot of the plant for the objectives and the logs (world axes unless stated).
#[derive(Debug, Clone, Copy)]
pub struct PlantState {
    pub com_m: Vector3<f64>,
    pub com_velocity_m_s: Vector3<f64>,
    pub base_rotation: Matrix3<f64>,
    pub base_position_m: Vector3<f64>,
    pub base_velocity_m_s: Vector3<f64>,
    pub base_omega_world: Vector3<f64>,
    pub jet_positions_m: [Vector3<f64>; NUM_JETS],
    /// Direction of each thrust force (frame −z) in world.
    pub jet_axes: [Vector3<f64>; NUM_JETS],
}

impl Plant {
    /// Builds the plant of a robot at a root pose and joint posture (configuration order), at rest.
    pub fn new(
        robot: &Robot,
        root: &Isometry3<f64>,
        joints: &[f64],
        jets: [JetState; NUM_JETS],
    ) -> Result<Self, PlantError> {
        let model = Model::from_robot(robot)?;
        let data = Data::new(&model);
        let q = model.configuration(root, joints)?;
        let n = model.n_joints;
        let mut kp = DVector::zeros(n);
        let mut kv = DVector::zeros(n);
        let mut damping = DVector::zeros(n);
        let mut lower = DVector::from_element(n, f64::NEG_INFINITY);
        let mut upper = DVector::from_element(n, f64::INFINITY);
        for k in 0..n {
            let name = &model.joint_names[k];
            let servo = robot
                .servos
                .get(name)
                .ok_or_else(|| PlantError::NoServo(name.clone()))?;
            kp[k] = servo.kp_nm_per_rad;
            kv[k] = servo.kv_nms_per_rad;
            damping[k] = model.joint_damping[k];
            if let Some(l) = model.joint_limits[k] {
                lower[k] = l.lower_rad;
                upper[k] = l.upper_rad;
            }
        }
        if robot.jets.len() != NUM_JETS || robot.base_frame.is_empty() {
            return Err(PlantError::Roles);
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
        let nv = model.nv;
        let fext = ExternalForces::new(&model);
        Ok(Self {
            v: DVector::zeros(nv),
            joint_targets: DVector::from_column_slice(joints),
            jets,
            drive: JetDrive::FixedThrust([
                jets[0].thrust_n,
                jets[1].thrust_n,
                jets[2].thrust_n,
                jets[3].thrust_n,
            ]),
            push_force_world: Vector3::zeros(),
            wind_force_world: Vector3::zeros(),
            thrust_energy_j: 0.0,
            jet_plant: JetPlant::Polynomial(JetModel::lab()),
            jet_errors: None,
            model_jets: jets,
            tau: DVector::zeros(nv),
            armature: DVector::zeros(n),
            servo_deflection: DVector::zeros(n),
            time_s: 0.0,
            kp,
            kv,
            damping,
            lower,
            upper,
            fext,
            jet_frames,
            base_frame,
            arm_joints,
            q,
            model,
            data,
        })
    }

    /// Replaces the plant's jet model; a [`JetPlant::LabNn`] takes over the current thrusts as
    /// its estimates.
    pub fn set_jet_plant(&mut self, jet_plant: JetPlant) {
        if let JetPlant::LabNn(lab) = &jet_plant {
            self.jets = lab.estimates();
        }
        self.jet_plant = jet_plant;
    }

    /// The plant's jet model.
    pub fn jet_plant(&self) -> &JetPlant {
        &self.jet_plant
    }

    /// Makes the jets differ from their model by `errors` from now on: the model's state is the
    /// current jet state, and the jets produce `errors`' gain times the model's thrust (set it
    /// after [`Self::set_jet_plant`]).
    pub fn set_jet_errors(&mut self, errors: JetErrors) {
        self.model_jets = self.jets;
        self.jet_errors = Some(errors);
        self.apply_jet_gains();
    }

    /// The jet errors in force.
    pub fn jet_errors(&self) -> Option<&JetErrors> {
        self.jet_errors.as_ref()
    }

    /// Under jet errors: `jets` from the model's state, thrust and rate times each gain, the
    /// rate also over each time scale.
    fn apply_jet_gains(&mut self) {
        if let Some(e) = &self.jet_errors {
            for k in 0..NUM_JETS {
                self.jets[k] = e.produced(k, self.model_jets[k]);
            }
        }
    }

    /// Configuration indices of the MPC's arm joints.
    pub fn arm_joint_indices(&self) -> &[usize; NS] {
        &self.arm_joints
    }

    /// Joint angle (rad) of configuration joint `k`.
    pub fn joint_position(&self, k: usize) -> f64 {
        self.q[JOINT_Q_OFFSET + k]
    }

    /// Current thrusts (N).
    pub fn thrusts_n(&self) -> [f64; NUM_JETS] {
        [
            self.jets[0].thrust_n,
            self.jets[1].thrust_n,
            self.jets[2].thrust_n,
            self.jets[3].thrust_n,
        ]
    }

    /// One physics step.
    pub fn step(&mut self) -> Result<(), PlantError> {
        let dt = PHYSICS_DT_S;
        if self.jet_errors.is_some() {
            self.step_jets_with_errors(dt);
        } else {
            self.step_jets(dt);
        }
        self.step_body(dt)
    }

    /// The jets as their model has them.
    fn step_jets(&mut self, dt: f64) {
        match self.drive {
            JetDrive::Throttle(u) => match &mut self.jet_plant {
                JetPlant::Polynomial(m) => m.step_all(&mut self.jets, &u, dt),
                JetPlant::LabNn(lab) => {
                    lab.step(&u, dt);
                    // The estimate is applied as the force, within the actuator's range.
                    for (j, e) in self.jets.iter_mut().zip(lab.estimates()) {
                        j.thrust_n = e.thrust_n.clamp(0.0, 250.0);
                        j.rate_n_per_s = e.rate_n_per_s;
                    }
                }
            },
            JetDrive::FixedThrust(t) => {
                for (j, &t) in self.jets.iter_mut().zip(&t) {
                    j.thrust_n = t.clamp(0.0, 250.0);
                    j.rate_n_per_s = 0.0;
                }
            }
        }
    }

    /// The jets under [`JetErrors`]: the model steps its own state with each jet's time step
    /// stretched by its time scale, and the jets produce the gain times the model's thrust.
    fn step_jets_with_errors(&mut self, dt: f64) {
        let Some(errors) = &self.jet_errors else {
            return;
        };
        let scale = errors.time_scale;
        match self.drive {
            JetDrive::Throttle(u) => match &mut self.jet_plant {
                JetPlant::Polynomial(m) => {
                    for (k, s) in self.model_jets.iter_mut().enumerate() {
                        let u = if u[k].is_nan() {
                            0.0
                        } else {
                            u[k].clamp(0.0, 100.0)
                        };
                        m.step(s, m.v_from_throttle_pct(u), dt / scale[k]);
                    }
                }
                JetPlant::LabNn(lab) => {
                    lab.step_with_time_scale(&u, dt, &scale);
                    for (j, e) in self.model_jets.iter_mut().zip(lab.estimates()) {
                        j.thrust_n = e.thrust_n.clamp(0.0, 250.0);
                        j.rate_n_per_s = e.rate_n_per_s;
                    }
                }
            },
            JetDrive::FixedThrust(t) => {
                for (j, &t) in self.model_jets.iter_mut().zip(&t) {
                    j.thrust_n = t.clamp(0.0, 250.0);
                    j.rate_n_per_s = 0.0;
                }
            }
        }
        self.apply_jet_gains();
    }

    /// Servos, base damping, jet and external forces, and one integration step.
    fn step_body(&mut self, dt: f64) -> Result<(), PlantError> {
        // Servos (commands clamped to the joint range, as MuJoCo's ctrlrange) and damping.
        let n = self.model.n_joints;
        for k in 0..n {
            let q = self.q[JOINT_Q_OFFSET + k];
            let qd = self.v[JOINT_V_OFFSET + k];
            let target = self.joint_targets[k].clamp(self.lower[k], self.upper[k]);
            // Linearly implicit servo: the torque uses the end-of-step velocity and position,
            // τ = kp (q* − q − dt v⁺) − c v⁺ with c = kv + damping, which moves dt (kp dt + c) into
            // the joint's inertia. Explicit PD is unstable at 1 ms on the light ankle and neck links.
            let c = self.kv[k] + self.damping[k];
            self.tau[JOINT_V_OFFSET + k] = self.kp[k] * (target - q) - (self.kp[k] * dt + c) * qd;
            self.armature[k] = dt * (self.kp[k] * dt + c);
        }
        for k in 0..6 {
            self.tau[k] = -BASE_DAMPING * self.v[k];
        }
        self.set_jet_forces()?;
        // Without wind the push alone, exactly as it was given.
        let base_force = if self.wind_force_world == Vector3::zeros() {
            self.push_force_world
        } else {
            self.push_force_world + self.wind_force_world
        };
        if base_force != Vector3::zeros() {
            // The push is given in world axes: express it in the base frame's axes at its origin.
            forward_kinematics(&self.model, &mut self.data, self.q.as_slice(), None)?;
            let rot = frame_placement(&self.model, &self.data, self.base_frame)?.rotation;
            let local = rot.transpose() * base_force;
            self.fext
                .add_frame_force(&self.model, self.base_frame, &local)?;
        }
        aba_with_armature(
            &self.model,
            &mut self.data,
            self.q.as_slice(),
            self.v.as_slice(),
            self.tau.as_slice(),
            Some(&self.fext),
            self.armature.as_slice(),
        )?;
        // ABA left the kinematics and velocities of the start of the step in `data`.
        self.thrust_energy_j += self.thrust_power_w()?.abs() * dt;
        // Semi-implicit Euler: velocity first, then the configuration with the new velocity.
        self.v.axpy(dt, &self.data.ddq, 1.0);
        self.model
            .integrate_in_place(self.q.as_mut_slice(), self.v.as_slice(), dt)?;
        self.time_s += dt;
        let blend = dt / (SERVO_DEFLECTION_TAU_S + dt);
        for k in 0..n {
            let target = self.joint_targets[k].clamp(self.lower[k], self.upper[k]);
            let deflection = self.q[JOINT_Q_OFFSET + k] - target;
            self.servo_deflection[k] += blend * (deflection - self.servo_deflection[k]);
        }
        Ok(())
    }

    /// The base pose and twist (world-aligned) and each jet's position and thrust axis (its
    /// frame's −z), from the kinematics last computed in `data`.
    #[allow(clippy::type_complexity)]
    fn base_and_jet_poses(
        &self,
    ) -> Result<
        (
            jc_dynamics::Se3,
            nalgebra::Vector6<f64>,
            [Vector3<f64>; NUM_JETS],
            [Vector3<f64>; NUM_JETS],
        ),
        PlantError,
    > {
        let base = frame_placement(&self.model, &self.data, self.base_frame)?;
        let twist = frame_velocity(
            &self.model,
            &self.data,
            self.base_frame,
            ReferenceFrame::LocalWorldAligned,
        )?;
        let mut positions = [Vector3::zeros(); NUM_JETS];
        let mut axes = [Vector3::zeros(); NUM_JETS];
        for (k, &f) in self.jet_frames.iter().enumerate() {
            let p = frame_placement(&self.model, &self.data, f)?;
            positions[k] = p.translation;
            axes[k] = match &self.jet_errors {
                Some(e) if e.tilted(k) => p.rotation * e.axis_in_frame[k],
                _ => -p.rotation.column(2).into_owned(),
            };
        }
        Ok((base, twist, positions, axes))
    }

    /// Thrust power P (W, as the objective defines it) at the kinematics and velocities last
    /// computed in `data`.
    fn thrust_power_w(&self) -> Result<f64, PlantError> {
        let (base, twist, positions, axes) = self.base_and_jet_poses()?;
        Ok(thrust_power_w(
            &self.thrusts_n(),
            &positions,
            &axes,
            &base.translation,
            &twist.fixed_rows::<3>(0).into_owned(),
            &twist.fixed_rows::<3>(3).into_owned(),
        )
        .unwrap_or(f64::NAN))
    }

    /// Replaces the external forces by the jets' thrusts, each along its frame's −z.
    fn set_jet_forces(&mut self) -> Result<(), PlantError> {
        self.fext.clear();
        for (k, &frame) in self.jet_frames.iter().enumerate() {
            let force = match &self.jet_errors {
                Some(e) if e.tilted(k) => e.axis_in_frame[k] * self.jets[k].thrust_n,
                _ => Vector3::new(0.0, 0.0, -self.jets[k].thrust_n),
            };
            self.fext.add_frame_force(&self.model, frame, &force)?;
        }
        Ok(())
    }

    /// Joint torques (configuration order) that hold the current configuration at rest against
    /// gravity and the current thrusts, with the base unaccelerated (consistent at trim, where the
    /// net wrench vanishes).
    pub fn static_joint_torques(&mut self) -> Result<DVector<f64>, PlantError> {
        self.set_jet_forces()?;
        let zeros = DVector::zeros(self.model.nv);
        rnea(
            &self.model,
            &mut self.data,
            self.q.as_slice(),
            zeros.as_slice(),
            zeros.as_slice(),
            Some(&self.fext),
        )?;
        Ok(self
            .data
            .tau
            .rows(JOINT_V_OFFSET, self.model.n_joints)
            .into_owned())
    }

    /// Commands every joint to `targets` (configuration order) with the servos already deflected
    /// to the current configuration, i.e. the plant starts at its loaded servo equilibrium.
    pub fn hold_with_current_sag(&mut self, targets: &[f64]) {
        for (k, &target) in targets.iter().enumerate().take(self.model.n_joints) {
            self.joint_targets[k] = target;
            self.servo_deflection[k] = self.q[JOINT_Q_OFFSET + k] - target;
        }
    }

    /// What the controller measures now.
    pub fn measurement(&self) -> PlantMeasurement<'_> {
        PlantMeasurement {
            time_s: self.time_s,
            q: self.q.as_slice(),
            v: self.v.as_slice(),
            joint_targets_rad: self.joint_targets.as_slice(),
            servo_deflection_rad: self.servo_deflection.as_slice(),
            jets: self.jets,
        }
    }

    /// Position gain of each joint's servo (configuration order).
    pub fn servo_kp(&self) -> &DVector<f64> {
        &self.kp
    }

    /// The CoM (world) of the plant's own robot now (refreshes kinematics and CoM in `data`):
    /// the same bits as the controller's model gets for its measured CoM from the centroidal
    /// momentum, whose CoM sums the same first moments (r + R c)·m in the same order, without
    /// the velocities and inertias that needs.
    pub fn com_m(&mut self) -> Result<Vector3<f64>, PlantError> {
        center_of_mass(&self.model, &mut self.data, self.q.as_slice())?;
        Ok(self.data.com)
    }

    /// Kinematic snapshot (refreshes kinematics, CoM and momentum in `data`).
    pub fn state(&mut self) -> Result<PlantState, PlantError> {
        let (q, v) = (self.q.as_slice(), self.v.as_slice());
        forward_kinematics(&self.model, &mut self.data, q, Some(v))?;
        centroidal_momentum(&self.model, &mut self.data, q, v)?;
        let (base, twist, jet_positions_m, jet_axes) = self.base_and_jet_poses()?;
        let mass = self.data.mass_kg;
        Ok(PlantState {
            com_m: self.data.com,
            com_velocity_m_s: self.data.centroidal_momentum.fixed_rows::<3>(0) / mass,
            base_rotation: base.rotation,
            base_position_m: base.translation,
            base_velocity_m_s: twist.fixed_rows::<3>(0).into_owned(),
            base_omega_world: twist.fixed_rows::<3>(3).into_owned(),
            jet_positions_m,
            jet_axes,
        })
    }
}
