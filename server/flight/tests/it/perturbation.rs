//! A scenario's perturbation of the plant (`docs/flight.md`, "How a scenario perturbs the
//! plant"): zero flies the nominal flight bit for bit, each kind changes the flight the way it
//! should, the streams are seeded, and the objectives measure the plant's true CoM.

use nalgebra::Vector3;

use jc_flight::flight::{ClosedLoop, FlightError, FlightSettings};
use jc_flight::jets::{JetModel, JetState, NUM_JETS};
use jc_flight::lab_jet::LabJets;
use jc_flight::perturbation::{GustProcess, NoiseStream};
use jc_flight::plant::sensors::Sensors;
use jc_flight::plant::{JetDrive, JetErrors, JetPlant, PHYSICS_DT_S, settled_plant};
use jc_flight::qp_fast::FastQp;
use jc_flight::trim::solve_trim;
use jc_flight::{
    FlightResult, Gust, LabJetNet, MeasurementNoise, Perturbation, QpBackend, Track,
    WeightMultipliers, fly_with,
};
use jc_model::Robot;

use crate::common;

fn robot() -> Robot {
    jc_design::Workbench::builtin().base().clone()
}

/// `short` flown for `duration_s` on the fast backend under `p`.
fn fly_short(robot: &Robot, p: Perturbation, duration_s: f64) -> FlightResult {
    let settings = FlightSettings {
        track: Track::builtin("short").unwrap(),
        weights: WeightMultipliers::default(),
        mpc_period_s: 0.005,
        log_rate_hz: None,
        push: None,
        duration_s: Some(duration_s),
        options: Default::default(),
        perturbation: p,
    };
    fly_with(robot, &settings, QpBackend::Fast).unwrap()
}

/// The objectives' bits (MSE_total, E) and the max CoM error's.
fn bits(r: &FlightResult) -> [u64; 3] {
    let o = r.objectives.as_ref().expect("objectives");
    [
        o.mse_total_m2.to_bits(),
        o.energy_j.to_bits(),
        r.diagnostics.max_com_error_m.to_bits(),
    ]
}

fn closed_loop(robot: &Robot, p: &Perturbation) -> ClosedLoop<FastQp> {
    ClosedLoop::with_perturbation(
        robot,
        WeightMultipliers::default(),
        0.005,
        &Default::default(),
        p,
        FastQp::default(),
    )
    .unwrap()
}

/// The plant's true CoM after each of `ticks` closed-loop ticks on `short`.
fn true_coms(robot: &Robot, p: &Perturbation, ticks: usize) -> Vec<Vector3<f64>> {
    let track = Track::builtin("short").unwrap();
    let mut cl = closed_loop(robot, p);
    let mut out = Vec::with_capacity(ticks + 1);
    out.push(cl.true_com_m().unwrap());
    for _ in 0..ticks {
        let m = cl.measure().unwrap();
        cl.control(&m, &track);
        cl.advance().unwrap();
        out.push(cl.true_com_m().unwrap());
    }
    out
}

#[test]
fn a_zero_perturbation_flies_the_nominal_flight_bit_for_bit() {
    let robot = robot();
    let nominal = fly_short(&robot, Perturbation::default(), 2.0);
    assert!(nominal.diagnostics.feasible);
    // A seed alone perturbs nothing.
    let seeded = Perturbation {
        seed: 12345,
        ..Default::default()
    };
    assert!(seeded.is_nominal());
    assert_eq!(bits(&fly_short(&robot, seeded, 2.0)), bits(&nominal));
    // Noise at σ = 0 and zero delay are the exact measurement.
    let silent = Perturbation {
        noise: MeasurementNoise::default(),
        delay_ms: 0.0,
        seed: 99,
        ..Default::default()
    };
    assert_eq!(bits(&fly_short(&robot, silent, 2.0)), bits(&nominal));
}

