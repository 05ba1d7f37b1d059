//! The connection: opening (with schema checks and migrations) and every query.

use std::path::{Path, PathBuf};
use std::time::Duration;

use rusqlite::{Connection, OpenFlags, OptionalExtension, Row, params};

use crate::error::StoreError;
use crate::migrations::{MIGRATIONS, SCHEMA_VERSION};
// Executor and Slurm task records (src/slurm.rs): a child module, to share the connection.
#[path = "slurm.rs"]
pub mod slurm;

use crate::records::{
    ClusteringRow, EvaluationRow, GenerationRow, NewClustering, NewDesignSet, NewEvaluation,
    NewGeneration, NewStudy, PopulationMember, StudyProgress, StudyRow, StudyState,
};

/// How long a write waits for another writer before giving up with [`StoreError::Locked`].
pub const DEFAULT_BUSY_TIMEOUT: Duration = Duration::from_secs(5);

/// UTC timestamp, ISO 8601 with milliseconds.
const NOW: &str = "strftime('%Y-%m-%dT%H:%M:%fZ', 'now')";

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
    conn: Connection,
    path: PathBuf,
    busy_ms: u64,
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
            std::fs::create_dir_all(dir).map_err(|source| StoreError::Folder {
                path: dir.to_path_buf(),
                source,
            })?;
        }
        let mut flags = OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_NO_MUTEX;
        if create {
            flags |= OpenFlags::SQLITE_OPEN_CREATE;
        }
        let store = Self::connect(path, flags, options)?;
        if store
            .conn
            .is_readonly(rusqlite::MAIN_DB)
            .map_err(|e| store.err(e))?
        {
            return Err(StoreError::ReadOnly {
                path: path.to_path_buf(),
                reason: "SQLite could only open it read-only".into(),
            });
        }
        // Nothing may be written before the version check: a newer database stays untouched.
        let version = store.schema_version()?;
        if version > SCHEMA_VERSION {
            return Err(StoreError::NewerSchema {
                path: path.to_path_buf(),
                found: version,
                supported: SCHEMA_VERSION,
            });
        }
        store.pragma("journal_mode", "WAL")?;
        store.pragma("synchronous", "NORMAL")?;
        let mut store = store;
        // An up-to-date database is opened without a write, so a busy writer elsewhere only
        // delays this connection's own writes.
        if version < SCHEMA_VERSION {
            store.migrate()?;
        }
        Ok(store)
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
        let store = Self::connect(path, flags, StoreOptions::default())?;
        let version = store.schema_version()?;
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
        Ok(store)
    }

    fn connect(path: &Path, flags: OpenFlags, options: StoreOptions) -> Result<Self, StoreError> {
        let busy_ms = options.busy_timeout.as_millis() as u64;
        let conn = Connection::open_with_flags(path, flags)
            .map_err(|e| StoreError::sqlite(path, busy_ms, e))?;
        let store = Self {
            conn,
            path: path.to_path_buf(),
            busy_ms,
        };
        store
            .conn
            .busy_timeout(options.busy_timeout)
            .map_err(|e| store.err(e))?;
        store
            .conn
            .pragma_update(None, "foreign_keys", "ON")
            .map_err(|e| store.err(e))?;
        Ok(store)
    }

    /// The database file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn err(&self, e: rusqlite::Error) -> StoreError {
        StoreError::sqlite(&self.path, self.busy_ms, e)
    }

    fn corrupt(&self, what: impl Into<String>, reason: impl ToString) -> StoreError {
        StoreError::Corrupt {
            path: self.path.clone(),
            what: what.into(),
            reason: reason.to_string(),
        }
    }

    fn pragma(&self, name: &str, value: &str) -> Result<(), StoreError> {
        self.conn
            .pragma_update(None, name, value)
            .map_err(|e| self.err(e))
    }

    /// The stored schema version: 0 for an empty database.
    pub fn schema_version(&self) -> Result<i64, StoreError> {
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
    fn migrate(&mut self) -> Result<(), StoreError> {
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

    // ---- studies -------------------------------------------------------------------------

    /// Records the design set and clustering (reusing identical rows) and creates a `queued`
    /// study on them, all in one transaction; returns the study id.
    pub fn create_study(
        &mut self,
        design_set: &NewDesignSet,
        clustering: &NewClustering,
        study: &NewStudy,
    ) -> Result<i64, StoreError> {
        let path = self.path.clone();
        let busy_ms = self.busy_ms;
        let e = |err| StoreError::sqlite(&path, busy_ms, err);
        let tx = self
            .conn
            .transaction_with_behavior(rusqlite::TransactionBehavior::Immediate)
            .map_err(e)?;
        tx.execute(
            &format!(
                "INSERT OR IGNORE INTO design_sets (settings_json, design_count, content_hash, created_at)
                 VALUES (?1, ?2, ?3, {NOW})"
            ),
            params![
                design_set.settings_json,
                design_set.design_count as i64,
                design_set.content_hash
            ],
        )
        .map_err(e)?;
        let design_set_id: i64 = tx
            .query_row(
                "SELECT id FROM design_sets WHERE settings_json = ?1 AND content_hash = ?2",
                params![design_set.settings_json, design_set.content_hash],
                |r| r.get(0),
            )
            .map_err(e)?;
        tx.execute(
            &format!(
                "INSERT OR IGNORE INTO clusterings
                 (design_set_id, settings_json, cluster_count, content_hash, representatives_json, created_at)
                 VALUES (?1, ?2, ?3, ?4, ?5, {NOW})"
            ),
            params![
                design_set_id,
                clustering.settings_json,
                clustering.cluster_count as i64,
                clustering.content_hash,
                clustering.representatives_json
            ],
        )
        .map_err(e)?;
        let clustering_id: i64 = tx
            .query_row(
                "SELECT id FROM clusterings
                 WHERE design_set_id = ?1 AND settings_json = ?2 AND content_hash = ?3",
                params![
                    design_set_id,
                    clustering.settings_json,
                    clustering.content_hash
                ],
                |r| r.get(0),
            )
            .map_err(e)?;
        tx.execute(
            &format!(
                "INSERT INTO studies (name, preset, config_json, seed, state, clustering_id,
                   population_size, generations, created_at, updated_at)
                 VALUES (?1, ?2, ?3, ?4, 'queued', ?5, ?6, ?7, {NOW}, {NOW})"
            ),
            params![
                study.name,
                study.preset,
                study.config_json,
                study.seed as i64, // bit-cast: SQLite integers are signed
                clustering_id,
                study.population_size as i64,
                study.generations as i64
            ],
        )
        .map_err(e)?;
        let id = tx.last_insert_rowid();
        tx.commit().map_err(e)?;
        Ok(id)
    }

    /// One study.
    pub fn study(&self, id: i64) -> Result<StudyRow, StoreError> {
        self.conn
            .query_row(
                &format!("{STUDY_COLUMNS} WHERE id = ?1"),
                [id],
                study_from_row,
            )
            .optional()
            .map_err(|e| self.err(e))?
            .ok_or_else(|| StoreError::UnknownStudy {
                path: self.path.clone(),
                id,
            })?
            .map_err(|reason| self.corrupt(format!("study {id}"), reason))
    }

    /// Every study, oldest first.
    pub fn studies(&self) -> Result<Vec<StudyRow>, StoreError> {
        let mut stmt = self
            .conn
            .prepare(&format!("{STUDY_COLUMNS} ORDER BY id"))
            .map_err(|e| self.err(e))?;
        let rows = stmt
            .query_map([], study_from_row)
            .map_err(|e| self.err(e))?
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| self.err(e))?;
        rows.into_iter()
            .map(|r| r.map_err(|reason| self.corrupt("studies", reason)))
            .collect()
    }

    fn update_study(
        &self,
        id: i64,
        sql: &str,
        values: &[&dyn rusqlite::ToSql],
    ) -> Result<(), StoreError> {
        let n = self.conn.execute(sql, values).map_err(|e| self.err(e))?;
        if n == 0 {
            self.study(id)?;
        }
        Ok(())
    }

    /// Marks a study running under process `pid` and clears its stop request and error.
    pub fn mark_running(&self, id: i64, pid: u32) -> Result<(), StoreError> {
        self.update_study(
            id,
            &format!(
                "UPDATE studies SET state = 'running', stop_requested = 0, error = NULL,
                 runner_pid = ?2, updated_at = {NOW} WHERE id = ?1"
            ),
            &[&id, &(pid as i64)],
        )
    }

    /// Sets a study's state (and error text, for `failed`).
    pub fn set_state(
        &self,
        id: i64,
        state: StudyState,
        error: Option<&str>,
    ) -> Result<(), StoreError> {
        self.update_study(
            id,
            &format!("UPDATE studies SET state = ?2, error = ?3, updated_at = {NOW} WHERE id = ?1"),
            &[&id, &state.as_str(), &error],
        )
    }

    /// Deletes a study with its evaluations, generations, flight logs and executor rows (the
    /// design set and clustering stay: other studies may share them).
    pub fn delete_study(&self, id: i64) -> Result<(), StoreError> {
        let n = self
            .conn
            .execute("DELETE FROM studies WHERE id = ?1", [id])
            .map_err(|e| self.err(e))?;
        if n == 0 {
            return Err(StoreError::UnknownStudy {
                path: self.path.clone(),
                id,
            });
        }
        Ok(())
    }

    /// Asks the runner of a study to stop at the next evaluation boundary.
    pub fn request_stop(&self, id: i64) -> Result<(), StoreError> {
        self.update_study(
            id,
            &format!("UPDATE studies SET stop_requested = 1, updated_at = {NOW} WHERE id = ?1"),
            &[&id],
        )
    }

    /// Whether a stop was requested.
    pub fn stop_requested(&self, id: i64) -> Result<bool, StoreError> {
        self.conn
            .query_row(
                "SELECT stop_requested FROM studies WHERE id = ?1",
                [id],
                |r| r.get::<_, bool>(0),
            )
            .optional()
            .map_err(|e| self.err(e))?
            .ok_or_else(|| StoreError::UnknownStudy {
                path: self.path.clone(),
                id,
            })
    }

    /// Fixes the hypervolume reference point of a study; a point already fixed is kept.
    /// Returns the point in force.
    pub fn fix_reference_point(&self, id: i64, point: [f64; 2]) -> Result<[f64; 2], StoreError> {
        if !point.iter().all(|v| v.is_finite()) {
            return Err(StoreError::Invalid {
                path: self.path.clone(),
                what: format!("study {id} reference point"),
                reason: format!("{point:?} must be finite"),
            });
        }
        self.conn
            .execute(
                &format!(
                    "UPDATE studies SET reference_mse_total_m2 = ?2, reference_energy_j = ?3,
                     updated_at = {NOW} WHERE id = ?1 AND reference_mse_total_m2 IS NULL"
                ),
                params![id, point[0], point[1]],
            )
            .map_err(|e| self.err(e))?;
        self.study(id)?
            .reference_point
            .ok_or_else(|| self.corrupt(format!("study {id}"), "reference point not stored"))
    }

    /// How far a study has come.
    pub fn progress(&self, id: i64) -> Result<StudyProgress, StoreError> {
        let evaluations: i64 = self
            .conn
            .query_row(
                "SELECT count(*) FROM evaluations WHERE study_id = ?1",
                [id],
                |r| r.get(0),
            )
            .map_err(|e| self.err(e))?;
        let (closed, hypervolume): (i64, Option<f64>) = self
            .conn
            .query_row(
                "SELECT count(*), (SELECT hypervolume FROM generations WHERE study_id = ?1
                   ORDER BY generation DESC LIMIT 1)
                 FROM generations WHERE study_id = ?1",
                [id],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .map_err(|e| self.err(e))?;
        Ok(StudyProgress {
            evaluations: evaluations as usize,
            generations_closed: closed as usize,
            hypervolume,
        })
    }

    /// The clustering a study searches, with its design set.
    pub fn clustering(&self, id: i64) -> Result<ClusteringRow, StoreError> {
        self.conn
            .query_row(
                "SELECT c.id, c.design_set_id, d.settings_json, d.design_count, d.content_hash,
                        c.settings_json, c.cluster_count, c.content_hash, c.representatives_json
                 FROM clusterings c JOIN design_sets d ON d.id = c.design_set_id WHERE c.id = ?1",
                [id],
                |r| {
                    Ok(ClusteringRow {
                        id: r.get(0)?,
                        design_set_id: r.get(1)?,
                        design_settings_json: r.get(2)?,
                        design_count: r.get::<_, i64>(3)? as usize,
                        design_hash: r.get(4)?,
                        settings_json: r.get(5)?,
                        cluster_count: r.get::<_, i64>(6)? as usize,
                        content_hash: r.get(7)?,
                        representatives_json: r.get(8)?,
                    })
                },
            )
            .optional()
            .map_err(|e| self.err(e))?
            .ok_or_else(|| StoreError::UnknownClustering {
                path: self.path.clone(),
                id,
            })
    }

    // ---- evaluations ---------------------------------------------------------------------

    /// Records a finished evaluation; returns its id. A second evaluation for the same
    /// (study, generation, index) is refused with `DuplicateEvaluation`.
    pub fn insert_evaluation(&mut self, e: &NewEvaluation) -> Result<i64, StoreError> {
        e.check().map_err(|reason| StoreError::Invalid {
            path: self.path.clone(),
            what: format!(
                "evaluation (study {}, generation {}, index {})",
                e.study_id, e.generation, e.index
            ),
            reason,
        })?;
        let weights = serde_json::to_string(&e.weights).map_err(|err| StoreError::Invalid {
            path: self.path.clone(),
            what: "weights".into(),
            reason: err.to_string(),
        })?;
        let path = self.path.clone();
        let busy_ms = self.busy_ms;
        let classify = |err: rusqlite::Error| {
            if let rusqlite::Error::SqliteFailure(f, _) = &err {
                if f.extended_code.get() == rusqlite::ffi::SQLITE_CONSTRAINT_UNIQUE {
                    return StoreError::DuplicateEvaluation {
                        path: path.clone(),
                        study: e.study_id,
                        generation: e.generation,
                        index: e.index,
                    };
                }
                if f.extended_code.get() == rusqlite::ffi::SQLITE_CONSTRAINT_FOREIGNKEY {
                    return StoreError::UnknownStudy {
                        path: path.clone(),
                        id: e.study_id,
                    };
                }
            }
            StoreError::sqlite(&path, busy_ms, err)
        };
        let tx = self
            .conn
            .transaction_with_behavior(rusqlite::TransactionBehavior::Immediate)
            .map_err(classify)?;
        tx.execute(
            &format!(
                "INSERT INTO evaluations (study_id, generation, idx, genes_json, design_id, cluster,
                   weights_json, mse_total_m2, energy_j, feasible, violation, diagnostics_json,
                   wall_s, finished_at)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, {NOW})"
            ),
            params![
                e.study_id,
                e.generation as i64,
                e.index as i64,
                e.genes_json,
                e.design_id as i64,
                e.cluster as i64,
                weights,
                e.objectives.map(|o| o[0]),
                e.objectives.map(|o| o[1]),
                e.objectives.is_some(),
                e.violation,
                e.diagnostics_json,
                e.wall_s
            ],
        )
        .map_err(classify)?;
        let id = tx.last_insert_rowid();
        tx.execute(
            &format!("UPDATE studies SET updated_at = {NOW} WHERE id = ?1"),
            [e.study_id],
        )
        .map_err(classify)?;
        tx.commit().map_err(classify)?;
        Ok(id)
    }

    /// Every evaluation of a study, by generation then index.
    pub fn evaluations(&self, study: i64) -> Result<Vec<EvaluationRow>, StoreError> {
        self.study(study)?;
        self.query_evaluations("WHERE study_id = ?1 ORDER BY generation, idx", &[&study])
    }

    /// The evaluations of one generation of a study, by index.
    pub fn generation_evaluations(
        &self,
        study: i64,
        generation: u64,
    ) -> Result<Vec<EvaluationRow>, StoreError> {
        self.query_evaluations(
            "WHERE study_id = ?1 AND generation = ?2 ORDER BY idx",
            &[&study, &(generation as i64)],
        )
    }

    /// One evaluation.
    pub fn evaluation(&self, id: i64) -> Result<EvaluationRow, StoreError> {
        self.query_evaluations("WHERE id = ?1", &[&id])?
            .pop()
            .ok_or_else(|| StoreError::UnknownEvaluation {
                path: self.path.clone(),
                id,
            })
    }

    fn query_evaluations(
        &self,
        filter: &str,
        values: &[&dyn rusqlite::ToSql],
    ) -> Result<Vec<EvaluationRow>, StoreError> {
        let mut stmt = self
            .conn
            .prepare(&format!(
                "SELECT id, study_id, generation, idx, genes_json, design_id, cluster, weights_json,
                        mse_total_m2, energy_j, feasible, violation, diagnostics_json, wall_s,
                        finished_at
                 FROM evaluations {filter}"
            ))
            .map_err(|e| self.err(e))?;
        let rows = stmt
            .query_map(values, |r| {
                let weights: String = r.get(7)?;
                let mse: Option<f64> = r.get(8)?;
                let energy: Option<f64> = r.get(9)?;
                Ok((
                    EvaluationRow {
                        id: r.get(0)?,
                        study_id: r.get(1)?,
                        generation: r.get::<_, i64>(2)? as u64,
                        index: r.get::<_, i64>(3)? as usize,
                        genes_json: r.get(4)?,
                        design_id: r.get::<_, i64>(5)? as u32,
                        cluster: r.get::<_, i64>(6)? as usize,
                        weights: [0.0; 8],
                        objectives: mse.zip(energy).map(|(m, e)| [m, e]),
                        feasible: r.get(10)?,
                        violation: r.get(11)?,
                        diagnostics_json: r.get(12)?,
                        wall_s: r.get(13)?,
                        finished_at: r.get(14)?,
                    },
                    weights,
                ))
            })
            .map_err(|e| self.err(e))?
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| self.err(e))?;
        rows.into_iter()
            .map(|(mut row, weights)| {
                row.weights = serde_json::from_str(&weights)
                    .map_err(|err| self.corrupt(format!("evaluation {} weights", row.id), err))?;
                Ok(row)
            })
            .collect()
    }

    // ---- generations ---------------------------------------------------------------------

    /// Records a closed generation; a generation already recorded is left as it is.
    /// Returns whether a row was written.
    pub fn close_generation(&self, g: &NewGeneration) -> Result<bool, StoreError> {
        if !g.hypervolume.is_finite() || g.hypervolume < 0.0 {
            return Err(StoreError::Invalid {
                path: self.path.clone(),
                what: format!("generation {} of study {}", g.generation, g.study_id),
                reason: format!("hypervolume {} must be finite and >= 0", g.hypervolume),
            });
        }
        let population =
            serde_json::to_string(&g.population).map_err(|err| StoreError::Invalid {
                path: self.path.clone(),
                what: "population".into(),
                reason: err.to_string(),
            })?;
        let n = self
            .conn
            .execute(
                &format!(
                    "INSERT OR IGNORE INTO generations
                     (study_id, generation, population_json, rng_json, hypervolume, front_size, closed_at)
                     VALUES (?1, ?2, ?3, ?4, ?5, ?6, {NOW})"
                ),
                params![
                    g.study_id,
                    g.generation as i64,
                    population,
                    g.rng.to_string(),
                    g.hypervolume,
                    g.front_size as i64
                ],
            )
            .map_err(|e| self.err(e))?;
        Ok(n == 1)
    }

    /// The closed generations of a study, in order.
    pub fn generations(&self, study: i64) -> Result<Vec<GenerationRow>, StoreError> {
        let mut stmt = self
            .conn
            .prepare(
                "SELECT study_id, generation, population_json, rng_json, hypervolume, front_size, closed_at
                 FROM generations WHERE study_id = ?1 ORDER BY generation",
            )
            .map_err(|e| self.err(e))?;
        let rows = stmt
            .query_map([study], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, i64>(1)? as u64,
                    r.get::<_, String>(2)?,
                    r.get::<_, String>(3)?,
                    r.get::<_, f64>(4)?,
                    r.get::<_, i64>(5)? as usize,
                    r.get::<_, String>(6)?,
                ))
            })
            .map_err(|e| self.err(e))?
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| self.err(e))?;
        rows.into_iter()
            .map(
                |(study_id, generation, pop, rng, hypervolume, front_size, closed_at)| {
                    let what = || format!("generation {generation} of study {study_id}");
                    let population: Vec<PopulationMember> =
                        serde_json::from_str(&pop).map_err(|e| self.corrupt(what(), e))?;
                    let rng = serde_json::from_str(&rng).map_err(|e| self.corrupt(what(), e))?;
                    Ok(GenerationRow {
                        study_id,
                        generation,
                        population,
                        rng,
                        hypervolume,
                        front_size,
                        closed_at,
                    })
                },
            )
            .collect()
    }

    // ---- flight logs ---------------------------------------------------------------------

    /// Stores (or replaces) the flight log of an evaluation.
    pub fn put_flight_log(
        &self,
        evaluation: i64,
        format: &str,
        data: &[u8],
    ) -> Result<(), StoreError> {
        self.evaluation(evaluation)?;
        self.conn
            .execute(
                &format!(
                    "INSERT OR REPLACE INTO flight_logs (evaluation_id, format, data, created_at)
                     VALUES (?1, ?2, ?3, {NOW})"
                ),
                params![evaluation, format, data],
            )
            .map_err(|e| self.err(e))?;
        Ok(())
    }

    /// The stored flight log of an evaluation as (format, data), if one was recorded.
    pub fn flight_log(&self, evaluation: i64) -> Result<Option<(String, Vec<u8>)>, StoreError> {
        self.conn
            .query_row(
                "SELECT format, data FROM flight_logs WHERE evaluation_id = ?1",
                [evaluation],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()
            .map_err(|e| self.err(e))
    }
}

