//! The record of what a robot was built from: one SHA-256 per input file (model, meshes,
//! variation spec) and one hash over them all, so a rebuilt robot can be compared with the
//! stored one and a difference named by file.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::{RobotError, RobotSource};
use crate::digest::{hex, sha256_hex};

/// One input file of a robot.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileDigest {
    /// `model`, `mesh` or `variation`.
    pub role: String,
    /// Absolute path, or the repository path of an embedded file followed by `(built in)`.
    pub path: String,
    /// Lower-case hex SHA-256 of the file's bytes.
    pub sha256: String,
}

impl FileDigest {
    /// The digest of `bytes` read from `path`.
    pub fn of(role: &str, path: &str, bytes: &[u8]) -> Self {
        Self {
            role: role.to_string(),
            path: path.to_string(),
            sha256: sha256_hex(bytes),
        }
    }
}

/// Where a robot came from and the content hash of everything it was built from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotRecord {
    pub source: RobotSource,
    /// SHA-256 over the roles and digests of `files`, in order (paths left out: the content
    /// identifies the robot, wherever the files live).
    pub sha256: String,
    pub files: Vec<FileDigest>,
}

fn combined(files: &[FileDigest]) -> String {
    let mut h = Sha256::new();
    h.update(b"jetcodesign robot v1\n");
    for f in files {
        h.update(f.role.as_bytes());
        h.update(b" ");
        h.update(f.sha256.as_bytes());
        h.update(b"\n");
    }
    hex(&h.finalize())
}

impl RobotRecord {
    /// The record of `files` read for `source`.
    pub fn new(source: RobotSource, files: Vec<FileDigest>) -> Self {
        Self {
            sha256: combined(&files),
            source,
            files,
        }
    }

    /// Checks that `now` (a rebuild of this record's source) has the recorded content: the
    /// first file that differs, vanished from the model or joined it is named.
    pub fn check(&self, now: &RobotRecord) -> Result<(), RobotError> {
        if combined(&self.files) != self.sha256 {
            return Err(RobotError::Record(format!(
                "stored hash {} is not the hash of its own file list",
                self.sha256
            )));
        }
        for was in &self.files {
            match now.files.iter().find(|f| f.path == was.path) {
                Some(f) if f.sha256 != was.sha256 => {
                    return Err(RobotError::Changed {
                        path: was.path.clone(),
                        recorded: was.sha256.clone(),
                        now: f.sha256.clone(),
                    });
                }
                Some(_) => {}
                None => {
                    return Err(RobotError::Missing {
                        path: was.path.clone(),
                        reason: "the model no longer references it".into(),
                    });
                }
            }
        }
        if let Some(extra) = now
            .files
            .iter()
            .find(|f| !self.files.iter().any(|w| w.path == f.path))
        {
            return Err(RobotError::Record(format!(
                "{} ({}) was not part of the robot when the study was created",
                extra.path, extra.role
            )));
        }
        if now.sha256 != self.sha256 {
            return Err(RobotError::Record(format!(
                "the files are reordered (hash {} then, {} now)",
                self.sha256, now.sha256
            )));
        }
        Ok(())
    }
}
