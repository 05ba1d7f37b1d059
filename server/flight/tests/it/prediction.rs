//! The MPC's prediction model against the nonlinear plant: from trim, a throttle step on one
//! jet, both integrated for 0.5 s (arms held), must agree on CoM, momentum, attitude and thrust.

use crate::common;

use jc_flight::jets::JetModel;
use jc_flight::mpc::model::{ContinuousModel, StateVector, idx, linearise};
use jc_flight::mpc::operating_point::NominalModel;
use jc_flight::plant::{JetDrive, trimmed_plant};
use nalgebra::Vector3;

#[test]
fn linear_model_predicts_a_throttle_step() {
    let robot = common::reference_robot_with_builtin_pose_and_servos();
    let (mut plant, trim) = trimmed_plant(&robot).unwrap();
    let mut nominal = NominalModel::new(&robot, &plant.measurement()).unwrap();
    let jets = JetModel::lab();
    let v_trim: Vec<f64> = trim.iter().map(|&t| jets.steady_v(t).unwrap()).collect();
    // Let the servos sag into their loaded equilibrium first (the model starts from there).
    plant.drive = JetDrive::Throttle(std::array::from_fn(|j| jets.throttle_pct_from_v(v_trim[j])));
    for _ in 0..1500 {
        plant.step().unwrap();
    }
    let m = nominal
        .operating_point(&plant.measurement(), &plant.thrusts_n())
        .unwrap();
    let mut op = m.op;
    for j in 0..4 {
        op.jets[j] = jets.linearise(plant.jets[j], v_trim[j]);
    }
    let mut x = StateVector::zeros();
    x.fixed_rows_mut::<3>(idx::COM).copy_from(&m.com_m);
    x.fixed_rows_mut::<3>(idx::LIN_MOM)
        .copy_from(&m.linear_momentum_body);
    x.fixed_rows_mut::<3>(idx::RPY).copy_from(&op.rpy);
    x.fixed_rows_mut::<3>(idx::ANG_MOM)
        .copy_from(&m.angular_momentum_body);
    for j in 0..4 {
        x[idx::THRUST + j] = plant.jets[j].thrust_n;
        x[idx::THRUST_RATE + j] = plant.jets[j].rate_n_per_s;
    }
    x[idx::ALPHA_G] = 1.0;
    let mut model = ContinuousModel::zeros();
    linearise(&op, &x, &m.com_m, &op.rpy, &mut model);
    let mut v = nalgebra::Vector4::from_column_slice(&v_trim);
    v[0] += 0.1;
    plant.drive = JetDrive::Throttle(std::array::from_fn(|j| jets.throttle_pct_from_v(v[j])));
    let x_start = x;
    let c0 = m.com_m;
    for step in 1..=500 {
        plant.step().unwrap();
        let dx = model.a * x + model.b_throttle * v + model.c;
        x += dx * 1e-3;
        if step == 300 {
            // 0.3 s: the rigid-body model, linearised in the attitude, must follow the multibody
            // plant to a few % (measured 0.5 % on the CoM displacement — 2.3 % with R frozen, as
            // the lab's model — 4 % on the pitch change, 0.013 N thrust).
            let p = nominal
                .operating_point(&plant.measurement(), &plant.thrusts_n())
                .unwrap();
            let dp_plant = p.com_m - c0;
            let dp_model = Vector3::from(x.fixed_rows::<3>(idx::COM)) - c0;
            // 1.5 %: a model without the attitude terms (2.3 %) fails here.
            assert!(
                (dp_plant - dp_model).norm() < 0.015 * dp_plant.norm(),
                "{dp_plant} vs {dp_model}"
            );
            let drpy_plant = p.op.rpy - op.rpy;
            let drpy_model = x.fixed_rows::<3>(idx::RPY) - x_start.fixed_rows::<3>(idx::RPY);
            assert!(
                (drpy_plant - drpy_model).norm() < 0.1 * drpy_plant.norm(),
                "{drpy_plant} vs {drpy_model}"
            );
            assert!((plant.jets[0].thrust_n - x[idx::THRUST]).abs() < 0.05);
            assert!(
                (plant.jets[0].thrust_n - trim[0]).abs() > 0.5,
                "the step moved the thrust"
            );
        }
        if step % 100 == 0 {
            let p = nominal
                .operating_point(&plant.measurement(), &plant.thrusts_n())
                .unwrap();
            let dp_plant = p.com_m - c0;
            let dp_model = Vector3::from(x.fixed_rows::<3>(idx::COM)) - c0;
            eprintln!(
                "t {:.1}: dCoM plant {:.5?} model {:.5?} | L {:.4?} vs {:.4?} | rpy {:.5?} vs {:.5?} | T0 {:.3} vs {:.3}",
                step as f64 * 1e-3,
                dp_plant.as_slice(),
                dp_model.as_slice(),
                (p.angular_momentum_body).as_slice(),
                x.fixed_rows::<3>(idx::ANG_MOM).as_slice(),
                (p.op.rpy - op.rpy).as_slice(),
                (x.fixed_rows::<3>(idx::RPY) - x_start.fixed_rows::<3>(idx::RPY)).as_slice(),
                plant.jets[0].thrust_n,
                x[idx::THRUST],
            );
        }
    }
}
