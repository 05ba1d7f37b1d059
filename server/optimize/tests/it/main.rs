//! jc-optimize's integration tests in one test binary (one link for all of them), one module
//! per subject. A module runs alone by name:
//! `cargo test --release -p jc-optimize --test it indicators::`.

mod decision;
mod indicators;
mod nsga2;
mod pareto;
mod problems;
mod zdt;