#[test]
fn nominal_true_com_is_the_controllers_measured_com_bit_for_bit() {
    // What keeps the nominal objectives unchanged: without a perturbation, the plant's own CoM
    // and the controller's measured CoM are one computation on one robot.
    let robot = robot();
    let track = Track::builtin("short").unwrap();
    let mut cl = closed_loop(&robot, &Perturbation::default());
    for _ in 0..100 {
        let m = cl.measure().unwrap();
        let com = cl.true_com_m().unwrap();
        let given = cl.true_com_given(&m).unwrap();
        for k in 0..3 {
            assert_eq!(com[k].to_bits(), m.com_m[k].to_bits());
            assert_eq!(given[k].to_bits(), com[k].to_bits());
        }
        assert_eq!(
            cl.com_reference(&track, m.time_s),
            cl.mpc.com_reference(&track, m.time_s)
        );
        cl.control(&m, &track);
        cl.advance().unwrap();
    }
}

#[test]
fn a_perturbed_robots_true_com_is_its_own_not_the_measured_one() {
    // The flight loop takes the measured CoM as the true one only where they are the same bits;
    // on a plant whose CoM sits elsewhere (or a noisy measurement) it evaluates the plant's own
    // robot.
    let robot = robot();
    let track = Track::builtin("short").unwrap();
    let p = Perturbation {
        com_shift_m: [0.01, 0.0, 0.0],
        ..Perturbation::default()
    };
    let mut cl = closed_loop(&robot, &p);
    let mut largest_gap = 0.0f64;
    for _ in 0..20 {
        let m = cl.measure().unwrap();
        let given = cl.true_com_given(&m).unwrap();
        let com = cl.true_com_m().unwrap();
        for k in 0..3 {
            assert_eq!(given[k].to_bits(), com[k].to_bits());
        }
        largest_gap = largest_gap.max((com - m.com_m).norm());
        cl.control(&m, &track);
        cl.advance().unwrap();
    }
    // The 1 cm shift of the plant's CoM shows between the two (the nominal model, at the
    // plant's state, does not have it).
    assert!(
        largest_gap > 0.005,
        "plant CoM vs the nominal model's: {largest_gap} m"
    );
}

