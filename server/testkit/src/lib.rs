//! What the test files share, so each rule lives in one place:
//!
//! - [`cli`]: runs the `jetcodesign` binary (its path comes from the test, as
//!   `env!("CARGO_BIN_EXE_jetcodesign")`) with one rule for backtraces and the working
//!   directory, and fails the test whenever the binary panicked.
//! - [`reference`]: paths into the public reference data in `../shared/reference` (next to
//!   the repository, never copied into it), with a clear message when it is missing.
//! - [`python`]: runs a Python reference script and reads the JSON it prints.
//! - [`tracks`]: writes the small track files the tests fly.
//! - [`collada`]: writes small COLLADA documents for the DAE mesh tests.
//!
//! A dev-dependency only (`publish = false`); it depends on no project crate.

pub mod cli;
pub mod collada;
pub mod python;
pub mod reference;
pub mod tracks;

pub use cli::{Cli, assert_no_panic};
pub use collada::dae_document;
pub use python::Python;
pub use reference::{
    copy_reference_model, reference_dir, reference_file, reference_root, reference_urdf,
};
pub use tracks::TrackFile;
