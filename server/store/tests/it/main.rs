//! jc-store's integration tests in one test binary (one link for all of them), one module
//! per subject. A module runs alone by name:
//! `cargo test --release -p jc-store --test it pruned::`.

mod pruned;
mod slurm;
mod store;
