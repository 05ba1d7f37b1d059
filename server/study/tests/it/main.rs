//! jc-study's integration tests in one test binary (one link for all of them), one module
//! per subject. A module runs alone by name:
//! `cargo test --release -p jc-study --test it executor_settings::`.

mod executor_settings;
mod slurm_fake;
mod study;
mod study_config;
mod study_flight;
mod study_pruning;
mod study_robust_pruning;
mod study_stall;
mod study_steady;

/// Cargo compiles no other file under tests/ (autotests = false): one left outside tests/it/, or
/// not declared above, would never run.
#[test]
fn every_test_file_is_a_module_of_this_binary() {
    jc_testkit::assert_one_test_binary(env!("CARGO_MANIFEST_DIR"));
}
