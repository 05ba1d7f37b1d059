//! The `flight_logs` table: replay logs recorded on demand, one per evaluation.

use rusqlite::{OptionalExtension, params};

use crate::db::NOW;
use crate::error::StoreError;
use crate::store::Store;

impl Store {
    /// Stores (or replaces) the flight log of an evaluation.
    pub fn put_flight_log(
        &self,
        evaluation: i64,
        format: &str,
        data: &[u8],
    ) -> Result<(), StoreError> {
        self.evaluation(evaluation)?;
        self.db
            .conn
            .execute(
                &format!(
                    "INSERT OR REPLACE INTO flight_logs (evaluation_id, format, data, created_at)
                     VALUES (?1, ?2, ?3, {NOW})"
                ),
                params![evaluation, format, data],
            )
            .map_err(|e| self.db.err(e))?;
        Ok(())
    }

    /// The stored flight log of an evaluation as (format, data), if one was recorded.
    pub fn flight_log(&self, evaluation: i64) -> Result<Option<(String, Vec<u8>)>, StoreError> {
        self.db
            .conn
            .query_row(
                "SELECT format, data FROM flight_logs WHERE evaluation_id = ?1",
                [evaluation],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .optional()
            .map_err(|e| self.db.err(e))
    }
}
