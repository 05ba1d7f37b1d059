//! Shared test helpers: the public iRonCub-Mk3 model (read from ../shared/reference), seeded
//! random states and finite-difference tools.
#![allow(dead_code)]

use jc_dynamics::{Data, Model, Se3, forward_kinematics, frame_placement};
use nalgebra::{DVector, Matrix3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use jc_testkit::{reference_urdf, reference_urdf_robot};

pub fn reference_model() -> Model {
    Model::from_robot(&reference_urdf_robot()).expect("dynamics model builds")
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A random configuration: base within `base_range_m` of the origin with a uniformly random
/// attitude, joints uniform within their limits (±π when continuous).
pub fn random_q(model: &Model, rng: &mut ChaCha8Rng, base_range_m: f64) -> DVector<f64> {
    let mut q = DVector::zeros(model.nq);
    for k in 0..3 {
        q[k] = rng.random_range(-base_range_m..=base_range_m);
    }
    // Uniform random rotation (Shoemake).
    let (u1, u2, u3): (f64, f64, f64) = (
        rng.random_range(0.0..1.0),
        rng.random_range(0.0..1.0),
        rng.random_range(0.0..1.0),
    );
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let quat = [
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    ];
    q.as_mut_slice()[3..7].copy_from_slice(&quat);
    for k in 0..model.n_joints {
        let (lo, hi) = model.joint_limits[k]
            .map(|l| (l.lower_rad, l.upper_rad))
            .unwrap_or((-std::f64::consts::PI, std::f64::consts::PI));
        q[7 + k] = rng.random_range(lo..=hi);
    }
    q
}

/// A random vector with entries uniform in ±`scale`.
pub fn random_vec(n: usize, rng: &mut ChaCha8Rng, scale: f64) -> DVector<f64> {
    DVector::from_fn(n, |_, _| rng.random_range(-scale..=scale))
}

/// `q ⊕ v·t`.
pub fn integrate(model: &Model, q: &DVector<f64>, v: &DVector<f64>, t: f64) -> DVector<f64> {
    let mut out = q.clone();
    model
        .integrate(q.as_slice(), v.as_slice(), t, out.as_mut_slice())
        .unwrap();
    out
}

/// World placement of a frame at `q`.
pub fn placement_at(model: &Model, data: &mut Data, q: &DVector<f64>, frame: usize) -> Se3 {
    forward_kinematics(model, data, q.as_slice(), None).unwrap();
    frame_placement(model, data, frame).unwrap()
}

/// The rotation vector of a rotation matrix (SO(3) logarithm).
pub fn log3(r: &Matrix3<f64>) -> Vector3<f64> {
    UnitQuaternion::from_matrix(r).scaled_axis()
}

/// Largest absolute entry.
pub fn max_abs<'a>(it: impl IntoIterator<Item = &'a f64>) -> f64 {
    it.into_iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// Max-norm of a − b divided by the max-norm of b (relative error as the tests state it).
pub fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let diff = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    diff / max_abs(b).max(1e-300)
}
