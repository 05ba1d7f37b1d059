//! jc-store's integration tests in one test binary (one link for all of them), one module
//! per subject. A module runs alone by name:
//! `cargo test --release -p jc-store --test it pruned::`.

mod campaigns;
mod pruned;
mod slurm;
mod store;
mod stress_results;

/// Cargo compiles no other file under tests/ (autotests = false): one left outside tests/it/, or
/// not declared above, would never run.
#[test]
fn every_test_file_is_a_module_of_this_binary() {
    jc_testkit::assert_one_test_binary(env!("CARGO_MANIFEST_DIR"));
}
