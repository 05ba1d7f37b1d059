//! One MPC tick: references at the knot times, the QP update and solve, and the command
//! bookkeeping of the multi-rate scheme (joints every tick, throttle every 0.1 s).

use nalgebra::{SVector, Vector3};

use crate::jets::{JetModel, JetState, NUM_JETS};
use crate::mpc::MpcError;
use crate::mpc::grid::{Grid, KNOTS};
use crate::mpc::model::{
    ContinuousModel, MpcModel, OperatingPoint, StateVector, idx, linearise_as,
};
use crate::mpc::operating_point::NominalModel;
use crate::mpc::problem::{MpcQp, TickData, ds_offset, v_offset, x_offset};
use crate::mpc::weights::{WeightMultipliers, Weights};
use crate::plant::PlantMeasurement;
use crate::qp::{QpSolver, QpStatus};
use crate::sizes::{NS, NV};
use crate::trajectory::Track;

/// What the controller measures at a tick (chest = body frame B).
#[derive(Debug, Clone, Copy)]
pub struct Measurement {
    pub time_s: f64,
    pub com_m: Vector3<f64>,
    /// Linear momentum in chest axes.
    pub linear_momentum_body: Vector3<f64>,
    /// Chest roll, pitch, yaw (wrapped).
    pub rpy: Vector3<f64>,
    /// Angular momentum about the CoM in chest axes.
    pub angular_momentum_body: Vector3<f64>,
    pub jets: [JetState; NUM_JETS],
    /// Measured arm joint positions (controlled joints, MPC order).
    pub arm_joints_rad: SVector<f64, NS>,
    /// Gravity scale α_g (1 in flight).
    pub alpha_g: f64,
    pub op: OperatingPoint,
}

/// The commands the MPC hands to the plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Commands {
    pub arm_joint_targets_rad: SVector<f64, NS>,
    pub throttle_pct: [f64; NUM_JETS],
}

/// Outcome of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickReport {
    pub status: QpStatus,
    pub solve_time_s: f64,
    pub throttle_tick: bool,
}

/// Static settings of the controller for one flight.
#[derive(Debug, Clone)]
pub struct MpcConfig {
    pub period_s: f64,
    pub weights: WeightMultipliers,
    /// Lower/upper limits of the 8 arm joints (rad).
    pub arm_lower_rad: SVector<f64, NS>,
    pub arm_upper_rad: SVector<f64, NS>,
    /// Prediction model.
    pub model: MpcModel,
}

/// The controller state carried across ticks.
pub struct Mpc<S: QpSolver> {
    pub grid: Grid,
    /// The controller's own model of the robot, which it evaluates its operating point on.
    nominal: NominalModel,
    weights: Weights,
    qp: MpcQp,
    solver: S,
    jet_model: JetModel,
    model: ContinuousModel,
    z: Vec<f64>,
    references: [StateVector; KNOTS],
    x0: StateVector,
    config: MpcConfig,
    com_origin: Vector3<f64>,
    rpy_ref: Vector3<f64>,
    s_init: SVector<f64, NS>,
    commands: Commands,
    v_prev: SVector<f64, NV>,
    predicted_jets: [JetState; NUM_JETS],
    rpy_turns: Vector3<f64>,
    last_rpy: Vector3<f64>,
    ticks: u64,
    pub qp_failures: u64,
}

impl<S: QpSolver> Mpc<S> {
    /// Configures the controller at the start of a flight: its nominal model, the CoM at which
    /// the track's offsets start, the attitude reference (trim), the arm commands in force (also
    /// the posture the regularisation pulls back to) and the throttles; `start` is measured on
    /// `nominal` ([`NominalModel::measure`]).
    pub fn new(
        config: MpcConfig,
        solver: S,
        nominal: NominalModel,
        start: &Measurement,
        start_arm_targets_rad: SVector<f64, NS>,
        start_throttle_pct: [f64; NUM_JETS],
    ) -> Result<Self, MpcError> {
        config.weights.validate()?;
        let grid = Grid::new(config.period_s)?;
        let weights = Weights::from_multipliers(&config.weights);
        let qp = MpcQp::new(grid.clone(), &weights);
        let jet_model = JetModel::lab();
        let n = qp.problem.num_vars();
        let mut v_prev = SVector::<f64, NV>::zeros();
        for j in 0..NV {
            v_prev[j] = jet_model.v_from_throttle_pct(start_throttle_pct[j]);
        }
        Ok(Self {
            grid,
            nominal,
            weights,
            qp,
            solver,
            jet_model,
            model: ContinuousModel::zeros(),
            z: vec![0.0; n],
            references: [StateVector::zeros(); KNOTS],
            x0: StateVector::zeros(),
            com_origin: start.com_m,
            rpy_ref: start.rpy,
            s_init: start_arm_targets_rad,
            commands: Commands {
                arm_joint_targets_rad: start_arm_targets_rad,
                throttle_pct: start_throttle_pct,
            },
            v_prev,
            predicted_jets: start.jets,
            rpy_turns: Vector3::zeros(),
            last_rpy: start.rpy,
            ticks: 0,
            qp_failures: 0,
            config,
        })
    }

    /// The controller's measurement of what the plant measured: its operating point evaluated on
    /// the nominal model at that state, Λ at `thrusts_for_lambda`.
    pub fn measure(
        &mut self,
        reading: &PlantMeasurement,
        thrusts_for_lambda: &[f64; NUM_JETS],
    ) -> Result<Measurement, MpcError> {
        self.nominal
            .measure(self.config.model, reading, thrusts_for_lambda)
    }

    /// The commands in force.
    pub fn commands(&self) -> &Commands {
        &self.commands
    }

