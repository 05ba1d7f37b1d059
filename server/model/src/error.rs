//! Errors of the model layer; every message names the file, field or value at fault.

use std::path::PathBuf;

/// Anything that can go wrong while reading, building or varying a robot description.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("cannot read {path}: {cause}")]
    Io {
        path: PathBuf,
        /// In the message, not returned by `source()`: the message is whole wherever it is
        /// shown (API replies, stored errors) and a chain printer shows the cause once.
        cause: std::io::Error,
    },
    #[error("malformed URDF {path}: {message}")]
    Urdf { path: PathBuf, message: String },
    #[error("malformed model description {path}: {message}")]
    Description { path: PathBuf, message: String },
    #[error("malformed mesh {path}: {message}")]
    Mesh { path: PathBuf, message: String },
    #[error("robot '{robot}': {message}")]
    Tree { robot: String, message: String },
    #[error("unknown {kind} '{name}'")]
    UnknownName { kind: &'static str, name: String },
    #[error("parameter {name} = {value}: {message}")]
    Parameter {
        name: String,
        value: f64,
        message: String,
    },
    #[error("invalid geometry {what}: {message}")]
    Geometry { what: String, message: String },
    #[error("cannot write {path}: {message}")]
    Write { path: PathBuf, message: String },
    #[error("variation spec, {context}: {message}")]
    Variation { context: String, message: String },
}
