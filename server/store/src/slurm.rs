//! The `study_executors` and `slurm_tasks` tables: the executor a study runs on, and the Slurm
//! array tasks of its generations.

use rusqlite::{OptionalExtension, params};

use crate::db::NOW;
use crate::error::StoreError;
use crate::records::{ExecutorRow, SlurmTaskRow, SlurmTaskState};
use crate::store::Store;

impl Store {
    /// Records (or replaces) the executor a study runs on.
    pub fn set_executor(&self, study: i64, executor: &ExecutorRow) -> Result<(), StoreError> {
        self.study(study)?;
        if executor.kind != "local" && executor.kind != "slurm" {
            return Err(StoreError::Invalid {
                path: self.db.path.clone(),
                what: format!("study {study} executor"),
                reason: format!("unknown kind '{}' (expected local or slurm)", executor.kind),
            });
        }
        self.db
            .conn
            .execute(
                &format!(
                    "INSERT INTO study_executors (study_id, kind, settings_json, updated_at)
                     VALUES (?1, ?2, ?3, {NOW})
                     ON CONFLICT (study_id) DO UPDATE SET kind = ?2, settings_json = ?3,
                       updated_at = {NOW}"
                ),
                params![study, executor.kind, executor.settings_json],
            )
            .map_err(|e| self.db.err(e))?;
        Ok(())
    }

    /// The executor a study runs on; `None` for the default (the local thread pool).
    pub fn executor(&self, study: i64) -> Result<Option<ExecutorRow>, StoreError> {
        self.db
            .conn
            .query_row(
                "SELECT kind, settings_json FROM study_executors WHERE study_id = ?1",
                [study],
                |r| {
                    Ok(ExecutorRow {
                        kind: r.get(0)?,
                        settings_json: r.get(1)?,
                    })
                },
            )
            .optional()
            .map_err(|e| self.db.err(e))
    }

    /// Defines new chunks of a generation (state `new`), all or none.
    pub fn define_slurm_tasks(
        &mut self,
        study: i64,
        generation: u64,
        chunks: &[(u32, Vec<usize>)],
    ) -> Result<(), StoreError> {
        let path = self.db.path.clone();
        let busy_ms = self.db.busy_ms;
        let e = |err| StoreError::sqlite(&path, busy_ms, err);
        let tx = self
            .db
            .conn
            .transaction_with_behavior(rusqlite::TransactionBehavior::Immediate)
            .map_err(e)?;
        for (chunk, indices) in chunks {
            let indices = serde_json::to_string(indices).map_err(|err| StoreError::Invalid {
                path: path.clone(),
                what: "chunk indices".into(),
                reason: err.to_string(),
            })?;
            tx.execute(
                &format!(
                    "INSERT INTO slurm_tasks (study_id, generation, chunk, indices_json, state, updated_at)
                     VALUES (?1, ?2, ?3, ?4, 'new', {NOW})"
                ),
                params![study, generation as i64, chunk, indices],
            )
            .map_err(e)?;
        }
        tx.commit().map_err(e)
    }

    /// Records that `chunks` of a generation were submitted as job array `job_id`.
    pub fn record_slurm_submission(
        &mut self,
        study: i64,
        generation: u64,
        chunks: &[u32],
        job_id: &str,
    ) -> Result<(), StoreError> {
        let path = self.db.path.clone();
        let busy_ms = self.db.busy_ms;
        let e = |err| StoreError::sqlite(&path, busy_ms, err);
        let tx = self
            .db
            .conn
            .transaction_with_behavior(rusqlite::TransactionBehavior::Immediate)
            .map_err(e)?;
        for chunk in chunks {
            tx.execute(
                &format!(
                    "UPDATE slurm_tasks SET job_id = ?4, state = 'pending', slurm_state = NULL,
                       submissions = submissions + 1, updated_at = {NOW}
                     WHERE study_id = ?1 AND generation = ?2 AND chunk = ?3"
                ),
                params![study, generation as i64, chunk, job_id],
            )
            .map_err(e)?;
        }
        tx.commit().map_err(e)
    }

    /// Records a chunk's new state (and what Slurm last said); `failed` counts one failure.
    pub fn update_slurm_task(
        &self,
        study: i64,
        generation: u64,
        chunk: u32,
        state: SlurmTaskState,
        slurm_state: Option<&str>,
        failed: bool,
    ) -> Result<(), StoreError> {
        self.db
            .conn
            .execute(
                &format!(
                    "UPDATE slurm_tasks SET state = ?4, slurm_state = coalesce(?5, slurm_state),
                       failures = failures + ?6, updated_at = {NOW}
                     WHERE study_id = ?1 AND generation = ?2 AND chunk = ?3"
                ),
                params![
                    study,
                    generation as i64,
                    chunk,
                    state.name(),
                    slurm_state,
                    failed as i64
                ],
            )
            .map_err(|e| self.db.err(e))?;
        Ok(())
    }

    /// The chunks of one generation of a study (every generation with `None`), by
    /// generation then chunk.
    pub fn slurm_tasks(
        &self,
        study: i64,
        generation: Option<u64>,
    ) -> Result<Vec<SlurmTaskRow>, StoreError> {
        let mut stmt = self
            .db
            .conn
            .prepare(
                "SELECT study_id, generation, chunk, indices_json, job_id, state, slurm_state,
                        submissions, failures, updated_at
                 FROM slurm_tasks WHERE study_id = ?1 AND (?2 IS NULL OR generation = ?2)
                 ORDER BY generation, chunk",
            )
            .map_err(|e| self.db.err(e))?;
        let rows = stmt
            .query_map(params![study, generation.map(|g| g as i64)], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, i64>(1)? as u64,
                    r.get::<_, u32>(2)?,
                    r.get::<_, String>(3)?,
                    r.get::<_, Option<String>>(4)?,
                    r.get::<_, String>(5)?,
                    r.get::<_, Option<String>>(6)?,
                    r.get::<_, u32>(7)?,
                    r.get::<_, u32>(8)?,
                    r.get::<_, String>(9)?,
                ))
            })
            .map_err(|e| self.db.err(e))?
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| self.db.err(e))?;
        rows.into_iter()
            .map(
                |(
                    study_id,
                    generation,
                    chunk,
                    indices,
                    job_id,
                    state,
                    slurm_state,
                    submissions,
                    failures,
                    updated_at,
                )| {
                    let what = || {
                        format!("Slurm task {chunk} of study {study_id} generation {generation}")
                    };
                    Ok(SlurmTaskRow {
                        study_id,
                        generation,
                        chunk,
                        indices: serde_json::from_str(&indices)
                            .map_err(|e| self.db.corrupt(what(), e))?,
                        job_id,
                        state: state.parse().map_err(|e| self.db.corrupt(what(), e))?,
                        slurm_state,
                        submissions,
                        failures,
                        updated_at,
                    })
                },
            )
            .collect()
    }
}
