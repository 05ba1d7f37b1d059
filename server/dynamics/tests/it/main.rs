//! jc-dynamics's integration tests in one test binary (one link for all of them), one module
//! per subject. A module runs alone by name:
//! `cargo test --release -p jc-dynamics --test it alloc_free::`.

// The allocation-free test (alloc_free) counts with this allocator, per thread: the tests that
// run meanwhile on the binary's other threads do not add to its counts.
#[global_allocator]
static ALLOC: jc_testkit::CountingAlloc = jc_testkit::CountingAlloc;

mod common;

mod alloc_free;
mod builtin_model;
mod invariants;
mod jacobians;
mod model_build;
mod one_pass;
mod pinocchio;

/// Cargo compiles no other file under tests/ (autotests = false): one left outside tests/it/, or
/// not declared above, would never run.
#[test]
fn every_test_file_is_a_module_of_this_binary() {
    jc_testkit::assert_one_test_binary(env!("CARGO_MANIFEST_DIR"));
}
