//! The runner lock: an advisory lock on `<db>-runner.lock`, held by the one process that runs
//! studies on a database. The kernel drops it when that process dies (even by SIGKILL), so a
//! study left `running` by a killed process is recognisably abandoned.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use crate::error::StoreError;

/// Who holds the runner lock of a database.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LockHolder {
    /// Nobody: no process is running studies on it.
    Free,
    /// A live process (its pid, if it could be read).
    Held(Option<u32>),
}

/// Proof that this process is the database's study runner; released on drop.
#[derive(Debug)]
pub struct RunnerLock {
    _file: File,
    path: PathBuf,
}

impl RunnerLock {
    /// The lock file of the database at `db`.
    pub fn path_for(db: &Path) -> PathBuf {
        let mut name = db.as_os_str().to_owned();
        name.push("-runner.lock");
        PathBuf::from(name)
    }

    /// Takes the lock without waiting; `RunnerBusy` (with the holder's pid) if another process has it.
    pub fn acquire(db: &Path) -> Result<Self, StoreError> {
        let path = Self::path_for(db);
        let mut file = open(&path)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                return Err(StoreError::RunnerBusy {
                    path: db.to_path_buf(),
                    pid: read_pid(&mut file),
                });
            }
            Err(TryLockError::Error(cause)) => return Err(StoreError::LockFile { path, cause }),
        }
        let io = |cause| StoreError::LockFile {
            path: path.clone(),
            cause,
        };
        file.set_len(0).map_err(io)?;
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        write!(file, "{}", std::process::id()).map_err(io)?;
        file.flush().map_err(io)?;
        Ok(Self { _file: file, path })
    }

    /// Whether some process holds the lock of the database at `db` (a momentary probe).
    pub fn holder(db: &Path) -> Result<LockHolder, StoreError> {
        let path = Self::path_for(db);
        if !path.exists() {
            return Ok(LockHolder::Free);
        }
        let mut file = open(&path)?;
        match file.try_lock_shared() {
            Ok(()) => Ok(LockHolder::Free),
            Err(TryLockError::WouldBlock) => Ok(LockHolder::Held(read_pid(&mut file))),
            Err(TryLockError::Error(cause)) => Err(StoreError::LockFile { path, cause }),
        }
    }

    /// The lock file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

fn open(path: &Path) -> Result<File, StoreError> {
    OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .map_err(|cause| StoreError::LockFile {
            path: path.to_path_buf(),
            cause,
        })
}

fn read_pid(file: &mut File) -> Option<u32> {
    let mut text = String::new();
    file.seek(SeekFrom::Start(0)).ok()?;
    file.read_to_string(&mut text).ok()?;
    text.trim().parse().ok()
}
