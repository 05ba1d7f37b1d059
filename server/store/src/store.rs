//! The public handle on a study database: opening it (schema checks, migrations). The queries
//! live with their tables: [`crate::studies`], [`crate::clusterings`], [`crate::evaluations`],
//! [`crate::generations`], [`crate::flight_logs`], [`crate::slurm`], [`crate::campaigns`],
//! [`crate::stress_results`].

use std::path::Path;
use std::time::Duration;

use rusqlite::OpenFlags;

use crate::db::Db;
use crate::error::StoreError;
use crate::migrations::SCHEMA_VERSION;

/// How long a write waits for another writer before giving up with [`StoreError::Locked`].
pub const DEFAULT_BUSY_TIMEOUT: Duration = Duration::from_secs(5);

/// Connection options.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StoreOptions {
    /// Wait for a competing writer at most this long.
    pub busy_timeout: Duration,
}

impl Default for StoreOptions {
    fn default() -> Self {
        Self {
            busy_timeout: DEFAULT_BUSY_TIMEOUT,
        }
    }
}

/// An open study database.
#[derive(Debug)]
pub struct Store {
    pub(crate) db: Db,
}

impl Store {
    /// Opens the database at `path` for writing, creating it (and its folder) if missing and
    /// migrating it to [`SCHEMA_VERSION`].
    pub fn open(path: impl AsRef<Path>) -> Result<Self, StoreError> {
        Self::open_writable(path.as_ref(), true, StoreOptions::default())
    }

    /// Like [`Store::open`], with options; `create = false` fails with `Missing` instead of creating.
    pub fn open_writable(
        path: &Path,
        create: bool,
        options: StoreOptions,
    ) -> Result<Self, StoreError> {
        let exists = path.exists();
        if exists {
            let meta = std::fs::metadata(path).map_err(|e| StoreError::NotADatabase {
                path: path.to_path_buf(),
                reason: e.to_string(),
            })?;
            if !meta.is_file() {
                return Err(StoreError::NotADatabase {
                    path: path.to_path_buf(),
                    reason: "not a regular file".into(),
                });
            }
            // Checked by hand: SQLite silently opens such a file read-only, and root ignores the bit.
            if meta.permissions().readonly() {
                return Err(StoreError::ReadOnly {
                    path: path.to_path_buf(),
                    reason: "the file has no write permission".into(),
                });
            }
        } else if !create {
            return Err(StoreError::Missing {
                path: path.to_path_buf(),
            });
        } else if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|cause| StoreError::Folder {
                path: dir.to_path_buf(),
                cause,
            })?;
        }
        let mut flags = OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_NO_MUTEX;
        if create {
            flags |= OpenFlags::SQLITE_OPEN_CREATE;
        }
        let db = Db::connect(path, flags, options)?;
        if db
            .conn
            .is_readonly(rusqlite::MAIN_DB)
            .map_err(|e| db.err(e))?
        {
            return Err(StoreError::ReadOnly {
                path: path.to_path_buf(),
                reason: "SQLite could only open it read-only".into(),
            });
        }
        // Nothing may be written before the version check: a newer database stays untouched.
        let version = db.schema_version()?;
        if version > SCHEMA_VERSION {
            return Err(StoreError::NewerSchema {
                path: path.to_path_buf(),
                found: version,
                supported: SCHEMA_VERSION,
            });
        }
        db.pragma("journal_mode", "WAL")?;
        db.pragma("synchronous", "NORMAL")?;
        let mut db = db;
        // An up-to-date database is opened without a write, so a busy writer elsewhere only
        // delays this connection's own writes.
        if version < SCHEMA_VERSION {
            db.migrate()?;
        }
        Ok(Self { db })
    }

    /// Opens an existing database read-only (never creates, migrates or writes anything).
    pub fn open_read_only(path: impl AsRef<Path>) -> Result<Self, StoreError> {
        let path = path.as_ref();
        if !path.exists() {
            return Err(StoreError::Missing {
                path: path.to_path_buf(),
            });
        }
        let flags = OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX;
        let db = Db::connect(path, flags, StoreOptions::default())?;
        let version = db.schema_version()?;
        if version > SCHEMA_VERSION {
            return Err(StoreError::NewerSchema {
                path: path.to_path_buf(),
                found: version,
                supported: SCHEMA_VERSION,
            });
        }
        if version < SCHEMA_VERSION {
            return Err(StoreError::NotADatabase {
                path: path.to_path_buf(),
                reason: format!(
                    "schema version {version} predates version {SCHEMA_VERSION}; open it once with a writing command (e.g. `study resume`) to migrate it"
                ),
            });
        }
        Ok(Self { db })
    }

    /// The database file.
    pub fn path(&self) -> &Path {
        &self.db.path
    }

    /// The stored schema version: 0 for an empty database.
    pub fn schema_version(&self) -> Result<i64, StoreError> {
        self.db.schema_version()
    }
}