#[test]
fn more_mass_needs_proportionally_more_thrust_and_the_com_sinks_at_the_nominal_trim() {
    let robot = robot();
    let heavy = Perturbation {
        mass: 0.1,
        ..Default::default()
    };
    let plant_robot = heavy.plant_robot(&robot).unwrap();
    let mass = |r: &Robot| r.links.iter().map(|l| l.inertial.mass_kg).sum::<f64>();
    assert!((mass(&plant_robot) / mass(&robot) - 1.1).abs() < 1e-12);
    // Every link scaled alike: the CoM stays, the trim thrusts scale by exactly 1.1.
    let nominal_trim = solve_trim(&robot, &robot.home_posture, 9.81).unwrap();
    let heavy_trim = solve_trim(&plant_robot, &robot.home_posture, 9.81).unwrap();
    for j in 0..NUM_JETS {
        let ratio = heavy_trim.thrusts_n[j] / nominal_trim.thrusts_n[j];
        assert!((ratio - 1.1).abs() < 1e-6, "jet {j}: {ratio}");
    }
    // The flight starts at the nominal trim thrusts: 1/1.1 of the weight, so the true CoM
    // first falls at ≈ (1 − 1/1.1)·g = 0.89 m/s² (≈ 0.18 mm in 20 ms); lighter, it rises.
    let sink = |p: f64| {
        let coms = true_coms(
            &robot,
            &Perturbation {
                mass: p,
                ..Default::default()
            },
            4,
        );
        coms[4].z - coms[0].z
    };
    let (heavier, lighter, same) = (sink(0.1), sink(-0.1), sink(0.0));
    let free_fall = 0.5 * (1.0 - 1.0 / 1.1) * 9.81 * 0.02f64.powi(2);
    assert!(
        heavier < 0.0 && (heavier.abs() - free_fall).abs() < 0.3 * free_fall,
        "+10 %: {heavier} m, expected ≈ −{free_fall}"
    );
    assert!(lighter > 0.0, "−10 %: {lighter} m");
    assert!(same.abs() < 0.05 * free_fall, "nominal: {same} m");
    // Over the first second the controller, which believes the nominal mass, only begins to
    // answer: the CoM sinks by nearly the uncontrolled 0.5·(1 − 1/1.1)·g·(1 s)² = 0.446 m
    // (measured 0.408 m) while the thrust has begun to rise (measured 718.5 N against 696.8 N
    // at trim).
    let track = common::hover_track(6.0);
    let mut cl = closed_loop(&robot, &heavy);
    let start_z = cl.true_com_m().unwrap().z;
    let trim_thrust: f64 = cl.plant.thrusts_n().iter().sum();
    for _ in 0..200 {
        let m = cl.measure().unwrap();
        cl.control(&m, &track);
        cl.advance().unwrap();
    }
    let sag = start_z - cl.true_com_m().unwrap().z;
    let uncontrolled = 0.5 * (1.0 - 1.0 / 1.1) * 9.81;
    assert!(
        sag > 0.8 * uncontrolled && sag < uncontrolled,
        "sag after 1 s {sag} m, uncontrolled {uncontrolled} m"
    );
    let thrust: f64 = cl.plant.thrusts_n().iter().sum();
    assert!(
        thrust > trim_thrust + 10.0,
        "{thrust} N vs {trim_thrust} N at trim"
    );
    // Without integral action it never catches up: over 3–6 s the sag swings between
    // 1.31 and 1.56 m (measured).
    let (mut low, mut high) = (f64::INFINITY, 0.0f64);
    for k in 200..1200 {
        let m = cl.measure().unwrap();
        cl.control(&m, &track);
        cl.advance().unwrap();
        if k >= 600 {
            let sag = start_z - cl.true_com_m().unwrap().z;
            (low, high) = (low.min(sag), high.max(sag));
        }
    }
    eprintln!(
        "+10 % mass: sag {sag:.3} m and thrust {thrust:.1} N (trim {trim_thrust:.1} N) after 1 s, \
         over 3–6 s between {low:.3} and {high:.3} m"
    );
    assert!(low > 1.0 && high < 2.0, "sag over 3–6 s {low}–{high} m");
}

/// A settled plant at trim with the polynomial jets at `throttle`, stepped `steps` times.
fn jets_after(
    errors: Option<JetErrors>,
    lab: Option<&std::sync::Arc<LabJetNet>>,
    throttle: f64,
    steps: usize,
) -> [JetState; NUM_JETS] {
    let robot = robot();
    let (mut plant, trim) = settled_plant(&robot, &robot).unwrap();
    if let Some(net) = lab {
        plant.set_jet_plant(JetPlant::LabNn(Box::new(LabJets::new(net.clone(), trim))));
    }
    if let Some(e) = errors {
        plant.set_jet_errors(e);
    }
    plant.drive = JetDrive::Throttle([throttle; NUM_JETS]);
    for _ in 0..steps {
        plant.step().unwrap();
    }
    plant.jets
}

fn lab_net() -> std::sync::Arc<LabJetNet> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/reference/lab-jet-nn/model_7.pth");
    std::sync::Arc::new(LabJetNet::load(&path).unwrap())
}

#[test]
fn a_thrust_gain_scales_the_produced_thrust_by_exactly_one_plus_the_gain() {
    let gain = [0.07, -0.05, 0.0, 0.12];
    let errors = JetErrors::new(gain, [0.0; NUM_JETS], [[0.0; 2]; NUM_JETS]);
    let net = lab_net();
    for lab in [None, Some(&net)] {
        // 0.2 s after a throttle step, the thrust still moving.
        let nominal = jets_after(None, lab, 60.0, 200);
        let gained = jets_after(Some(errors), lab, 60.0, 200);
        for j in 0..NUM_JETS {
            let ratio = gained[j].thrust_n / nominal[j].thrust_n;
            assert!(
                (ratio - (1.0 + gain[j])).abs() < 1e-12,
                "jet {j} (lab-nn {}): {ratio}",
                lab.is_some()
            );
        }
    }
}

