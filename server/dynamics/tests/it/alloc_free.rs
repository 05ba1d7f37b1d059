//! The hot-loop algorithms allocate nothing after `Data::new`: the test binary's counting
//! allocator (`jc_testkit::CountingAlloc`, per thread) sees zero allocations on this thread
//! across FK, CRBA, ABA and the other per-tick calls.

use crate::common;

use common::*;
use jc_dynamics::{
    Data, ExternalForces, ReferenceFrame, aba, centroidal_momentum, centroidal_momentum_matrix,
    com_jacobian, crba, forward_kinematics, frame_com_offset_jacobian, frame_jacobian,
    frame_velocity, relative_frame_jacobian, rnea,
};
use jc_testkit::allocations_in as measure;
use nalgebra::DMatrix;

#[test]
fn per_tick_algorithms_do_not_allocate() {
    let model = reference_model();
    let mut data = Data::new(&model);
    let mut rng = rng(10);
    let mut q = random_q(&model, &mut rng, 5.0);
    let v = random_vec(model.nv, &mut rng, 1.0);
    let tau = random_vec(model.nv, &mut rng, 5.0);
    let mut fext = ExternalForces::new(&model);
    let jets: Vec<usize> = [
        "l_arm_jet_turbine",
        "r_arm_jet_turbine",
        "chest_l_jet_turbine",
        "chest_r_jet_turbine",
    ]
    .iter()
    .map(|n| model.frame_index(n).unwrap())
    .collect();
    let chest = model.frame_index("chest").unwrap();
    let mut jac = DMatrix::zeros(6, model.nv);
    let mut offset = DMatrix::zeros(3, model.nv);
    let mut tick = |q: &mut nalgebra::DVector<f64>| {
        fext.clear();
        for &j in &jets {
            fext.add_thrust(&model, j, 170.0).unwrap();
        }
        forward_kinematics(&model, &mut data, q.as_slice(), Some(v.as_slice())).unwrap();
        frame_velocity(&model, &data, chest, ReferenceFrame::Local).unwrap();
        crba(&model, &mut data, q.as_slice()).unwrap();
        aba(
            &model,
            &mut data,
            q.as_slice(),
            v.as_slice(),
            tau.as_slice(),
            Some(&fext),
        )
        .unwrap();
        rnea(
            &model,
            &mut data,
            q.as_slice(),
            v.as_slice(),
            tau.as_slice(),
            Some(&fext),
        )
        .unwrap();
        centroidal_momentum_matrix(&model, &mut data, q.as_slice()).unwrap();
        centroidal_momentum(&model, &mut data, q.as_slice(), v.as_slice()).unwrap();
        com_jacobian(&model, &mut data, q.as_slice()).unwrap();
        for &j in &jets {
            frame_jacobian(
                &model,
                &data,
                j,
                ReferenceFrame::LocalWorldAligned,
                &mut jac,
            )
            .unwrap();
            relative_frame_jacobian(&model, &data, j, chest, &mut jac).unwrap();
            frame_com_offset_jacobian(&model, &data, j, &mut offset).unwrap();
        }
        model
            .integrate_in_place(q.as_mut_slice(), v.as_slice(), 1e-3)
            .unwrap();
    };
    // Warm-up: nothing should be lazily allocated, but the test only claims steady state.
    tick(&mut q);
    let count = measure(|| {
        for _ in 0..100 {
            tick(&mut q);
        }
    });
    assert_eq!(count, 0, "{count} heap allocations in 100 ticks");
    // The counter itself works: a Vec allocation is seen.
    let seen = measure(|| drop(std::hint::black_box(vec![1u8; 16])));
    assert!(seen >= 1);
}
