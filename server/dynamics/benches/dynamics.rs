//! Wall time per call of the per-tick algorithms on the public iRonCub-Mk3 model (26 joints).
//! Run with `cargo bench -p jc-dynamics`; needs ../shared/reference.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use jc_dynamics::{
    Data, ExternalForces, Model, ReferenceFrame, aba, centroidal_momentum_matrix, com_jacobian,
    crba, forward_kinematics, frame_jacobian, rnea,
};
use nalgebra::{DMatrix, DVector};

fn time(name: &str, iterations: u32, mut f: impl FnMut()) {
    for _ in 0..iterations / 10 {
        f();
    }
    let start = Instant::now();
    for _ in 0..iterations {
        f();
    }
    let us = start.elapsed().as_secs_f64() * 1e6 / f64::from(iterations);
    println!("{name:<28} {us:8.3} µs");
}

fn main() {
    let root =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference/ironcub-models");
    let urdf = root.join("iRonCub-Mk3/iRonCub/robots/iRonCub-Mk3/model_stl.urdf");
    let robot = jc_model::urdf::load_urdf(&urdf, Some(&root)).expect("reference URDF");
    let model = Model::from_robot(&robot).expect("model");
    let mut data = Data::new(&model);
    let mut q = model.neutral_configuration();
    for k in 0..model.n_joints {
        q[7 + k] = 0.1 * (k as f64).sin();
    }
    let v = DVector::from_fn(model.nv, |i, _| 0.3 * (i as f64).cos());
    let tau = DVector::from_fn(model.nv, |i, _| (i as f64 * 0.7).sin());
    let mut fext = ExternalForces::new(&model);
    for name in &robot.jets {
        fext.add_thrust(&model, model.frame_index(name).unwrap(), 170.0)
            .unwrap();
    }
    let jet = model.frame_index(&robot.jets[0]).unwrap();
    let mut jac = DMatrix::zeros(6, model.nv);
    let n = 200_000;
    time("forward_kinematics (q, v)", n, || {
        forward_kinematics(
            &model,
            &mut data,
            black_box(q.as_slice()),
            Some(v.as_slice()),
        )
        .unwrap()
    });
    time("aba with jet forces", n, || {
        aba(
            &model,
            &mut data,
            black_box(q.as_slice()),
            v.as_slice(),
            tau.as_slice(),
            Some(&fext),
        )
        .unwrap()
    });
    time("rnea", n, || {
        rnea(
            &model,
            &mut data,
            black_box(q.as_slice()),
            v.as_slice(),
            tau.as_slice(),
            None,
        )
        .unwrap()
    });
    time("crba", n, || {
        crba(&model, &mut data, black_box(q.as_slice())).unwrap()
    });
    time("centroidal_momentum_matrix", n, || {
        centroidal_momentum_matrix(&model, &mut data, black_box(q.as_slice())).unwrap()
    });
    time("com_jacobian", n, || {
        com_jacobian(&model, &mut data, black_box(q.as_slice())).unwrap()
    });
    time("frame_jacobian (LWA)", n, || {
        frame_jacobian(
            &model,
            &data,
            black_box(jet),
            ReferenceFrame::LocalWorldAligned,
            &mut jac,
        )
        .unwrap()
    });
}
