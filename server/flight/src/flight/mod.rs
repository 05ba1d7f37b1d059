//! A whole flight: trim, the closed loop (MPC at its period, physics at 1 ms), stop conditions,
//! objectives, diagnostics and the replay log; `backend` picks the QP backend by name.

mod backend;
mod tick_stats;

use std::time::Instant;

use nalgebra::{SVector, Vector3};
use serde::{Deserialize, Serialize};

use jc_model::Robot;

pub use crate::diagnostics::{Diagnostics, TimedDiagnostics, Timings};
use crate::jets::{JetModel, NUM_JETS};
use crate::lab_jet::LabJets;
use crate::mpc::MpcError;
use crate::mpc::controller::{Measurement, Mpc, MpcConfig, TickReport};
use crate::mpc::operating_point::NominalModel;
use crate::mpc::weights::WeightMultipliers;
use crate::objectives::{
    OBJECTIVE_DT_S, ObjectiveAccumulator, ObjectiveBound, ObjectiveSample, Objectives,
    thrust_power_w,
};
use crate::options::{FlightOptions, OptionsError};
use crate::perturbation::{GustProcess, Perturbation, PerturbationError};
use crate::plant::sensors::Sensors;
use crate::plant::{
    ARM_JOINTS, FlightLog, JetDrive, JetErrors, JetPlant, PHYSICS_DT_S, Plant, PlantError,
    log_sample, settled_plant,
};
use crate::qp::{QpSolver, QpStatus};
use crate::sizes::NS;
use crate::trajectory::Track;
pub use backend::{QpBackend, fly_with, fly_with_until};
pub use tick_stats::{InputGroups, KernelTime, SOLVES_CAP, TickClass, TickStats};

/// CoM error (m) beyond which a flight has failed.
pub const MAX_COM_ERROR_M: f64 = 2.5;

/// A horizontal push on the chest (tests of disturbance rejection).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Push {
    pub start_s: f64,
    pub duration_s: f64,
    pub force_world_n: [f64; 3],
}

/// What to fly and how.
#[derive(Debug, Clone)]
pub struct FlightSettings {
    pub track: Track,
    pub weights: WeightMultipliers,
    pub mpc_period_s: f64,
    /// Replay log rate (Hz); `None` for no log.
    pub log_rate_hz: Option<f64>,
    pub push: Option<Push>,
    /// Flight duration (s); defaults to the track's end.
    pub duration_s: Option<f64>,
    /// Plant jet and MPC prediction model.
    pub options: FlightOptions,
    /// How the plant differs from the controller's nominal model (zero: the nominal flight).
    pub perturbation: Perturbation,
}

