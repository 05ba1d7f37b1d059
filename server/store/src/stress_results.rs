//! The `stress_results` table: finished stress tests of stored evaluations, by their key
//! (evaluation, set hash, count, seed, α, jet flown), with the set's text and the result JSON.

use rusqlite::{OptionalExtension, Row, params};

use crate::db::NOW;
use crate::error::StoreError;
use crate::records::{NewStressResult, StressKey, StressResultRow};
use crate::store::Store;

const COLUMNS: &str = "SELECT id, study_id, evaluation_id, set_name, set_sha256, set_toml,
    scenario_count, scenario_seed, alpha, jet_asked, jet_flown, jet_network_path,
    jet_network_sha256, jet_note, result_json, created_at FROM stress_results";

/// The key columns compared with a [`StressKey`] in `?1..?7` (`IS` so that no network equals
/// no network).
const KEY_FILTER: &str = "evaluation_id = ?1 AND set_sha256 = ?2 AND scenario_count = ?3
    AND scenario_seed = ?4 AND alpha = ?5 AND jet_flown = ?6 AND jet_network_sha256 IS ?7";

fn row(r: &Row<'_>) -> rusqlite::Result<StressResultRow> {
    Ok(StressResultRow {
        id: r.get(0)?,
        stored: NewStressResult {
            key: StressKey {
                study_id: r.get(1)?,
                evaluation_id: r.get(2)?,
                set_sha256: r.get(4)?,
                scenario_count: r.get::<_, i64>(6)? as usize,
                scenario_seed: r.get::<_, i64>(7)? as u64, // bit-cast back
                alpha: r.get(8)?,
                jet_flown: r.get(10)?,
                jet_network_sha256: r.get(12)?,
            },
            set_name: r.get(3)?,
            set_toml: r.get(5)?,
            jet_asked: r.get(9)?,
            jet_network_path: r.get(11)?,
            jet_note: r.get(13)?,
            result_json: r.get(14)?,
        },
        created_at: r.get(15)?,
    })
}

impl Store {
    /// Records a finished stress test; one already stored under the same key is kept. Returns
    /// the stored row's id and whether this call wrote it. Refused before anything is written:
    /// an unknown evaluation, one of another study, a count below 1, an α outside (0, 1], a
    /// network path without its hash (or the reverse), a result that is not a JSON object.
    pub fn insert_stress_result(&self, r: &NewStressResult) -> Result<(i64, bool), StoreError> {
        self.check_stress_result(r)?;
        let k = &r.key;
        let written = self
            .db
            .conn
            .execute(
                &format!(
                    "INSERT OR IGNORE INTO stress_results (study_id, evaluation_id, set_name,
                       set_sha256, set_toml, scenario_count, scenario_seed, alpha, jet_asked,
                       jet_flown, jet_network_path, jet_network_sha256, jet_note, result_json,
                       created_at)
                     VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, {NOW})"
                ),
                params![
                    k.study_id,
                    k.evaluation_id,
                    r.set_name,
                    k.set_sha256,
                    r.set_toml,
                    k.scenario_count as i64,
                    k.scenario_seed as i64, // bit-cast: SQLite integers are signed
                    k.alpha,
                    r.jet_asked,
                    k.jet_flown,
                    r.jet_network_path,
                    k.jet_network_sha256,
                    r.jet_note,
                    r.result_json,
                ],
            )
            .map_err(|e| self.db.err(e))?
            == 1;
        let stored = self.stress_result(k)?.ok_or_else(|| {
            self.db
                .corrupt("stress_results", "a row just written cannot be read back")
        })?;
        Ok((stored.id, written))
    }

    fn check_stress_result(&self, r: &NewStressResult) -> Result<(), StoreError> {
        let k = &r.key;
        let invalid = |reason: String| StoreError::Invalid {
            path: self.db.path.clone(),
            what: format!("stress result of evaluation {}", k.evaluation_id),
            reason,
        };
        let evaluation = self.evaluation(k.evaluation_id)?;
        if evaluation.study_id != k.study_id {
            return Err(invalid(format!(
                "the evaluation belongs to study {}, not {}",
                evaluation.study_id, k.study_id
            )));
        }
        if k.scenario_count < 1 {
            return Err(invalid("scenario count 0 (must be at least 1)".into()));
        }
        if !(k.alpha > 0.0 && k.alpha <= 1.0) {
            return Err(invalid(format!("alpha {} must be in (0, 1]", k.alpha)));
        }
        if r.jet_network_path.is_some() != k.jet_network_sha256.is_some() {
            return Err(invalid(
                "a jet network needs both its path and its SHA-256".into(),
            ));
        }
        match serde_json::from_str::<serde_json::Value>(&r.result_json) {
            Ok(serde_json::Value::Object(_)) => Ok(()),
            _ => Err(invalid("the result is not a JSON object".into())),
        }
    }

    /// The stress test stored under `key`, if any.
    pub fn stress_result(&self, key: &StressKey) -> Result<Option<StressResultRow>, StoreError> {
        let found = self
            .db
            .conn
            .query_row(
                &format!("{COLUMNS} WHERE {KEY_FILTER}"),
                params![
                    key.evaluation_id,
                    key.set_sha256,
                    key.scenario_count as i64,
                    key.scenario_seed as i64,
                    key.alpha,
                    key.jet_flown,
                    key.jet_network_sha256,
                ],
                row,
            )
            .optional()
            .map_err(|e| self.db.err(e))?;
        // A row of another study under the same evaluation id cannot exist (the evaluation is
        // checked on insert), but a caller's key may name the wrong study.
        Ok(found.filter(|r| r.stored.key.study_id == key.study_id))
    }

    /// The stress tests of evaluation `evaluation` of study `study`, oldest first.
    pub fn stress_results(
        &self,
        study: i64,
        evaluation: i64,
    ) -> Result<Vec<StressResultRow>, StoreError> {
        let mut stmt = self
            .db
            .conn
            .prepare(&format!(
                "{COLUMNS} WHERE study_id = ?1 AND evaluation_id = ?2 ORDER BY id"
            ))
            .map_err(|e| self.db.err(e))?;
        stmt.query_map([study, evaluation], row)
            .map_err(|e| self.db.err(e))?
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| self.db.err(e))
    }
}
