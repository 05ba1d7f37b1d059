//! One generation of a run, resumable anywhere: the rows stored by earlier runs are checked
//! against the regenerated genomes and reused, the missing evaluations handed to the executor
//! and stored as each one finishes ([`super::collector`]).

use std::collections::BTreeMap;

use jc_optimize::nsga2::Individual;
use jc_optimize::pareto::Evaluation;
use jc_optimize::space::Genome;

use super::Event;
use super::collector::{Collector, StopPoll};
use super::generations::{Member, Run};
use crate::error::StudyError;
use crate::evaluator::Candidate;
use crate::executor::Work;
use crate::pruning::PruneRule;
use crate::records::EvaluationRow;

/// The population member a stored row of `genome` is.
pub(super) fn member_of(genome: Genome, row: &EvaluationRow) -> Member {
    Member {
        individual: Individual {
            genome,
            evaluation: match row.objectives {
                Some(o) if row.feasible => Evaluation::feasible(o.to_vec()),
                // Also a pruned row's (its unflown fraction): it never reaches selection.
                _ => Evaluation::infeasible(row.violation),
            },
        },
        evaluation_id: row.id,
        pruned: row.pruned.is_some(),
    }
}

impl Run<'_> {
    /// The evaluated members of one generation, in genome order: stored rows are reused,
    /// missing ones evaluated by the executor and stored as each finishes. `None` when stopped
    /// before the generation was complete.
    pub(super) fn evaluate_generation(
        &mut self,
        generation: u64,
        genomes: &[Genome],
        prune: Option<&PruneRule>,
    ) -> Result<Option<Vec<Member>>, StudyError> {
        let study = self.study;
        let mut genes_json = Vec::with_capacity(genomes.len());
        let mut candidates = Vec::with_capacity(genomes.len());
        for (index, genome) in genomes.iter().enumerate() {
            genes_json
                .push(serde_json::to_string(&genome.values).map_err(StudyError::json("genes"))?);
            candidates.push(Candidate::from_genome(genome, self.reps).ok_or_else(|| {
                StudyError::Inconsistent {
                    study,
                    reason: format!("generation {generation}, index {index}: genome {genome:?} does not fit the search space"),
                }
            })?);
        }
        let Some(rows) = self.evaluate_candidates(generation, &candidates, &genes_json, prune)?
        else {
            return Ok(None);
        };
        let members = genomes
            .iter()
            .zip(rows)
            .map(|(genome, row)| member_of(genome.clone(), &row))
            .collect();
        Ok(Some(members))
    }

    /// The stored rows of one generation's `candidates` (with their genes as JSON), in order:
    /// rows stored earlier are checked and reused, the missing ones evaluated by the executor
    /// and stored as each finishes. `None` when stopped before every row was stored.
    pub(super) fn evaluate_candidates(
        &mut self,
        generation: u64,
        candidates: &[Candidate],
        genes_json: &[String],
        prune: Option<&PruneRule>,
    ) -> Result<Option<Vec<EvaluationRow>>, StudyError> {
        let study = self.study;
        let mut rows: BTreeMap<usize, EvaluationRow> = BTreeMap::new();
        for row in self.store.generation_evaluations(study, generation)? {
            let expected = genes_json.get(row.index);
            if expected != Some(&row.genes_json) {
                return Err(StudyError::Inconsistent {
                    study,
                    reason: format!(
                        "stored evaluation (generation {generation}, index {}) has genes {} but the study regenerates {} (was it created by another version?)",
                        row.index,
                        row.genes_json,
                        expected.map(String::as_str).unwrap_or("nothing")
                    ),
                });
            }
            if row.pruned.is_some() && prune.is_none() {
                return Err(StudyError::Inconsistent {
                    study,
                    reason: format!(
                        "stored evaluation (generation {generation}, index {}) is pruned, but this generation prunes nothing",
                        row.index
                    ),
                });
            }
            rows.insert(row.index, row);
        }
        let missing: Vec<usize> = (0..candidates.len())
            .filter(|i| !rows.contains_key(i))
            .collect();
        if !missing.is_empty() {
            if self.stop_requested()? {
                (self.observer)(&Event::Stopping);
                return Ok(None);
            }
            let fresh =
                self.evaluate_missing(generation, &missing, &candidates, &genes_json, prune)?;
            rows.extend(fresh);
        }
        if rows.len() < candidates.len() {
            return Ok(None);
        }
        Ok(Some(rows.into_values().collect()))
    }

    /// Hands `missing` to the executor, which delivers each outcome to a [`Collector`] that
    /// stores it at once.
    fn evaluate_missing(
        &mut self,
        generation: u64,
        missing: &[usize],
        candidates: &[Candidate],
        genes_json: &[String],
        prune: Option<&PruneRule>,
    ) -> Result<Vec<(usize, EvaluationRow)>, StudyError> {
        let mut collector = Collector {
            store: &mut *self.store,
            observer: &mut *self.observer,
            study: self.study,
            generation,
            total: self.config.total_evaluations(),
            done: &mut self.done,
            candidates,
            genes_json,
            missing: missing.iter().copied().collect(),
            stored: Vec::new(),
            stop: StopPoll::new(self.interrupt),
        };
        let work = Work {
            study: self.study,
            generation,
            missing,
            candidates,
            prune,
        };
        self.executor.evaluate(&work, &mut collector)?;
        Ok(collector.stored)
    }
}
