//! jc-study's integration tests in one test binary (one link for all of them), one module
//! per subject. A module runs alone by name:
//! `cargo test --release -p jc-study --test it executor_settings::`.

mod executor_settings;
mod slurm_fake;
mod study;
mod study_config;
mod study_flight;
mod study_pruning;
mod study_steady;