/// Errors that prevent a flight from starting (a failed flight is a result, not an error).
#[derive(Debug, thiserror::Error)]
pub enum FlightError {
    #[error(transparent)]
    Plant(#[from] PlantError),
    #[error(transparent)]
    Mpc(#[from] MpcError),
    #[error(transparent)]
    Options(#[from] OptionsError),
    #[error(transparent)]
    Perturbation(#[from] PerturbationError),
    #[error("flight settings: {0}")]
    Settings(String),
}

/// Result of one flight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightResult {
    /// Objectives over the flown part (None when not even one sample was taken).
    pub objectives: Option<Objectives>,
    /// The deterministic diagnostics: with the objectives, what a flight gives.
    pub diagnostics: Diagnostics,
    /// Wall-clock measurements, kept apart since they differ on every run.
    pub timings: Timings,
    /// Where the MPC ticks went inside the QP backend (counts and times; not stored by studies).
    #[serde(default)]
    pub tick: TickStats,
    pub log: Option<FlightLog>,
}

impl FlightResult {
    /// The diagnostics and timings as one value (their JSON form).
    pub fn timed_diagnostics(&self) -> TimedDiagnostics {
        TimedDiagnostics {
            diagnostics: self.diagnostics.clone(),
            timings: self.timings,
        }
    }
}

/// One flight's closed loop, advanced one MPC tick at a time (what [`fly`] runs); every call
/// after construction is allocation-free.
pub struct ClosedLoop<S: QpSolver> {
    pub plant: Plant,
    pub mpc: Mpc<S>,
    /// Arm joint limits in MPC order (rad).
    lower: SVector<f64, NS>,
    upper: SVector<f64, NS>,
    steps_per_tick: usize,
    /// The sensor chain of a perturbed measurement (`None`: the controller reads the plant as
    /// it is).
    sensors: Option<Sensors>,
    /// Constant wind (N, world) and the gust process on top of it.
    wind_n: Vector3<f64>,
    gust: Option<GustProcess>,
    /// The plant's true CoM at the settled start, before any initial-state offset: where the
    /// track starts in the world.
    com_origin: Vector3<f64>,
    /// Whether the controller's measured CoM is the plant's true one bit for bit: the plant is
    /// the controller's own robot (the same dynamics model) read without sensor errors, so both
    /// come from the same computation on the same state.
    measured_com_is_true: bool,
}

impl<S: QpSolver> ClosedLoop<S> {
    /// The robot at its airborne trim, throttles at the trim thrusts, the MPC configured on
    /// `solver` with `weights` and period `mpc_period_s`.
    pub fn new(
        robot: &Robot,
        weights: WeightMultipliers,
        mpc_period_s: f64,
        solver: S,
    ) -> Result<Self, FlightError> {
        Self::with_options(
            robot,
            weights,
            mpc_period_s,
            &FlightOptions::default(),
            solver,
        )
    }

    /// [`Self::new`] with the plant jet and prediction model of `options` (reads the jet
    /// network's checkpoint for `lab-nn`). With the network the start throttles are the ones
    /// that hold the trim thrusts steady on the network, so the plant starts at rest; the MPC's
    /// own model expects other thrusts from them and corrects from the first tick.
    pub fn with_options(
        robot: &Robot,
        weights: WeightMultipliers,
        mpc_period_s: f64,
        options: &FlightOptions,
        solver: S,
    ) -> Result<Self, FlightError> {
        Self::with_perturbation(
            robot,
            weights,
            mpc_period_s,
            options,
            &Perturbation::default(),
            solver,
        )
    }

    /// [`Self::with_options`] on a plant that differs from `robot` by `perturbation`, the
    /// controller keeping `robot` as its nominal model (`docs/flight.md`, "How a scenario
    /// perturbs the plant"): the plant is the perturbed robot settled at the trim solved on the
    /// nominal one, its jets, servos, sensors and the air as the perturbation has them, and the
    /// initial-state offset applied after the controller took the settled start as its
    /// reference.
    pub fn with_perturbation(
        robot: &Robot,
        weights: WeightMultipliers,
        mpc_period_s: f64,
        options: &FlightOptions,
        perturbation: &Perturbation,
        solver: S,
    ) -> Result<Self, FlightError> {
        perturbation.validate_for(robot)?;
        let net = options.load_network()?;
        let perturbed;
        let plant_robot = if perturbation.keeps_robot() {
            robot
        } else {
            perturbed = perturbation.plant_robot(robot)?;
            &perturbed
        };
        // The start trim is solved on the robot the controller models, so that it starts at the
        // thrusts it expects; the plant settles into its own servo equilibrium there.
        let (mut plant, trim_thrusts) = settled_plant(plant_robot, robot)?;
        let jet_model = JetModel::lab();
        let mut throttle = [0.0; NUM_JETS];
        for j in 0..NUM_JETS {
            let held = match &net {
                Some(net) => net
                    .static_throttle(trim_thrusts[j])
                    .map_err(|e| e.to_string()),
                None => jet_model
                    .steady_throttle_pct(trim_thrusts[j])
                    .map_err(|e| e.to_string()),
            };
            throttle[j] =
                held.map_err(|e| FlightError::Settings(format!("trim thrust of jet {j}: {e}")))?;
        }
        if let Some(net) = net {
            plant.set_jet_plant(JetPlant::LabNn(Box::new(LabJets::new(net, trim_thrusts))));
        }
        if !perturbation.keeps_jets() {
            plant.set_jet_errors(JetErrors::new(
                perturbation.thrust_gain,
                perturbation.jet_lag_scale,
                perturbation.jet_tilt_deg,
            ));
        }
        plant.drive = JetDrive::Throttle(throttle);
        let mut lower = SVector::<f64, NS>::zeros();
        let mut upper = SVector::<f64, NS>::zeros();
        for (c, name) in ARM_JOINTS.iter().enumerate() {
            let j = &robot.joints[robot
                .joint_index(name)
                .map_err(|e| FlightError::Settings(e.to_string()))?];
            let l = j
                .limits
                .ok_or_else(|| FlightError::Settings(format!("arm joint {name} has no limits")))?;
            lower[c] = l.lower_rad;
            upper[c] = l.upper_rad;
        }
        let config = MpcConfig {
            period_s: mpc_period_s,
            weights,
            arm_lower_rad: lower,
            arm_upper_rad: upper,
            model: options.mpc_model,
        };
        // The controller's own (nominal) model of the robot, its locked-body reference posture
        // the one measured now; its references start from the settled start as it sees it.
        let mut nominal = NominalModel::new(robot, &plant.measurement())?;
        let start = nominal.measure(options.mpc_model, &plant.measurement(), &trim_thrusts)?;
        let arm_targets =
            SVector::<f64, NS>::from_fn(|c, _| plant.joint_targets[plant.arm_joint_indices()[c]]);
        let mpc = Mpc::new(config, solver, nominal, &start, arm_targets, throttle)?;
        let com_origin = plant.com_m()?;
        offset_start(&mut plant, perturbation);
        let sensors =
            (!perturbation.keeps_measurement()).then(|| Sensors::new(&plant, perturbation));
        let wind_n = Vector3::from(perturbation.wind_n);
        plant.wind_force_world = wind_n;
        let gust = GustProcess::new(&perturbation.gust, perturbation.seed, PHYSICS_DT_S);
        let mut cl = Self {
            plant,
            mpc,
            lower,
            upper,
            steps_per_tick: (mpc_period_s / PHYSICS_DT_S).round() as usize,
            sensors,
            wind_n,
            gust,
            com_origin,
            measured_com_is_true: perturbation.keeps_robot() && perturbation.keeps_measurement(),
        };
        cl.update_wind();
        Ok(cl)
    }

    /// The plant's wind force: the constant wind plus the gust now.
    fn update_wind(&mut self) {
        if let Some(g) = &self.gust {
            self.plant.wind_force_world = self.wind_n + g.force_n();
        }
    }

    /// The CoM reference (world) at absolute time `t_s` as the objectives measure it: the track
    /// from the plant's true CoM at the settled start.
    pub fn com_reference(&self, track: &Track, t_s: f64) -> Vector3<f64> {
        self.com_origin + track.sample(t_s).0
    }

    /// The plant's true CoM now (its own robot's, not the controller's model's).
    pub fn true_com_m(&mut self) -> Result<Vector3<f64>, PlantError> {
        self.plant.com_m()
    }

    /// [`Self::true_com_m`] given `m`, this closed loop's measurement of the plant as it is now
    /// ([`Self::measure`], no step since): its CoM where that is the true one bit for bit, so the
    /// kinematics are not evaluated a second time at the same state.
    pub fn true_com_given(&mut self, m: &Measurement) -> Result<Vector3<f64>, PlantError> {
        if self.measured_com_is_true {
            Ok(m.com_m)
        } else {
            self.plant.com_m()
        }
    }

    /// Reads the plant's measurement and hands it to the controller, which evaluates its
    /// operating point on its nominal model at that state (Λ at the current thrusts).
    pub fn measure(&mut self) -> Result<Measurement, MpcError> {
        match &mut self.sensors {
            None => {
                let thrusts = self.plant.thrusts_n();
                self.mpc.measure(&self.plant.measurement(), &thrusts)
            }
            Some(sensors) => {
                let reading = sensors.read(&self.plant);
                let thrusts = reading.jets.map(|j| j.thrust_n);
                self.mpc.measure(&reading, &thrusts)
            }
        }
    }

    /// Runs the MPC on `m` and hands its commands to the plant; also returns how many arm
    /// joints are commanded to a limit.
    pub fn control(&mut self, m: &Measurement, track: &Track) -> (TickReport, u64) {
        let report = self.mpc.tick(m, track);
        let cmd = *self.mpc.commands();
        let mut at_limit = 0;
        for (c, &k) in self.plant.arm_joint_indices().clone().iter().enumerate() {
            let target = cmd.arm_joint_targets_rad[c];
            self.plant.joint_targets[k] = target;
            if target <= self.lower[c] + 1e-9 || target >= self.upper[c] - 1e-9 {
                at_limit += 1;
            }
        }
        self.plant.drive = JetDrive::Throttle(cmd.throttle_pct);
        (report, at_limit)
    }

    /// Advances the physics by one MPC period.
    pub fn advance(&mut self) -> Result<(), PlantError> {
        for _ in 0..self.steps_per_tick {
            self.plant.step()?;
            if let Some(g) = &mut self.gust {
                g.step();
            }
            self.update_wind();
            if let Some(s) = &mut self.sensors {
                s.record(&self.plant);
            }
        }
        Ok(())
    }
}

/// Moves the settled plant by the perturbation's initial-state offset: the base translated and
/// turned about its own origin (world axes).
fn offset_start(plant: &mut Plant, perturbation: &Perturbation) {
    let q = &mut plant.q;
    if perturbation.start_position_m != [0.0; 3] {
        for k in 0..3 {
            q[k] += perturbation.start_position_m[k];
        }
    }
    if perturbation.start_attitude_rad != [0.0; 3] {
        let r = nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(
            q[6], q[3], q[4], q[5],
        ));
        let turn = nalgebra::UnitQuaternion::from_scaled_axis(Vector3::from(
            perturbation.start_attitude_rad,
        ));
        let c = (turn * r).into_inner().coords;
        q[3] = c.x;
        q[4] = c.y;
        q[5] = c.z;
        q[6] = c.w;
    }
}

/// Flies `robot` along the track with the MPC on `solver`.
pub fn fly<S: QpSolver>(
    robot: &Robot,
    settings: &FlightSettings,
    solver: S,
) -> Result<FlightResult, FlightError> {
    fly_until(robot, settings, solver, |_| false)
}

/// The failure reason of a flight that [`fly_until`]'s `stop` ended; starts with this.
pub const STOPPED_REASON: &str = "stopped early";

/// [`fly`], asking `stop` at every objective sample with the running lower bound of the
/// objectives ([`ObjectiveAccumulator::lower_bound`] over the track's full sample count). When
/// it answers true the flight ends there, as a failure whose reason starts with
/// [`STOPPED_REASON`]. `stop` runs in the closed loop: it must not allocate.
pub fn fly_until<S: QpSolver>(
    robot: &Robot,
    settings: &FlightSettings,
    solver: S,
    mut stop: impl FnMut(&ObjectiveBound) -> bool,
) -> Result<FlightResult, FlightError> {
    let started = Instant::now();
    let mut cl = ClosedLoop::with_perturbation(
        robot,
        settings.weights,
        settings.mpc_period_s,
        &settings.options,
        &settings.perturbation,
        solver,
    )?;
    let duration = settings.duration_s.unwrap_or(settings.track.end_time_s());
    if !(duration.is_finite() && duration > 0.0) {
        return Err(FlightError::Settings(format!(
            "flight duration {duration} s must be positive"
        )));
    }
    let total_ticks = (duration / settings.mpc_period_s).round() as u64;
    let objective_every = (OBJECTIVE_DT_S / settings.mpc_period_s).round() as u64;
    // Samples are taken at ticks 0, every, 2·every, … below total_ticks.
    let total_samples = total_ticks.div_ceil(objective_every.max(1)) as usize;
    let log_every = settings
        .log_rate_hz
        .map(|hz| ((1.0 / hz) / settings.mpc_period_s).floor().max(1.0) as u64);
    let joint_names = cl.plant.model.joint_names.clone();
    let mut log = log_every.map(|_| FlightLog {
        joint_names: joint_names.clone(),
        samples: Vec::with_capacity((duration * settings.log_rate_hz.unwrap_or(0.0)) as usize + 2),
    });

    let mut acc = ObjectiveAccumulator::new();
    // E with the sampling phase shifted by half an interval (diagnostic).
    let mut acc_shifted = ObjectiveAccumulator::new();
    let shifted_phase = objective_every / 2;
    let mut d = Diagnostics::default();
    let mut timings = Timings::default();
    let mut tick_stats = TickStats::default();
    let mut thrust_sum = 0.0;
    let mut thrust_samples = 0u64;
    let mut failure: Option<String> = None;
    let (mut t_phys, mut t_lin, mut t_qp) = (0.0, 0.0, 0.0);
    let mut solve_sum = 0.0;
    let mut ticks_done = 0u64;
    for tick in 0..total_ticks {
        let t0 = Instant::now();
        let thrusts = cl.plant.thrusts_n();
        let m = cl.measure()?;
        // The objectives and the failure check measure the plant's true CoM against the track
        // (under a nominal perturbation these are the controller's own, bit for bit).
        let com = cl.true_com_given(&m)?;
        let com_ref = cl.com_reference(&settings.track, m.time_s);
        let err = (com - com_ref).norm();
        d.max_com_error_m = d.max_com_error_m.max(err);
        if !err.is_finite() || !cl.plant.q.iter().all(|x| x.is_finite()) {
            failure = Some(format!("non-finite state at t = {:.2} s", m.time_s));
            break;
        }
        if err > MAX_COM_ERROR_M {
            failure = Some(format!(
                "CoM error {} m above {MAX_COM_ERROR_M} m at t = {:.2} s",
                digits_above(err, MAX_COM_ERROR_M),
                m.time_s
            ));
            break;
        }
        let phase = tick % objective_every;
        if phase == 0 || phase == shifted_phase {
            let s = cl.plant.state()?;
            let power = thrust_power_w(
                &thrusts,
                &s.jet_positions_m,
                &s.jet_axes,
                &s.base_position_m,
                &s.base_velocity_m_s,
                &s.base_omega_world,
            )
            .unwrap_or(f64::NAN);
            let sample = ObjectiveSample {
                time_s: m.time_s,
                com_m: com.into(),
                com_ref_m: com_ref.into(),
                thrust_power_w: power,
            };
            if phase != 0 {
                // A bad shifted sample only loses the diagnostic.
                let _ = acc_shifted.push(&sample);
            } else if acc.push(&sample).is_err() {
                failure = Some(format!(
                    "non-finite objective sample at t = {:.2} s",
                    m.time_s
                ));
                break;
            }
            let [mse_total_m2, energy_j] = acc.lower_bound(total_samples, OBJECTIVE_DT_S);
            let bound = ObjectiveBound {
                time_s: m.time_s,
                mse_total_m2,
                energy_j,
            };
            if stop(&bound) {
                failure = Some(format!("{STOPPED_REASON} at t = {:.2} s", m.time_s));
                break;
            }
        }
        if let (Some(every), Some(log)) = (log_every, log.as_mut())
            && tick % every == 0
        {
            log.samples.push(log_sample(
                &cl.plant,
                com,
                com_ref,
                cl.mpc.commands().throttle_pct,
            ));
        }
        let t1 = Instant::now();
        t_lin += (t1 - t0).as_secs_f64();
        let (report, at_limit) = cl.control(&m, &settings.track);
        if let Some(p) = cl.mpc.solver().profile() {
            tick_stats.record(report.throttle_tick, report.solve_time_s, p);
        }
        let t2 = Instant::now();
        t_qp += (t2 - t1).as_secs_f64();
        d.qp_solves += 1;
        solve_sum += report.solve_time_s;
        timings.max_solve_s = timings.max_solve_s.max(report.solve_time_s);
        if report.status != QpStatus::Solved {
            d.qp_failures += 1;
        }
        d.joint_limit_hits += at_limit;
        let cmd = *cl.mpc.commands();
        if cmd
            .throttle_pct
            .iter()
            .any(|&u| u <= 1e-6 || u >= 100.0 - 1e-6)
        {
            d.throttle_limit_s += settings.mpc_period_s;
        }
        if let Some(p) = settings.push {
            let active = m.time_s >= p.start_s && m.time_s < p.start_s + p.duration_s;
            cl.plant.push_force_world = if active {
                Vector3::from(p.force_world_n)
            } else {
                Vector3::zeros()
            };
        }
        cl.advance()?;
        for t in cl.plant.thrusts_n() {
            d.peak_thrust_n = d.peak_thrust_n.max(t);
            thrust_sum += t;
            thrust_samples += 1;
        }
        t_phys += t2.elapsed().as_secs_f64();
        ticks_done += 1;
    }
    d.flown_s = ticks_done as f64 * settings.mpc_period_s;
    timings.mean_solve_s = if d.qp_solves > 0 {
        solve_sum / d.qp_solves as f64
    } else {
        0.0
    };
    d.mean_thrust_n = if thrust_samples > 0 {
        thrust_sum / thrust_samples as f64
    } else {
        0.0
    };
    d.qp_failures = d.qp_failures.max(cl.mpc.qp_failures);
    if failure.is_none() && d.qp_failures > 0 {
        failure = Some(format!("{} QP solves failed", d.qp_failures));
    }
    let failed_fraction = 1.0 - (d.flown_s / duration).min(1.0);
    let qp_fraction = if d.qp_solves > 0 {
        d.qp_failures as f64 / d.qp_solves as f64
    } else {
        1.0
    };
    d.violation = failed_fraction + qp_fraction;
    d.feasible = failure.is_none();
    d.failure_reason = failure;
    timings.wall_s = started.elapsed().as_secs_f64();
    timings.realtime_factor = d.flown_s / timings.wall_s.max(1e-12);
    timings.physics_s = t_phys;
    timings.linearisation_s = t_lin;
    timings.qp_s = t_qp;
    d.energy_physics_rate_j = Some(cl.plant.thrust_energy_j);
    d.energy_shifted_j = acc_shifted.finish(OBJECTIVE_DT_S).ok().map(|o| o.energy_j);
    let objectives = acc.finish(OBJECTIVE_DT_S).ok();
    Ok(FlightResult {
        objectives,
        diagnostics: d,
        timings,
        tick: tick_stats,
        log,
    })
}

/// `value` (> `limit`) printed with the fewest decimals (2 to 6) that still show it above
/// `limit`, so a failure reason never reads "2.50 m above 2.5 m".
fn digits_above(value: f64, limit: f64) -> String {
    (2..=6)
        .map(|d| format!("{value:.d$}"))
        .find(|s| s.parse::<f64>().is_ok_and(|shown| shown > limit))
        .unwrap_or_else(|| value.to_string())
}

#[cfg(test)]
mod tests {
    use super::digits_above;

    #[test]
    fn an_excess_is_printed_with_the_digits_that_show_it() {
        assert_eq!(digits_above(2.6049, 2.5), "2.60");
        assert_eq!(digits_above(2.5004, 2.5), "2.5004");
        assert_eq!(digits_above(2.500_000_01, 2.5), "2.50000001");
    }
}
