//! The connection every table module queries through: the SQLite handle with the database's
//! path and busy timeout (every error names the file), the schema check and the migrations.
//! Crate-private: the public face is [`crate::Store`].

use std::path::{Path, PathBuf};

use rusqlite::{Connection, OpenFlags};

use crate::error::StoreError;
use crate::migrations::{MIGRATIONS, SCHEMA_VERSION};
use crate::store::StoreOptions;

/// UTC timestamp, ISO 8601 with milliseconds.
pub(crate) const NOW: &str = "strftime('%Y-%m-%dT%H:%M:%fZ', 'now')";

/// An open SQLite connection to one study database.
#[derive(Debug)]
pub(crate) struct Db {
    pub(crate) conn: Connection,
    pub(crate) path: PathBuf,
    pub(crate) busy_ms: u64,
}

impl Db {
    /// Opens the connection with the busy timeout and foreign keys on.
    pub(crate) fn connect(
        path: &Path,
        flags: OpenFlags,
        options: StoreOptions,
    ) -> Result<Self, StoreError> {
        let busy_ms = options.busy_timeout.as_millis() as u64;
        let conn = Connection::open_with_flags(path, flags)
            .map_err(|e| StoreError::sqlite(path, busy_ms, e))?;
        let db = Self {
            conn,
            path: path.to_path_buf(),
            busy_ms,
        };
        db.conn
            .busy_timeout(options.busy_timeout)
            .map_err(|e| db.err(e))?;
        db.conn
            .pragma_update(None, "foreign_keys", "ON")
            .map_err(|e| db.err(e))?;
        Ok(db)
    }

    /// Classifies an SQLite error of this database.
    pub(crate) fn err(&self, e: rusqlite::Error) -> StoreError {
        StoreError::sqlite(&self.path, self.busy_ms, e)
    }

    /// A stored value that cannot be read back.
    pub(crate) fn corrupt(&self, what: impl Into<String>, reason: impl ToString) -> StoreError {
        StoreError::Corrupt {
            path: self.path.clone(),
            what: what.into(),
            reason: reason.to_string(),
        }
    }

    pub(crate) fn pragma(&self, name: &str, value: &str) -> Result<(), StoreError> {
        self.conn
            .pragma_update(None, name, value)
            .map_err(|e| self.err(e))
    }

    /// The stored schema version: 0 for an empty database.
    pub(crate) fn schema_version(&self) -> Result<i64, StoreError> {
        let tables: Vec<String> = {
            let mut stmt = self
                .conn
                .prepare("SELECT name FROM sqlite_master WHERE type = 'table'")
                .map_err(|e| self.err(e))?;
            stmt.query_map([], |r| r.get(0))
                .map_err(|e| self.err(e))?
                .collect::<Result<_, _>>()
                .map_err(|e| self.err(e))?
        };
        if tables.is_empty() {
            return Ok(0);
        }
        if !tables.iter().any(|t| t == "schema_version") {
            return Err(StoreError::NotADatabase {
                path: self.path.clone(),
                reason: format!(
                    "an SQLite database without a schema_version table (tables: {})",
                    tables.join(", ")
                ),
            });
        }
        self.conn
            .query_row("SELECT max(version) FROM schema_version", [], |r| {
                r.get::<_, Option<i64>>(0)
            })
            .map_err(|e| self.err(e))?
            .ok_or_else(|| self.corrupt("schema_version", "the table is empty"))
    }

    /// Applies the missing migrations in one transaction.
    pub(crate) fn migrate(&mut self) -> Result<(), StoreError> {
        let path = self.path.clone();
        let busy_ms = self.busy_ms;
        let tx = self
            .conn
            .transaction_with_behavior(rusqlite::TransactionBehavior::Immediate)
            .map_err(|e| StoreError::sqlite(&path, busy_ms, e))?;
        // Re-read inside the write lock: another process may have migrated meanwhile.
        let has_table: bool = tx
            .query_row(
                "SELECT count(*) > 0 FROM sqlite_master WHERE type = 'table' AND name = 'schema_version'",
                [],
                |r| r.get(0),
            )
            .map_err(|e| StoreError::sqlite(&path, busy_ms, e))?;
        let version: i64 = if has_table {
            tx.query_row("SELECT max(version) FROM schema_version", [], |r| {
                r.get::<_, Option<i64>>(0)
            })
            .map_err(|e| StoreError::sqlite(&path, busy_ms, e))?
            .unwrap_or(0)
        } else {
            tx.execute_batch("CREATE TABLE schema_version (version INTEGER NOT NULL)")
                .map_err(|e| StoreError::sqlite(&path, busy_ms, e))?;
            0
        };
        if version >= SCHEMA_VERSION {
            return Ok(());
        }
        for script in &MIGRATIONS[version as usize..] {
            tx.execute_batch(script)
                .map_err(|e| StoreError::sqlite(&path, busy_ms, e))?;
        }
        tx.execute("DELETE FROM schema_version", [])
            .map_err(|e| StoreError::sqlite(&path, busy_ms, e))?;
        tx.execute(
            "INSERT INTO schema_version (version) VALUES (?1)",
            [SCHEMA_VERSION],
        )
        .map_err(|e| StoreError::sqlite(&path, busy_ms, e))?;
        tx.commit()
            .map_err(|e| StoreError::sqlite(&path, busy_ms, e))
    }
}
