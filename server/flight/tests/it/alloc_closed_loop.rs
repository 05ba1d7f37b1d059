//! The closed-loop tick — measure, MPC tick on the fast QP backend, the objective snapshot and
//! the physics steps of one MPC period — allocates nothing once warmed up (counting allocator;
//! the count is per thread, so parallel tests do not disturb each other).

use jc_flight::flight::ClosedLoop;
use jc_flight::mpc::weights::WeightMultipliers;
use jc_flight::qp::QpStatus;
use jc_flight::qp_fast::FastQp;
use jc_flight::trajectory::Track;

use jc_testkit::allocations_in;

/// One tick as `fly` runs it (without the replay log), returning the QP status.
fn tick(cl: &mut ClosedLoop<FastQp>, track: &Track, k: usize) -> QpStatus {
    let m = cl.measure().unwrap();
    if k.is_multiple_of(4) {
        // fly() takes an objective sample every 20 ms.
        std::hint::black_box(cl.plant.state().unwrap());
    }
    let (report, _) = cl.control(&m, track);
    cl.advance().unwrap();
    report.status
}

#[test]
fn counting_allocator_sees_allocations() {
    // Guard against a counter that never counts.
    assert!(allocations_in(|| drop(std::hint::black_box(vec![1u8; 16]))) >= 1);
}

#[test]
fn closed_loop_tick_with_the_fast_backend_allocates_nothing() {
    let robot = jc_design::Workbench::builtin().base().clone();
    let track = Track::builtin("short").unwrap();
    let mut cl = ClosedLoop::new(
        &robot,
        WeightMultipliers::default(),
        0.005,
        FastQp::default(),
    )
    .unwrap();
    // Warm-up: the first solve sets the QP backend up, the first throttle tick after it (tick
    // 20) builds the second active-set structure.
    for k in 0..41 {
        assert_eq!(tick(&mut cl, &track, k), QpStatus::Solved);
    }
    let mut statuses = Vec::with_capacity(300);
    let allocs = allocations_in(|| {
        for k in 41..341 {
            statuses.push(tick(&mut cl, &track, k));
        }
    });
    assert!(statuses.iter().all(|s| *s == QpStatus::Solved));
    // 300 ticks = 1.5 s of flight, 15 of them throttle ticks.
    assert_eq!(allocs, 0, "allocations in 300 closed-loop ticks");
}

#[test]
fn closed_loop_tick_on_the_lab_jet_with_the_lab_prediction_allocates_nothing() {
    use jc_flight::options::{FlightOptions, JetPlantKind, MpcModel};
    let robot = jc_design::Workbench::builtin().base().clone();
    let track = Track::builtin("short").unwrap();
    let options = FlightOptions {
        jet_plant: JetPlantKind::LabNn,
        jet_nn: Some(
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../../../shared/reference/lab-jet-nn/model_7.pth"),
        ),
        mpc_model: MpcModel::Lab,
    };
    let mut cl = ClosedLoop::with_options(
        &robot,
        WeightMultipliers::default(),
        0.005,
        &options,
        FastQp::default(),
    )
    .unwrap();
    for k in 0..41 {
        assert_eq!(tick(&mut cl, &track, k), QpStatus::Solved);
    }
    let mut statuses = Vec::with_capacity(300);
    let allocs = allocations_in(|| {
        for k in 41..341 {
            statuses.push(tick(&mut cl, &track, k));
        }
    });
    assert!(statuses.iter().all(|s| *s == QpStatus::Solved));
    // Network, EKF and the lab's operating point (gyro read-out) included.
    assert_eq!(allocs, 0, "allocations in 300 closed-loop ticks");
}

#[test]
fn closed_loop_tick_under_every_kind_of_perturbation_allocates_nothing() {
    use jc_flight::{Gust, MeasurementNoise, Perturbation};
    let robot = jc_design::Workbench::builtin().base().clone();
    let track = Track::builtin("short").unwrap();
    let p = Perturbation {
        thrust_gain: [0.02, -0.01, 0.015, 0.0],
        jet_lag_scale: [0.1, 0.0, -0.05, 0.2],
        jet_tilt_deg: [[0.5, 0.0], [0.0, -0.5], [0.3, 0.3], [0.0, 0.0]],
        mass: 0.01,
        link_mass: vec![0.005; robot.links.len()],
        com_shift_m: [0.002, 0.0, -0.001],
        inertia_scale: 0.05,
        servo_gain: -0.05,
        noise: MeasurementNoise {
            base_position_m: 0.002,
            base_attitude_rad: 0.001,
            base_rate_rad_s: 0.005,
            base_velocity_m_s: 0.002,
            joints_rad: 0.0005,
            thrust_n: 0.2,
        },
        delay_ms: 7.0,
        wind_n: [1.0, -0.5, 0.0],
        gust: Gust {
            amplitude_n: 0.5,
            time_scale_s: 0.5,
        },
        start_position_m: [0.0, 0.0, 0.005],
        start_attitude_rad: [0.002, 0.0, 0.0],
        seed: 17,
    };
    let mut cl = ClosedLoop::with_perturbation(
        &robot,
        WeightMultipliers::default(),
        0.005,
        &Default::default(),
        &p,
        FastQp::default(),
    )
    .unwrap();
    for k in 0..41 {
        assert_eq!(tick(&mut cl, &track, k), QpStatus::Solved);
    }
    let mut statuses = Vec::with_capacity(300);
    let allocs = allocations_in(|| {
        for k in 41..341 {
            statuses.push(tick(&mut cl, &track, k));
            // fly() reads the plant's true CoM every tick.
            std::hint::black_box(cl.true_com_m().unwrap());
        }
    });
    assert!(statuses.iter().all(|s| *s == QpStatus::Solved));
    assert_eq!(allocs, 0, "allocations in 300 perturbed closed-loop ticks");
}
