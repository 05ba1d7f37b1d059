//! One scenario's plant perturbation: the concrete values, already drawn, by which the plant a
//! flight flies differs from the nominal model its controller keeps (`docs/flight.md`, "How a
//! scenario perturbs the plant"). Plain, serialisable data; [`Perturbation::default`] is all
//! zero, the nominal flight.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use jc_model::Robot;

use crate::jets::NUM_JETS;

/// Standard deviations (σ) of the white Gaussian noise added to what the controller measures;
/// zero is no noise.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MeasurementNoise {
    /// Base position (m, each world axis).
    pub base_position_m: f64,
    /// Base attitude (rad, a rotation vector about the world axes).
    pub base_attitude_rad: f64,
    /// Base angular rate (rad/s).
    pub base_rate_rad_s: f64,
    /// Base linear velocity (m/s).
    pub base_velocity_m_s: f64,
    /// Joint positions (rad).
    pub joints_rad: f64,
    /// Measured thrust of each jet (N).
    pub thrust_n: f64,
}

/// A gust: a random force on the base, a first-order Gauss–Markov process per world axis (its
/// own seeded stream), stationary with standard deviation `amplitude_n` and correlation time
/// `time_scale_s`. Zero amplitude is no gust.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Gust {
    /// Stationary standard deviation of each axis' force (N).
    pub amplitude_n: f64,
    /// Correlation time (s) of the process (> 0 when `amplitude_n` > 0).
    pub time_scale_s: f64,
}

/// The concrete perturbation of one scenario. Relative errors are fractions (0.1 is +10 %);
/// every field at zero is the nominal flight, bit for bit.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Perturbation {
    /// Per jet (the robot's jet order): relative thrust gain error; the jet produces
    /// (1 + g) × its model's thrust.
    pub thrust_gain: [f64; NUM_JETS],
    /// Per jet: relative error of the jet's time constant; the jet's dynamics run (1 + s) times
    /// slower (the polynomial model and the lab network step dt / (1 + s) of their own time per
    /// physics step dt).
    pub jet_lag_scale: [f64; NUM_JETS],
    /// Per jet: thrust-axis misalignment, two tilt angles (deg) about the jet frame's x and y
    /// axes, applied in that order.
    pub jet_tilt_deg: [[f64; 2]; NUM_JETS],
    /// Relative error of the total mass: every link's mass (and inertia) × (1 + m).
    pub mass: f64,
    /// Per link, in the robot's link order: relative mass error of that link (mass and inertia
    /// × (1 + e)), on top of `mass`. Empty is none; otherwise one entry per link.
    pub link_mass: Vec<f64>,
    /// Displacement (m) of the whole robot's CoM in the root link's frame, made by moving the
    /// root link's own CoM by this × total mass / root link mass.
    pub com_shift_m: [f64; 3],
    /// Relative error of every link's rotational inertia about its CoM: × (1 + i).
    pub inertia_scale: f64,
    /// Relative error of every joint servo's position gain: kp × (1 + k).
    pub servo_gain: f64,
    /// Noise on what the controller measures.
    pub noise: MeasurementNoise,
    /// Delay (ms) of what the controller measures, rounded to whole physics steps (1 ms).
    pub delay_ms: f64,
    /// Constant wind force on the base (N, world axes).
    pub wind_n: [f64; 3],
    /// Random gusts on the base on top of the wind.
    pub gust: Gust,
    /// Offset of the start's base position (m, world) after the settle.
    pub start_position_m: [f64; 3],
    /// Offset of the start's base attitude (rad, a rotation vector in world axes) after the
    /// settle.
    pub start_attitude_rad: [f64; 3],
    /// Seed of this scenario's noise and gust streams.
    pub seed: u64,
}

/// A perturbation that no plant can fly: names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("perturbation {field}: {problem}")]
pub struct PerturbationError {
    pub field: String,
    pub problem: String,
}

fn check(ok: bool, field: &str, problem: &str) -> Result<(), PerturbationError> {
    if ok {
        Ok(())
    } else {
        Err(PerturbationError {
            field: field.to_string(),
            problem: problem.to_string(),
        })
    }
}

/// Finite and above −1 (a relative error that keeps the quantity positive).
fn relative(x: f64, field: &str) -> Result<(), PerturbationError> {
    check(
        x.is_finite() && x > -1.0,
        field,
        &format!("{x} must be a finite relative error above -1"),
    )
}

fn non_negative(x: f64, field: &str) -> Result<(), PerturbationError> {
    check(
        x.is_finite() && x >= 0.0,
        field,
        &format!("{x} must be finite and not negative"),
    )
}

