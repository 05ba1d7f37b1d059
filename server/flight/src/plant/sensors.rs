//! What the controller's sensors make of the plant in a scenario: the plant's measurement
//! delayed by whole physics steps and with white Gaussian noise on the base position, attitude,
//! rate and velocity, the joints and the thrusts (`docs/flight.md`, "How a scenario perturbs the
//! plant"). The delay line is a ring of readings sized at construction; reading and recording
//! allocate nothing.

use nalgebra::{DVector, UnitQuaternion, Vector3};

use jc_dynamics::JOINT_Q_OFFSET;

use super::{PHYSICS_DT_S, Plant, PlantMeasurement};
use crate::jets::{JetState, NUM_JETS};
use crate::perturbation::{MeasurementNoise, NoiseStream, Perturbation, stream};

/// One reading of the plant's state.
#[derive(Debug, Clone)]
struct Reading {
    q: DVector<f64>,
    v: DVector<f64>,
    deflection: DVector<f64>,
    jets: [JetState; NUM_JETS],
}

impl Reading {
    fn of(m: &PlantMeasurement) -> Self {
        Self {
            q: DVector::from_column_slice(m.q),
            v: DVector::from_column_slice(m.v),
            deflection: DVector::from_column_slice(m.servo_deflection_rad),
            jets: m.jets,
        }
    }

    fn copy_from(&mut self, m: &PlantMeasurement) {
        self.q.copy_from_slice(m.q);
        self.v.copy_from_slice(m.v);
        self.deflection.copy_from_slice(m.servo_deflection_rad);
        self.jets = m.jets;
    }
}

/// The sensor chain between the plant and the controller.
#[derive(Debug, Clone)]
pub struct Sensors {
    noise: MeasurementNoise,
    /// Readings of the last `delay_steps + 1` physics steps, `latest` the newest.
    ring: Vec<Reading>,
    latest: usize,
    /// The reading handed to the controller (delayed copy plus noise).
    out: Reading,
    streams: [NoiseStream; 6],
}

impl Sensors {
    /// The sensors of `perturbation` on `plant`, their delay line filled with its state now.
    pub fn new(plant: &Plant, perturbation: &Perturbation) -> Self {
        let m = plant.measurement();
        let delay_steps = (perturbation.delay_ms * 1e-3 / PHYSICS_DT_S).round() as usize;
        let reading = Reading::of(&m);
        let seed = perturbation.seed;
        Self {
            noise: perturbation.noise,
            ring: vec![reading.clone(); delay_steps + 1],
            latest: 0,
            out: reading,
            streams: [
                stream::BASE_ATTITUDE,
                stream::BASE_RATE,
                stream::BASE_VELOCITY,
                stream::JOINTS,
                stream::THRUST,
                stream::BASE_POSITION,
            ]
            .map(|k| NoiseStream::new(seed, k)),
        }
    }

    /// The delay in physics steps.
    pub fn delay_steps(&self) -> usize {
        self.ring.len() - 1
    }

    /// Records the plant's state after a physics step (a no-op without delay).
    pub fn record(&mut self, plant: &Plant) {
        if self.ring.len() > 1 {
            self.latest = (self.latest + 1) % self.ring.len();
            self.ring[self.latest].copy_from(&plant.measurement());
        }
    }

    /// What the controller reads now: the state of `delay_steps` physics steps ago (the oldest
    /// in the ring) with noise, the current time and joint commands (the controller's own).
    pub fn read<'a>(&'a mut self, plant: &'a Plant) -> PlantMeasurement<'a> {
        let now = plant.measurement();
        if self.ring.len() > 1 {
            let oldest = (self.latest + 1) % self.ring.len();
            let (ring, out) = (&self.ring, &mut self.out);
            out.q.copy_from(&ring[oldest].q);
            out.v.copy_from(&ring[oldest].v);
            out.deflection.copy_from(&ring[oldest].deflection);
            out.jets = ring[oldest].jets;
        } else {
            self.out.copy_from(&now);
        }
        self.add_noise();
        PlantMeasurement {
            time_s: now.time_s,
            q: self.out.q.as_slice(),
            v: self.out.v.as_slice(),
            joint_targets_rad: now.joint_targets_rad,
            servo_deflection_rad: self.out.deflection.as_slice(),
            jets: self.out.jets,
        }
    }

    /// Adds each channel's noise to `out`; a channel at σ = 0 is left untouched (and draws
    /// nothing from its stream).
    fn add_noise(&mut self) {
        let n = self.noise;
        let [att, rate, vel, joints, thrust, pos] = &mut self.streams;
        let q = &mut self.out.q;
        let v = &mut self.out.v;
        if n.base_position_m > 0.0 {
            for k in 0..3 {
                q[k] += n.base_position_m * pos.normal();
            }
        }
        if n.base_attitude_rad > 0.0 {
            let e = n.base_attitude_rad * Vector3::new(att.normal(), att.normal(), att.normal());
            let r =
                UnitQuaternion::new_normalize(nalgebra::Quaternion::new(q[6], q[3], q[4], q[5]));
            let c = (UnitQuaternion::from_scaled_axis(e) * r)
                .into_inner()
                .coords;
            q[3] = c.x;
            q[4] = c.y;
            q[5] = c.z;
            q[6] = c.w;
        }
        if n.base_velocity_m_s > 0.0 {
            for k in 0..3 {
                v[k] += n.base_velocity_m_s * vel.normal();
            }
        }
        if n.base_rate_rad_s > 0.0 {
            for k in 3..6 {
                v[k] += n.base_rate_rad_s * rate.normal();
            }
        }
        if n.joints_rad > 0.0 {
            for k in JOINT_Q_OFFSET..q.len() {
                q[k] += n.joints_rad * joints.normal();
            }
        }
        if n.thrust_n > 0.0 {
            for j in &mut self.out.jets {
                j.thrust_n += n.thrust_n * thrust.normal();
            }
        }
    }
}
