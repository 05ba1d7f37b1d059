//! jc-design's integration tests in one test binary (one link for all of them), one module
//! per subject. A module runs alone by name:
//! `cargo test --release -p jc-design --test it cluster_vs_sklearn::`.

mod cluster_vs_sklearn;
mod screening;
mod urdf_export;
mod workbench;