fn finite(xs: &[f64], field: &str) -> Result<(), PerturbationError> {
    check(
        xs.iter().all(|x| x.is_finite()),
        field,
        &format!("{xs:?} must be finite"),
    )
}

/// Delays above this (ms) are refused: the measurement ring buffer is sized for it.
pub const MAX_DELAY_MS: f64 = 200.0;

impl Perturbation {
    /// True when every field is zero (the nominal flight).
    pub fn is_nominal(&self) -> bool {
        *self
            == Self {
                seed: self.seed,
                ..Self::default()
            }
    }

    /// Checks the values without a robot (the per-link count is checked against the robot when
    /// the plant is built).
    pub fn validate(&self) -> Result<(), PerturbationError> {
        for j in 0..NUM_JETS {
            relative(self.thrust_gain[j], &format!("thrust_gain[{j}]"))?;
            relative(self.jet_lag_scale[j], &format!("jet_lag_scale[{j}]"))?;
            finite(&self.jet_tilt_deg[j], &format!("jet_tilt_deg[{j}]"))?;
            check(
                self.jet_tilt_deg[j].iter().all(|a| a.abs() < 90.0),
                &format!("jet_tilt_deg[{j}]"),
                "tilts must stay below 90 deg",
            )?;
        }
        relative(self.mass, "mass")?;
        for (k, &e) in self.link_mass.iter().enumerate() {
            relative(e, &format!("link_mass[{k}]"))?;
        }
        finite(&self.com_shift_m, "com_shift_m")?;
        relative(self.inertia_scale, "inertia_scale")?;
        relative(self.servo_gain, "servo_gain")?;
        let n = &self.noise;
        non_negative(n.base_position_m, "noise.base_position_m")?;
        non_negative(n.base_attitude_rad, "noise.base_attitude_rad")?;
        non_negative(n.base_rate_rad_s, "noise.base_rate_rad_s")?;
        non_negative(n.base_velocity_m_s, "noise.base_velocity_m_s")?;
        non_negative(n.joints_rad, "noise.joints_rad")?;
        non_negative(n.thrust_n, "noise.thrust_n")?;
        non_negative(self.delay_ms, "delay_ms")?;
        check(
            self.delay_ms <= MAX_DELAY_MS,
            "delay_ms",
            &format!(
                "{} ms is above the limit of {MAX_DELAY_MS} ms",
                self.delay_ms
            ),
        )?;
        finite(&self.wind_n, "wind_n")?;
        non_negative(self.gust.amplitude_n, "gust.amplitude_n")?;
        non_negative(self.gust.time_scale_s, "gust.time_scale_s")?;
        check(
            self.gust.amplitude_n == 0.0 || self.gust.time_scale_s > 0.0,
            "gust.time_scale_s",
            "must be positive when gust.amplitude_n is",
        )?;
        finite(&self.start_position_m, "start_position_m")?;
        finite(&self.start_attitude_rad, "start_attitude_rad")?;
        Ok(())
    }
}

impl Perturbation {
    /// True when the plant's robot is the controller's (no mass, CoM, inertia or servo error).
    pub fn keeps_robot(&self) -> bool {
        self.mass == 0.0
            && self.link_mass.iter().all(|&e| e == 0.0)
            && self.com_shift_m == [0.0; 3]
            && self.inertia_scale == 0.0
            && self.servo_gain == 0.0
    }

    /// True when the jets are the model's (no gain, lag or tilt error).
    pub fn keeps_jets(&self) -> bool {
        self.thrust_gain == [0.0; NUM_JETS]
            && self.jet_lag_scale == [0.0; NUM_JETS]
            && self.jet_tilt_deg == [[0.0; 2]; NUM_JETS]
    }

    /// True when the controller measures the plant as it is (no noise, no delay).
    pub fn keeps_measurement(&self) -> bool {
        self.noise == MeasurementNoise::default() && self.delay_ms == 0.0
    }

    /// [`Self::validate`], and the per-link entries against `robot`'s links.
    pub fn validate_for(&self, robot: &Robot) -> Result<(), PerturbationError> {
        self.validate()?;
        check(
            self.link_mass.is_empty() || self.link_mass.len() == robot.links.len(),
            "link_mass",
            &format!(
                "has {} entries, the robot {} links",
                self.link_mass.len(),
                robot.links.len()
            ),
        )
    }

