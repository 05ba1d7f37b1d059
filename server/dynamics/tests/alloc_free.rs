//! The hot-loop algorithms allocate nothing after `Data::new`: a counting global allocator
//! (this test binary only) sees zero allocations on this thread across FK, CRBA, ABA and the
//! other per-tick calls.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use common::*;
use jc_dynamics::{
    Data, ExternalForces, ReferenceFrame, aba, centroidal_momentum, centroidal_momentum_matrix,
    com_jacobian, crba, forward_kinematics, frame_com_offset_jacobian, frame_jacobian,
    frame_velocity, relative_frame_jacobian, rnea,
};
use nalgebra::DMatrix;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // Only allocations made while this thread is measuring count (the harness has other threads).
    static MEASURING: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if MEASURING.with(|m| m.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if MEASURING.with(|m| m.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn measure(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    MEASURING.with(|m| m.set(true));
    f();
    MEASURING.with(|m| m.set(false));
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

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
