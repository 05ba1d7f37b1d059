//! The `generations` table: closed generations (surviving population, random state, hypervolume).

use rusqlite::params;

use crate::db::NOW;
use crate::error::StoreError;
use crate::records::{GenerationRow, NewGeneration, PopulationMember};
use crate::store::Store;

impl Store {
    /// Records a closed generation; a generation already recorded is left as it is.
    /// Returns whether a row was written.
    pub fn close_generation(&self, g: &NewGeneration) -> Result<bool, StoreError> {
        if !g.hypervolume.is_finite() || g.hypervolume < 0.0 {
            return Err(StoreError::Invalid {
                path: self.db.path.clone(),
                what: format!("generation {} of study {}", g.generation, g.study_id),
                reason: format!("hypervolume {} must be finite and >= 0", g.hypervolume),
            });
        }
        let population =
            serde_json::to_string(&g.population).map_err(|err| StoreError::Invalid {
                path: self.db.path.clone(),
                what: "population".into(),
                reason: err.to_string(),
            })?;
        let n = self.db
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
            .map_err(|e| self.db.err(e))?;
        Ok(n == 1)
    }

    /// The closed generations of a study, in order.
    pub fn generations(&self, study: i64) -> Result<Vec<GenerationRow>, StoreError> {
        let mut stmt = self.db
            .conn
            .prepare(
                "SELECT study_id, generation, population_json, rng_json, hypervolume, front_size, closed_at
                 FROM generations WHERE study_id = ?1 ORDER BY generation",
            )
            .map_err(|e| self.db.err(e))?;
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
            .map_err(|e| self.db.err(e))?
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| self.db.err(e))?;
        rows.into_iter()
            .map(
                |(study_id, generation, pop, rng, hypervolume, front_size, closed_at)| {
                    let what = || format!("generation {generation} of study {study_id}");
                    let population: Vec<PopulationMember> =
                        serde_json::from_str(&pop).map_err(|e| self.db.corrupt(what(), e))?;
                    let rng = serde_json::from_str(&rng).map_err(|e| self.db.corrupt(what(), e))?;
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

    /// Records child `child` of a steady-state study with its genome, when it is submitted;
    /// a child already recorded must have the same genome (else an error).
    pub fn record_submission(
        &self,
        study: i64,
        child: u64,
        genes_json: &str,
    ) -> Result<(), StoreError> {
        self.db
            .conn
            .execute(
                &format!(
                    "INSERT OR IGNORE INTO steady_submissions (study_id, child, genes_json, submitted_at)
                     VALUES (?1, ?2, ?3, {NOW})"
                ),
                params![study, child as i64, genes_json],
            )
            .map_err(|e| self.db.err(e))?;
        let stored: String = self
            .db
            .conn
            .query_row(
                "SELECT genes_json FROM steady_submissions WHERE study_id = ?1 AND child = ?2",
                params![study, child as i64],
                |r| r.get(0),
            )
            .map_err(|e| self.db.err(e))?;
        if stored != genes_json {
            return Err(StoreError::Invalid {
                path: self.db.path.clone(),
                what: format!("steady-state child {child} of study {study}"),
                reason: format!("stored with genes {stored}, submitted again with {genes_json}"),
            });
        }
        Ok(())
    }

    /// The submitted children of a steady-state study as (child, genes JSON), in child order.
    pub fn submissions(&self, study: i64) -> Result<Vec<(u64, String)>, StoreError> {
        let mut stmt = self
            .db
            .conn
            .prepare(
                "SELECT child, genes_json FROM steady_submissions WHERE study_id = ?1 ORDER BY child",
            )
            .map_err(|e| self.db.err(e))?;
        stmt.query_map([study], |r| {
            Ok((r.get::<_, i64>(0)? as u64, r.get::<_, String>(1)?))
        })
        .map_err(|e| self.db.err(e))?
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| self.db.err(e))
    }
}