    /// The CoM reference (world) at absolute time `t_s`.
    pub fn com_reference(&self, track: &Track, t_s: f64) -> Vector3<f64> {
        self.com_origin + track.sample(t_s).0
    }

    /// Runs one tick: linearise, update the QP, solve, and update the commands on success
    /// (on failure the previous commands are held and the failure counted).
    pub fn tick(&mut self, m: &Measurement, track: &Track) -> TickReport {
        // The lab's counter: the configure call and every `calls_per_throttle`-th after are throttle ticks.
        let throttle_tick = self
            .ticks
            .is_multiple_of(self.grid.calls_per_throttle as u64);
        self.ticks += 1;

        // Unwrap the rpy so the state is continuous across ±π.
        for k in 0..3 {
            let d = m.rpy[k] - self.last_rpy[k];
            if d > std::f64::consts::PI {
                self.rpy_turns[k] -= 1.0;
            } else if d < -std::f64::consts::PI {
                self.rpy_turns[k] += 1.0;
            }
        }
        self.last_rpy = m.rpy;
        let rpy_unwrapped = m.rpy + self.rpy_turns * std::f64::consts::TAU;

        // Jet linearisation at the measured thrusts, input gain at the previous prediction.
        let mut op = m.op;
        for j in 0..NUM_JETS {
            op.jets[j] = self.jet_model.linearise_with_gain_point(
                m.jets[j],
                self.v_prev[j],
                self.predicted_jets[j],
            );
        }
        let com_ref_now = self.com_reference(track, m.time_s);

        // Initial state, with the integral states reset to the current error (as the lab).
        let x0 = &mut self.x0;
        x0.fixed_rows_mut::<3>(idx::COM).copy_from(&m.com_m);
        x0.fixed_rows_mut::<3>(idx::LIN_MOM)
            .copy_from(&m.linear_momentum_body);
        x0.fixed_rows_mut::<3>(idx::RPY).copy_from(&rpy_unwrapped);
        x0.fixed_rows_mut::<3>(idx::ANG_MOM)
            .copy_from(&m.angular_momentum_body);
        for j in 0..NUM_JETS {
            x0[idx::THRUST + j] = m.jets[j].thrust_n;
            x0[idx::THRUST_RATE + j] = m.jets[j].rate_n_per_s;
        }
        x0.fixed_rows_mut::<3>(idx::COM_ERR)
            .copy_from(&(m.com_m - com_ref_now));
        x0.fixed_rows_mut::<3>(idx::RPY_ERR)
            .copy_from(&(rpy_unwrapped - self.rpy_ref));
        x0[idx::ALPHA_G] = m.alpha_g;
        linearise_as(
            self.config.model,
            &op,
            &self.x0,
            &com_ref_now,
            &self.rpy_ref,
            &mut self.model,
        );

        // References sampled at each knot's absolute time.
        let rt = op.rotation.transpose();
        for k in 0..KNOTS {
            let (p, v, _) = track.sample(m.time_s + self.grid.knot_time_s[k]);
            let r = &mut self.references[k];
            r.fill(0.0);
            r.fixed_rows_mut::<3>(idx::COM)
                .copy_from(&(self.com_origin + p));
            r.fixed_rows_mut::<3>(idx::LIN_MOM)
                .copy_from(&(rt * v * op.mass_kg));
            r.fixed_rows_mut::<3>(idx::RPY).copy_from(&self.rpy_ref);
        }

        let s_cmd = self.commands.arm_joint_targets_rad;
        let ds_lo = self.config.arm_lower_rad - s_cmd;
        let ds_hi = self.config.arm_upper_rad - s_cmd;
        let posture_offset = s_cmd - self.s_init;
        let tick = TickData {
            x0: &self.x0,
            references: &self.references,
            ds_lo: &ds_lo,
            ds_hi: &ds_hi,
            posture_offset: &posture_offset,
            v_prev: &self.v_prev,
            throttle_free: throttle_tick,
            v_min: self.jet_model.v_min(),
            v_max: self.jet_model.v_max(),
        };
        self.qp.update(&self.model, &tick, &self.weights);
        let status = match self.solver.solve(&self.qp.problem, &mut self.z) {
            Ok(s) => s,
            Err(_) => QpStatus::Failed,
        };
        let solve_time_s = self.solver.stats().solve_time_s;
        if status == QpStatus::Solved {
            for c in 0..NS {
                let ds = self.z[ds_offset(0) + c];
                self.commands.arm_joint_targets_rad[c] = (s_cmd[c] + ds)
                    .clamp(self.config.arm_lower_rad[c], self.config.arm_upper_rad[c]);
            }
            if throttle_tick {
                for j in 0..NV {
                    let v = self.z[v_offset(0) + j];
                    self.v_prev[j] = v;
                    self.commands.throttle_pct[j] = self.jet_model.throttle_pct_from_v(v);
                }
            }
            for j in 0..NUM_JETS {
                self.predicted_jets[j] = JetState {
                    thrust_n: self.z[x_offset(1) + idx::THRUST + j],
                    rate_n_per_s: self.z[x_offset(1) + idx::THRUST_RATE + j],
                };
            }
        } else {
            self.qp_failures += 1;
        }
        TickReport {
            status,
            solve_time_s,
            throttle_tick,
        }
    }

    /// The last QP solution (for diagnostics and equivalence tests).
    pub fn solution(&self) -> &[f64] {
        &self.z
    }

    /// The QP backend (for what it reports of its last solve).
    pub fn solver(&self) -> &S {
        &self.solver
    }

    /// The QP of the last tick.
    pub fn problem(&self) -> &crate::qp::QpProblem {
        &self.qp.problem
    }
}
