//! The hot-loop pieces of jc-flight allocate nothing once set up (checked with a counting
//! allocator; the count is per thread, so parallel tests do not disturb each other).

use jc_flight::jets::{JetModel, JetState, NUM_JETS};
use jc_flight::objectives::{ObjectiveAccumulator, ObjectiveSample, thrust_power_w};
use jc_flight::qp::{ClarabelQp, CscMatrix, QpProblem, QpSolver, QpStatus};
use jc_flight::trajectory::Track;
use nalgebra::Vector3;

use jc_testkit::allocations_in;

#[test]
fn counting_allocator_sees_allocations() {
    // Guard against a counter that never counts.
    assert!(allocations_in(|| drop(std::hint::black_box(vec![1u8; 16]))) >= 1);
}

#[test]
fn jets_trajectory_objectives_allocate_nothing() {
    let track = Track::builtin("gates").unwrap();
    let jets = JetModel::lab();
    let mut states = [JetState::default(); NUM_JETS];
    let pos = [Vector3::new(0.1, 0.2, 0.3); NUM_JETS];
    let axes = [Vector3::new(0.0, 0.0, 1.0); NUM_JETS];
    let mut acc = ObjectiveAccumulator::new();
    let mut checksum = 0.0;
    let n = allocations_in(|| {
        for k in 0..20_000 {
            let t = k as f64 * 1e-3 * 6.7;
            let (p, v, a) = track.sample(t);
            jets.step_all(&mut states, &[60.0, 70.0, 80.0, 90.0], 1e-3);
            let thrusts = states.map(|s| s.thrust_n);
            let power = thrust_power_w(&thrusts, &pos, &axes, &p, &v, &Vector3::zeros()).unwrap();
            acc.push(&ObjectiveSample {
                time_s: t,
                com_m: [p.x, p.y, p.z],
                com_ref_m: [p.x + a.x, p.y, p.z],
                thrust_power_w: power,
            })
            .unwrap();
            checksum += power;
        }
    });
    assert!(checksum.is_finite());
    assert_eq!(n, 0, "allocations in the sampling/jet/objective loop");
}

#[test]
fn repeated_qp_solves_allocation_count() {
    // Same structure, new values: after the first (setup) solve our wrapper adds no allocation
    // of its own. clarabel 0.11.1's `solve()` itself allocates once per call (measured on a bare
    // DefaultSolver), so the bound is one allocation per solve.
    let n = 20;
    let mut trip = Vec::new();
    for c in 0..n {
        if c > 0 {
            trip.push((c - 1, c, 0.3));
        }
        trip.push((c, c, 2.0));
    }
    let p = CscMatrix::from_triplets(n, n, &trip).unwrap();
    let a = CscMatrix::from_triplets(2, n, &[(0, 0, 1.0), (0, 5, 1.0), (1, 3, 1.0), (1, 9, -1.0)])
        .unwrap();
    let mut prob = QpProblem::new(p, a);
    prob.b_eq = vec![1.0, 0.2];
    for i in 0..n {
        prob.q[i] = (i as f64 * 0.7).sin() * 5.0;
        prob.lo[i] = -0.5;
        prob.hi[i] = 0.5;
    }
    let mut solver = ClarabelQp::default();
    let mut z = vec![0.0; n];
    assert_eq!(solver.solve(&prob, &mut z).unwrap(), QpStatus::Solved);
    let allocs = allocations_in(|| {
        for k in 0..10 {
            prob.q[k] += 0.1;
            assert_eq!(solver.solve(&prob, &mut z).unwrap(), QpStatus::Solved);
        }
    });
    println!("allocations in 10 repeated QP solves: {allocs}");
    assert!(
        allocs <= 10,
        "{allocs} allocations in 10 repeated QP solves"
    );
}