const STUDY_COLUMNS: &str = "SELECT id, name, preset, config_json, seed, state, stop_requested,
    clustering_id, population_size, generations, reference_mse_total_m2, reference_energy_j,
    runner_pid, error, created_at, updated_at FROM studies";

/// A study row; the inner `Err` is a corrupt state name.
fn study_from_row(r: &Row<'_>) -> rusqlite::Result<Result<StudyRow, String>> {
    let state: String = r.get(5)?;
    let reference: (Option<f64>, Option<f64>) = (r.get(10)?, r.get(11)?);
    let row = StudyRow {
        id: r.get(0)?,
        name: r.get(1)?,
        preset: r.get(2)?,
        config_json: r.get(3)?,
        seed: r.get::<_, i64>(4)? as u64,
        state: StudyState::Queued,
        stop_requested: r.get(6)?,
        clustering_id: r.get(7)?,
        population_size: r.get::<_, i64>(8)? as usize,
        generations: r.get::<_, i64>(9)? as usize,
        reference_point: reference.0.zip(reference.1).map(|(a, b)| [a, b]),
        runner_pid: r.get::<_, Option<i64>>(12)?.map(|p| p as u32),
        error: r.get(13)?,
        created_at: r.get(14)?,
        updated_at: r.get(15)?,
    };
    Ok(state.parse().map(|state| StudyRow { state, ..row }))
}