#[test]
fn a_lag_scale_slows_the_jet_by_its_factor() {
    // Twice the time constant: the thrust at 2t is the nominal's at t (to the RK4 step).
    let errors = JetErrors::new([0.0; NUM_JETS], [1.0; NUM_JETS], [[0.0; 2]; NUM_JETS]);
    let net = lab_net();
    for lab in [None, Some(&net)] {
        // Throttle 30 %, far below the ≈ 70 % of the trim thrusts; t = 0.3 s.
        let nominal = jets_after(None, lab, 30.0, 300);
        let slow = jets_after(Some(errors), lab, 30.0, 600);
        let slow_half = jets_after(Some(errors), lab, 30.0, 300);
        for j in 0..NUM_JETS {
            // The step has moved the thrust by ≈ 12–18 N at t; the lag reproduces it at 2t
            // (measured: to 1e-11 N on the polynomial, 0.01 N on the network behind its filter).
            let moved = (nominal[j].thrust_n - slow_half[j].thrust_n).abs();
            assert!(moved > 5.0, "jet {j}: only {moved} N apart at t");
            let tol = if lab.is_some() { 0.05 * moved } else { 1e-3 };
            let diff = (slow[j].thrust_n - nominal[j].thrust_n).abs();
            assert!(diff < tol, "jet {j} (lab-nn {}): {diff} N", lab.is_some());
        }
    }
    // The polynomial's model time runs at half speed: its rate is halved in real time.
    let model = JetModel::lab();
    let mut s = JetState {
        thrust_n: 80.0,
        rate_n_per_s: 0.0,
    };
    model.step(&mut s, model.v_from_throttle_pct(70.0), 0.001);
    let e = JetErrors::new([0.0; 4], [1.0; 4], [[0.0; 2]; 4]);
    assert_eq!(e.produced(0, s).rate_n_per_s, 0.5 * s.rate_n_per_s);
}

#[test]
fn a_tilt_turns_the_thrust_axis_by_its_angle() {
    let robot = robot();
    let (mut plant, _) = settled_plant(&robot, &robot).unwrap();
    let nominal_axes = plant.state().unwrap().jet_axes;
    let mut tilt = [[0.0; 2]; NUM_JETS];
    tilt[1] = [3.0, 0.0];
    tilt[2] = [0.0, -2.0];
    tilt[3] = [3.0, 4.0];
    plant.set_jet_errors(JetErrors::new([0.0; 4], [0.0; 4], tilt));
    let axes = plant.state().unwrap().jet_axes;
    for j in 0..NUM_JETS {
        let expected = (tilt[j][0].to_radians().cos() * tilt[j][1].to_radians().cos()).acos();
        let angle = axes[j].angle(&nominal_axes[j]);
        assert!(
            (angle - expected).abs() < 1e-9,
            "jet {j}: {angle} rad, expected {expected}"
        );
    }
    // A tilted jet flies a different flight.
    let nominal = fly_short(&robot, Perturbation::default(), 1.0);
    let tilted = fly_short(
        &robot,
        Perturbation {
            jet_tilt_deg: tilt,
            ..Default::default()
        },
        1.0,
    );
    assert_ne!(bits(&tilted), bits(&nominal));
}

