//! jc-model's integration tests in one test binary (one link for all of them), one module
//! per subject. A module runs alone by name:
//! `cargo test --release -p jc-model --test it builtin_model::`.

mod builtin_model;
mod export_tools;
mod reference_urdf;
mod variation;