    /// The robot the plant flies: `nominal` with this perturbation's mass, CoM, inertia and
    /// servo errors. Every factor is positive, so each inertia tensor stays positive definite
    /// and keeps its triangle inequalities; moving a CoM leaves the tensor (about the CoM) as
    /// it is.
    pub fn plant_robot(&self, nominal: &Robot) -> Result<Robot, PerturbationError> {
        self.validate_for(nominal)?;
        let mut robot = nominal.clone();
        for (k, link) in robot.links.iter_mut().enumerate() {
            let per_link = self.link_mass.get(k).copied().unwrap_or(0.0);
            let mass_factor = (1.0 + self.mass) * (1.0 + per_link);
            let i = &mut link.inertial;
            i.mass_kg *= mass_factor;
            i.inertia_kgm2 *= mass_factor * (1.0 + self.inertia_scale);
        }
        if self.com_shift_m != [0.0; 3] {
            let total: f64 = robot.links.iter().map(|l| l.inertial.mass_kg).sum();
            let root = &mut robot.links[0].inertial;
            if root.mass_kg <= 0.0 {
                return Err(PerturbationError {
                    field: "com_shift_m".into(),
                    problem: "the robot's root link has no mass to move".into(),
                });
            }
            root.com_m += Vector3::from(self.com_shift_m) * (total / root.mass_kg);
        }
        for servo in robot.servos.values_mut() {
            servo.kp_nm_per_rad *= 1.0 + self.servo_gain;
        }
        Ok(robot)
    }
}

/// A small deterministic random stream (SplitMix64, Steele, Lea & Flood 2014) with standard
/// normal draws by the Box–Muller transform. Each stream is seeded from a scenario's seed and
/// a stream index, so a channel's draws do not depend on which other channels are on.
#[derive(Debug, Clone, Copy)]
pub struct NoiseStream {
    state: u64,
    spare: Option<f64>,
}

/// Stream indices of a scenario's random channels.
pub mod stream {
    pub const BASE_ATTITUDE: u64 = 0;
    pub const BASE_RATE: u64 = 1;
    pub const BASE_VELOCITY: u64 = 2;
    pub const JOINTS: u64 = 3;
    pub const THRUST: u64 = 4;
    /// Gusts: this and the next two, one per world axis.
    pub const GUST: u64 = 5;
    pub const BASE_POSITION: u64 = 8;
}

impl NoiseStream {
    /// Stream `index` of the scenario seeded `seed`.
    pub fn new(seed: u64, index: u64) -> Self {
        let mut s = Self {
            state: seed ^ index.wrapping_add(1).wrapping_mul(0xD1B5_4A32_D192_ED03),
            spare: None,
        };
        // Decorrelate nearby seeds before the first draw.
        s.next_u64();
        s
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1]: never 0, so its logarithm is finite.
    fn uniform_open(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal draw.
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let r = (-2.0 * self.uniform_open().ln()).sqrt();
        let phi = std::f64::consts::TAU * self.uniform_open();
        self.spare = Some(r * phi.sin());
        r * phi.cos()
    }
}

/// The gust force of a [`Gust`] at a fixed time step: per world axis the exact discretisation
/// x⁺ = a·x + σ·√(1 − a²)·w of the Gauss–Markov process (a = e^(−dt/τ)), started from its
/// stationary distribution.
#[derive(Debug, Clone, Copy)]
pub struct GustProcess {
    force_n: [f64; 3],
    decay: f64,
    drive: f64,
    streams: [NoiseStream; 3],
}

impl GustProcess {
    /// The process of `gust` stepped every `dt_s`, its streams from `seed`; `None` for no gust.
    pub fn new(gust: &Gust, seed: u64, dt_s: f64) -> Option<Self> {
        if gust.amplitude_n == 0.0 {
            return None;
        }
        let decay = (-dt_s / gust.time_scale_s).exp();
        let mut streams = [0, 1, 2].map(|k| NoiseStream::new(seed, stream::GUST + k));
        let force_n = [0, 1, 2].map(|k| gust.amplitude_n * streams[k].normal());
        Some(Self {
            force_n,
            decay,
            drive: gust.amplitude_n * (1.0 - decay * decay).sqrt(),
            streams,
        })
    }

    /// The force now (N, world).
    pub fn force_n(&self) -> Vector3<f64> {
        Vector3::from(self.force_n)
    }

    /// Advances one time step.
    pub fn step(&mut self) {
        for k in 0..3 {
            self.force_n[k] = self.decay * self.force_n[k] + self.drive * self.streams[k].normal();
        }
    }
}