#[test]
fn servo_gain_inertia_and_com_shift_perturb_the_plant_robot() {
    let robot = robot();
    let p = Perturbation {
        servo_gain: -0.2,
        inertia_scale: 0.15,
        com_shift_m: [0.01, -0.005, 0.02],
        ..Default::default()
    };
    let pr = p.plant_robot(&robot).unwrap();
    for (name, s) in &robot.servos {
        assert!((pr.servos[name].kp_nm_per_rad - 0.8 * s.kp_nm_per_rad).abs() < 1e-9);
        assert_eq!(pr.servos[name].kv_nms_per_rad, s.kv_nms_per_rad);
    }
    for (a, b) in robot.links.iter().zip(&pr.links) {
        assert_eq!(a.inertial.mass_kg, b.inertial.mass_kg);
        assert!((b.inertial.inertia_kgm2 - a.inertial.inertia_kgm2 * 1.15).norm() < 1e-12);
    }
    // The whole CoM moves by the shift in the root link's frame, at any posture.
    let com = |r: &Robot| {
        let (mut plant, _) = settled_plant(r, &robot).unwrap();
        // Undo the placement of the CoM at the origin: compare in the root link's frame.
        let s = plant.state().unwrap();
        let root = jc_dynamics::base_pose(plant.q.as_slice()).unwrap();
        root.inverse_transform_point(&s.com_m.into()).coords
    };
    let shift = com(&pr) - com(&robot);
    let expected = Vector3::new(0.01, -0.005, 0.02);
    assert!((shift - expected).norm() < 1e-4, "{shift:?}");
}

#[test]
fn a_com_shift_changes_the_objectives_without_any_noise() {
    // The objectives measure the plant's true CoM: a CoM the controller does not know about
    // tilts the robot at the nominal trim and the track error grows.
    let robot = robot();
    let nominal = fly_short(&robot, Perturbation::default(), 2.0);
    let shifted = fly_short(
        &robot,
        Perturbation {
            com_shift_m: [0.02, 0.0, 0.0],
            ..Default::default()
        },
        2.0,
    );
    let (n, s) = (
        nominal.objectives.unwrap().mse_total_m2,
        shifted.objectives.unwrap().mse_total_m2,
    );
    assert!(s > 1.1 * n, "MSE_total {s} m² vs nominal {n} m²");
}

#[test]
fn a_start_offset_is_a_tracking_error_from_the_first_tick() {
    let robot = robot();
    let r = fly_short(
        &robot,
        Perturbation {
            start_position_m: [0.0, 0.03, -0.04],
            ..Default::default()
        },
        1.0,
    );
    // The first sample already misses the track by the offset (0.05 m).
    assert!(
        r.diagnostics.max_com_error_m >= 0.05 - 1e-6,
        "{:?}",
        r.diagnostics
    );
    let turned = fly_short(
        &robot,
        Perturbation {
            start_attitude_rad: [0.0, 0.02, 0.0],
            ..Default::default()
        },
        1.0,
    );
    let nominal = fly_short(&robot, Perturbation::default(), 1.0);
    assert!(turned.diagnostics.max_com_error_m > 2.0 * nominal.diagnostics.max_com_error_m);
}

#[test]
fn wind_pushes_the_com_downwind() {
    let robot = robot();
    let coms = true_coms(
        &robot,
        &Perturbation {
            wind_n: [0.0, 10.0, 0.0],
            ..Default::default()
        },
        20,
    );
    let nominal = true_coms(&robot, &Perturbation::default(), 20);
    // 10 N on ≈ 22 kg for 0.1 s: ≈ 2 mm downwind before the controller leans into it.
    let dy = (coms[20].y - coms[0].y) - (nominal[20].y - nominal[0].y);
    assert!(dy > 1e-4, "{dy} m");
}

