//! The runner's branch for a design survey ([`crate::survey`]): no NSGA-II, one generation
//! holding every design of the study's DoE in id order, each flown once with the survey's
//! weights. Stored, resumed, stopped and executed (local pool or Slurm) as any generation.

use jc_design::cluster;
use jc_flight::WeightMultipliers;
use jc_optimize::space::{GeneValue, Genome};

use super::generations::Run;
use super::resume::member_of;
use super::{Event, RunOutcome, study_robot};
use crate::config::StudyConfig;
use crate::designs::{clustering_hash, sample};
use crate::error::StudyError;
use crate::evaluator::Candidate;
use crate::persist::StudyRecords;
use crate::records::StudyRow;

/// Every flight of a survey, in design-id order.
pub(super) struct SurveyPlan {
    /// The design's 8 parameters as real genes (what a survey row stores as its genes).
    genomes: Vec<Genome>,
    genes_json: Vec<String>,
    candidates: Vec<Candidate>,
}

impl SurveyPlan {
    /// Regenerates the study's DoE and clustering on its recorded robot (checked against the
    /// stored clustering's content hash) and pairs every design with its cluster.
    pub(super) fn prepare(
        store: &dyn StudyRecords,
        study: &StudyRow,
        config: &StudyConfig,
    ) -> Result<Self, StudyError> {
        let Some(survey) = &config.survey else {
            return Err(StudyError::Inconsistent {
                study: study.id,
                reason: "not a survey".into(),
            });
        };
        let robot = study_robot(study)?;
        let mut designs = sample(config, &robot)?;
        designs.sort_by_key(|d| d.id);
        let clustering = cluster(&designs, &config.clustering)?;
        let stored = store.clustering(study.clustering_id)?;
        if clustering_hash(&clustering)? != stored.content_hash {
            return Err(StudyError::Inconsistent {
                study: study.id,
                reason: format!(
                    "the regenerated clustering differs from stored clustering {} (was the survey created by another version?)",
                    stored.id
                ),
            });
        }
        let mut cluster_of = std::collections::HashMap::with_capacity(designs.len());
        for c in &clustering.clusters {
            for &m in &c.members {
                cluster_of.insert(m, c.index);
            }
        }
        let mut plan = Self {
            genomes: Vec::with_capacity(designs.len()),
            genes_json: Vec::with_capacity(designs.len()),
            candidates: Vec::with_capacity(designs.len()),
        };
        for d in &designs {
            let cluster = *cluster_of
                .get(&d.id)
                .ok_or_else(|| StudyError::Inconsistent {
                    study: study.id,
                    reason: format!("design {} is in no cluster", d.id),
                })?;
            let genome = Genome {
                values: d.params.values().map(GeneValue::Real).to_vec(),
            };
            plan.genes_json
                .push(serde_json::to_string(&genome.values).map_err(StudyError::json("genes"))?);
            plan.genomes.push(genome);
            plan.candidates.push(Candidate {
                cluster,
                design_id: d.id,
                params: d.params,
                weights: WeightMultipliers(survey.weights),
            });
        }
        if plan.candidates.len() != config.total_evaluations() {
            return Err(StudyError::Inconsistent {
                study: study.id,
                reason: format!(
                    "{} designs regenerated, the survey plans {}",
                    plan.candidates.len(),
                    config.total_evaluations()
                ),
            });
        }
        Ok(plan)
    }
}

impl Run<'_> {
    /// Flies (or resumes) every design of `plan`, then closes the one generation.
    pub(super) fn run_survey(&mut self, plan: &SurveyPlan) -> Result<RunOutcome, StudyError> {
        let total = self.config.total_evaluations();
        self.done = self.store.progress(self.study)?.evaluations;
        (self.observer)(&Event::Started {
            study: self.study,
            evaluations_done: self.done,
            evaluations_total: total,
            generations: 0,
        });
        let Some(rows) = self.evaluate_candidates(0, &plan.candidates, &plan.genes_json, None)?
        else {
            return Ok(RunOutcome::Stopped);
        };
        let members: Vec<_> = plan
            .genomes
            .iter()
            .zip(&rows)
            .map(|(genome, row)| member_of(genome.clone(), row))
            .collect();
        // Every flight is stored: a stop requested meanwhile has nothing left to stop.
        self.close_generation(0, &members)?;
        Ok(RunOutcome::Finished)
    }
}
