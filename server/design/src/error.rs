//! Errors of the design layer; every message names the file, line, field or value at fault.

use std::path::PathBuf;

/// Anything that can go wrong while sampling, clustering, reading or writing designs.
#[derive(Debug, thiserror::Error)]
pub enum DesignError {
    #[error("cannot read {path}: {cause}")]
    Io {
        path: PathBuf,
        /// In the message, not returned by `source()` (see `jc_model::ModelError::Io`).
        cause: std::io::Error,
    },
    #[error("cannot write {path}: {message}")]
    Write { path: PathBuf, message: String },
    #[error("{path}:{line}: field '{field}': {message}")]
    Csv {
        path: PathBuf,
        line: usize,
        field: String,
        message: String,
    },
    #[error("{path}:{line}:{column}: {message}")]
    Json {
        path: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("setting {name} = {value}: {message}")]
    Setting {
        name: &'static str,
        value: String,
        message: String,
    },
    #[error("DoE: {0}")]
    Sampling(String),
    #[error(transparent)]
    Model(#[from] jc_model::ModelError),
}