#[test]
fn noise_and_gusts_are_seeded_streams() {
    let robot = robot();
    let noisy = |seed| Perturbation {
        noise: MeasurementNoise {
            base_position_m: 0.003,
            base_attitude_rad: 0.002,
            base_rate_rad_s: 0.01,
            base_velocity_m_s: 0.005,
            joints_rad: 0.001,
            thrust_n: 0.5,
        },
        gust: Gust {
            amplitude_n: 2.0,
            time_scale_s: 0.5,
        },
        seed,
        ..Default::default()
    };
    let a = fly_short(&robot, noisy(1), 1.0);
    let again = fly_short(&robot, noisy(1), 1.0);
    let other = fly_short(&robot, noisy(2), 1.0);
    let nominal = fly_short(&robot, Perturbation::default(), 1.0);
    assert_eq!(bits(&a), bits(&again));
    assert_ne!(bits(&a), bits(&other));
    assert_ne!(bits(&a), bits(&nominal));
    // Each channel acts on its own: position noise alone changes the flight.
    let position_only = Perturbation {
        noise: MeasurementNoise {
            base_position_m: 0.015,
            ..Default::default()
        },
        seed: 1,
        ..Default::default()
    };
    assert_ne!(bits(&fly_short(&robot, position_only, 1.0)), bits(&nominal));
    // The stream: standard normal draws.
    let mut s = NoiseStream::new(7, 3);
    let n = 200_000;
    let draws: Vec<f64> = (0..n).map(|_| s.normal()).collect();
    let mean = draws.iter().sum::<f64>() / n as f64;
    let var = draws.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
    // σ of the sample mean 1/√n ≈ 0.0022, of the variance √(2/n) ≈ 0.0032.
    assert!(
        mean.abs() < 0.01 && (var - 1.0).abs() < 0.015,
        "{mean} {var}"
    );
    // The gust: stationary at its amplitude, correlated over its time scale.
    let gust = Gust {
        amplitude_n: 3.0,
        time_scale_s: 0.2,
    };
    let mut g = GustProcess::new(&gust, 5, PHYSICS_DT_S).unwrap();
    let steps = 400_000; // 400 s = 2000 time scales
    let lag = 200; // one time scale
    let mut xs = Vec::with_capacity(steps);
    for _ in 0..steps {
        xs.push(g.force_n().x);
        g.step();
    }
    let var = xs.iter().map(|x| x * x).sum::<f64>() / steps as f64;
    let cov = (0..steps - lag).map(|k| xs[k] * xs[k + lag]).sum::<f64>() / (steps - lag) as f64;
    // 2000 correlation times: the variance to ≈ 3 %, the correlation to ≈ ±0.03.
    assert!((var.sqrt() / 3.0 - 1.0).abs() < 0.05, "σ {}", var.sqrt());
    assert!(
        (cov / var - (-1.0f64).exp()).abs() < 0.05,
        "correlation at τ {}",
        cov / var
    );
}

#[test]
fn a_delay_hands_the_controller_the_state_of_that_many_steps_ago() {
    let robot = robot();
    let (mut plant, _) = settled_plant(&robot, &robot).unwrap();
    plant.push_force_world = Vector3::new(30.0, 0.0, 0.0);
    let p = Perturbation {
        delay_ms: 7.0,
        ..Default::default()
    };
    let mut sensors = Sensors::new(&plant, &p);
    assert_eq!(sensors.delay_steps(), 7);
    let mut history = vec![plant.q.clone()];
    for _ in 0..20 {
        plant.step().unwrap();
        sensors.record(&plant);
        history.push(plant.q.clone());
    }
    let now = plant.time_s;
    let read = sensors.read(&plant);
    assert_eq!(read.time_s, now);
    assert_eq!(read.q, history[20 - 7].as_slice());
    assert_ne!(read.q, history[20].as_slice());
    // And a delayed flight differs from the nominal one.
    let delayed = fly_short(&robot, p, 1.0);
    assert_ne!(
        bits(&delayed),
        bits(&fly_short(&robot, Perturbation::default(), 1.0))
    );
}

#[test]
fn a_perturbation_no_plant_can_fly_is_an_error_naming_its_field() {
    let robot = robot();
    let err = |p: Perturbation| {
        let settings = FlightSettings {
            track: Track::builtin("short").unwrap(),
            weights: WeightMultipliers::default(),
            mpc_period_s: 0.005,
            log_rate_hz: None,
            push: None,
            duration_s: Some(0.1),
            options: Default::default(),
            perturbation: p,
        };
        match fly_with(&robot, &settings, QpBackend::Fast) {
            Err(FlightError::Perturbation(e)) => e.to_string(),
            other => panic!("{other:?}"),
        }
    };
    // Checked against the robot even when every entry is zero.
    let e = err(Perturbation {
        link_mass: vec![0.0; 3],
        ..Default::default()
    });
    assert!(e.contains("link_mass") && e.contains("3 entries"), "{e}");
    let e = err(Perturbation {
        noise: MeasurementNoise {
            thrust_n: -1.0,
            ..Default::default()
        },
        ..Default::default()
    });
    assert!(e.contains("noise.thrust_n"), "{e}");
    let e = err(Perturbation {
        thrust_gain: [0.0, -1.0, 0.0, 0.0],
        ..Default::default()
    });
    assert!(e.contains("thrust_gain[1]"), "{e}");
    let e = err(Perturbation {
        delay_ms: 500.0,
        ..Default::default()
    });
    assert!(e.contains("delay_ms"), "{e}");
    let e = err(Perturbation {
        gust: Gust {
            amplitude_n: 1.0,
            time_scale_s: 0.0,
        },
        ..Default::default()
    });
    assert!(e.contains("gust.time_scale_s"), "{e}");
}

#[test]
fn a_perturbation_reads_from_json_with_defaults_and_refuses_unknown_fields() {
    let p: Perturbation = serde_json::from_str(
        r#"{"thrust_gain": [0.1, 0, 0, 0], "noise": {"joints_rad": 0.001}, "seed": 4}"#,
    )
    .unwrap();
    assert_eq!(p.thrust_gain, [0.1, 0.0, 0.0, 0.0]);
    assert_eq!(p.noise.joints_rad, 0.001);
    assert_eq!(p.seed, 4);
    assert!(!p.is_nominal());
    assert_eq!(
        serde_json::from_str::<Perturbation>("{}").unwrap(),
        Perturbation::default()
    );
    assert!(serde_json::from_str::<Perturbation>(r#"{"mass_error": 0.1}"#).is_err());
    let back: Perturbation = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
    assert_eq!(back, p);
}

#[test]
fn the_lab_network_plant_flies_a_perturbation_too() {
    use jc_flight::options::{FlightOptions, JetPlantKind};
    let robot = robot();
    let fly_lab = |p: Perturbation| {
        let settings = FlightSettings {
            track: Track::builtin("short").unwrap(),
            weights: WeightMultipliers::default(),
            mpc_period_s: 0.005,
            log_rate_hz: None,
            push: None,
            duration_s: Some(1.0),
            options: FlightOptions {
                jet_plant: JetPlantKind::LabNn,
                jet_nn: Some(
                    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                        .join("../../../shared/reference/lab-jet-nn/model_7.pth"),
                ),
                ..Default::default()
            },
            perturbation: p,
        };
        fly_with(&robot, &settings, QpBackend::Fast).unwrap()
    };
    let nominal = fly_lab(Perturbation::default());
    assert_eq!(
        bits(&fly_lab(Perturbation {
            seed: 3,
            ..Default::default()
        })),
        bits(&nominal)
    );
    let p = Perturbation {
        thrust_gain: [0.03, -0.02, 0.01, 0.0],
        jet_lag_scale: [0.2; NUM_JETS],
        noise: MeasurementNoise {
            thrust_n: 1.0,
            ..Default::default()
        },
        seed: 3,
        ..Default::default()
    };
    let perturbed = fly_lab(p.clone());
    assert!(
        perturbed.diagnostics.feasible,
        "{:?}",
        perturbed.diagnostics
    );
    assert_ne!(bits(&perturbed), bits(&nominal));
    assert_eq!(bits(&fly_lab(p)), bits(&perturbed));
}
