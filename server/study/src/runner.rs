//! Creating, running and resuming studies.
//!
//! A study is replayed from its database every time it runs: generation 0 is the Latin
//! hypercube of (seed), generation g + 1 the offspring of generation g's survivors (random
//! stream g + 1 of the seed), and each genome's evaluation is read from its row when the row
//! exists and computed (then stored at once) when it does not. The optimiser has no other
//! state, so a study stopped or killed anywhere resumes to exactly the results of an
//! uninterrupted run, re-running only the evaluations whose rows are missing.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use jc_design::{RobotRecord, Workbench};
use jc_optimize::hypervolume::hypervolume_2d;
use jc_optimize::nsga2::{Individual, Nsga2};
use jc_optimize::pareto::{Evaluation, non_dominated};
use jc_optimize::space::Genome;

use crate::config::StudyConfig;
use crate::designs::{Representative, prepare};
use crate::error::StudyError;
use crate::evaluator::{Candidate, Evaluated, Evaluator, FlightEvaluator};
use crate::executor::{Executor, ExecutorSettings, LocalExecutor, Sink, SlurmExecutor, Work};
use crate::persist::{RunnerLease, StudyRecords, StudyStore};
use crate::pruning::PruneRule;
use crate::records::{
    EvaluationRow, NewEvaluation, NewGeneration, NewStudy, PopulationMember, StudyRow, StudyState,
};

/// How often a running generation looks at the database's stop flag.
pub const STOP_POLL: Duration = Duration::from_millis(50);

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunOutcome {
    /// Every generation closed.
    Finished,
    /// Stopped on request at an evaluation boundary; resumable.
    Stopped,
}

/// Progress reports of a run.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// The run starts: what is already stored, what remains.
    Started {
        study: i64,
        evaluations_done: usize,
        evaluations_total: usize,
        generations: usize,
    },
    /// An evaluation finished and was stored.
    Evaluated {
        generation: u64,
        index: usize,
        /// The id of the stored evaluation row.
        evaluation_id: i64,
        feasible: bool,
        /// Stopped early: it could not survive selection.
        pruned: bool,
        wall_s: f64,
        evaluations_done: usize,
        evaluations_total: usize,
    },
    /// A generation closed (0 = the initial population).
    GenerationClosed {
        generation: u64,
        generations: usize,
        hypervolume: f64,
        front_size: usize,
    },
    /// A stop was requested; the evaluations already running finish and are stored.
    Stopping,
}

/// Samples and clusters the designs of `config` on `robot` and records a `queued` study with
/// the robot's record; returns its id.
pub fn create_study(
    store: &mut dyn StudyRecords,
    config: &StudyConfig,
    robot: &Workbench,
) -> Result<i64, StudyError> {
    config.validate()?;
    let basis = prepare(config, robot)?;
    let config_json = serde_json::to_string(config).map_err(StudyError::json("study config"))?;
    let study = NewStudy {
        name: config.name.clone(),
        preset: config.preset.name().into(),
        config_json,
        seed: config.seed,
        population_size: config.nsga2.population_size,
        generations: config.nsga2.generations,
        robot_json: serde_json::to_string(robot.record())
            .map_err(StudyError::json("robot record"))?,
    };
    Ok(store.create_study(&basis.design_set, &basis.clustering, &study)?)
}

/// The robot a study co-designs, rebuilt from its record: every file is checked against the
/// recorded SHA-256, and a changed or missing one is an error naming it (nothing is written).
/// Studies created before robots were recorded co-design the built-in iRonCub-Mk3.
pub fn study_robot(study: &StudyRow) -> Result<Workbench, StudyError> {
    let Some(json) = &study.robot_json else {
        return Ok(Workbench::builtin());
    };
    let record: RobotRecord = serde_json::from_str(json)
        .map_err(StudyError::json(format!("study {} robot record", study.id)))?;
    Workbench::from_record(&record).map_err(|source| StudyError::Robot {
        study: study.id,
        source,
    })
}

/// Which robot a study co-designs, for people: `builtin` or the URDF path (and the variation
/// spec when not the built-in), with the record's hash. Reads the record only (no file).
pub fn robot_label(study: &StudyRow) -> String {
    let Some(json) = &study.robot_json else {
        return "builtin (recorded before robot records)".into();
    };
    match serde_json::from_str::<RobotRecord>(json) {
        Ok(r) => format!(
            "{} (sha256 {})",
            r.source.describe(),
            &r.sha256[..12.min(r.sha256.len())]
        ),
        Err(e) => format!("unreadable robot record: {e}"),
    }
}

/// The configuration a study was created with.
pub fn study_config(study: &StudyRow) -> Result<StudyConfig, StudyError> {
    let config: StudyConfig = serde_json::from_str(&study.config_json).map_err(
        StudyError::json(format!("study {} configuration", study.id)),
    )?;
    config.validate()?;
    Ok(config)
}

/// The representatives a study searches.
pub fn representatives(
    store: &dyn StudyRecords,
    study: &StudyRow,
) -> Result<Vec<Representative>, StudyError> {
    let row = store.clustering(study.clustering_id)?;
    let reps: Vec<Representative> = serde_json::from_str(&row.representatives_json).map_err(
        StudyError::json(format!("clustering {} representatives", row.id)),
    )?;
    if reps.iter().enumerate().any(|(i, r)| r.cluster != i) {
        return Err(StudyError::Inconsistent {
            study: study.id,
            reason: format!("clustering {} representatives are not indexed 0..K", row.id),
        });
    }
    Ok(reps)
}

/// Runs (or resumes) a study on the local thread pool with `evaluator` until it finishes or
/// is stopped: by `interrupt`, or by the database's stop flag (`jetcodesign study stop`). The
/// caller holds the database's runner lock.
pub fn run_study<E: Evaluator>(
    store: &mut dyn StudyStore,
    lock: &dyn RunnerLease,
    study_id: i64,
    evaluator: &E,
    interrupt: &AtomicBool,
    observer: &mut (dyn FnMut(&Event) + Send),
) -> Result<RunOutcome, StudyError> {
    let mut executor = LocalExecutor::new(evaluator);
    run_study_with(store, lock, study_id, &mut executor, interrupt, observer)
}

/// Runs (or resumes) a study on the executor stored with it ([`ExecutorSettings::load`]: the
/// local pool with the [`FlightEvaluator`] unless it was created for Slurm); `log` receives
/// the executor's notes (e.g. submitted Slurm jobs).
pub fn run_stored_study(
    store: &mut dyn StudyStore,
    lock: &dyn RunnerLease,
    study_id: i64,
    interrupt: &AtomicBool,
    observer: &mut (dyn FnMut(&Event) + Send),
    log: Box<dyn FnMut(&str) + Send>,
) -> Result<RunOutcome, StudyError> {
    let study = store.study(study_id)?;
    if study.state == StudyState::Finished {
        return Ok(RunOutcome::Finished);
    }
    let config = study_config(&study)?;
    match ExecutorSettings::load(store, study_id)? {
        ExecutorSettings::Local => {
            let evaluator = FlightEvaluator::new(&config, &study_robot(&study)?)?;
            run_study(store, lock, study_id, &evaluator, interrupt, observer)
        }
        ExecutorSettings::Slurm(settings) => {
            let mut executor = match SlurmExecutor::new(&study, &config, settings, store.location())
            {
                Ok(e) => e,
                Err(e) => {
                    // Recorded like a run's own failure (a bad work directory, a missing worker).
                    store.set_state(study_id, StudyState::Failed, Some(&e.to_string()))?;
                    return Err(e);
                }
            };
            executor.set_log(log);
            run_study_with(store, lock, study_id, &mut executor, interrupt, observer)
        }
    }
}

/// Runs (or resumes) a study with `executor` computing its evaluations; otherwise like
/// [`run_study`]. The results do not depend on the executor.
pub fn run_study_with(
    store: &mut dyn StudyStore,
    lock: &dyn RunnerLease,
    study_id: i64,
    executor: &mut dyn Executor,
    interrupt: &AtomicBool,
    observer: &mut (dyn FnMut(&Event) + Send),
) -> Result<RunOutcome, StudyError> {
    if !lock.covers(store.location()) {
        return Err(StudyError::Inconsistent {
            study: study_id,
            reason: format!(
                "{} is not the one of database {}",
                lock.describe(),
                store.location().display()
            ),
        });
    }
    let study = store.study(study_id)?;
    if study.state == StudyState::Finished {
        return Ok(RunOutcome::Finished);
    }
    let config = study_config(&study)?;
    let reps = representatives(store, &study)?;
    if reps.len() != config.clustering.k {
        return Err(StudyError::Inconsistent {
            study: study_id,
            reason: format!(
                "{} representatives stored, K = {}",
                reps.len(),
                config.clustering.k
            ),
        });
    }
    if config.pruning && !executor.prunes() {
        return Err(StudyError::Inconsistent {
            study: study_id,
            reason: "the study prunes flights but its executor cannot (create it without pruning)"
                .into(),
        });
    }
    store.mark_running(study_id, std::process::id())?;
    let mut run = Run {
        store,
        executor,
        study: study_id,
        config: &config,
        reps: &reps,
        nsga2: Nsga2::new(config.space(), config.nsga2.clone())?,
        interrupt,
        observer,
        done: 0,
    };
    let result = run.run();
    // Record how the run ended; a failure to do so must not hide the run's own error.
    let (state, error) = match &result {
        Ok(RunOutcome::Finished) => (StudyState::Finished, None),
        Ok(RunOutcome::Stopped) => (StudyState::Stopped, None),
        Err(e) => (StudyState::Failed, Some(e.to_string())),
    };
    let recorded = run.store.set_state(study_id, state, error.as_deref());
    let outcome = result?;
    recorded?;
    Ok(outcome)
}

struct Run<'a> {
    store: &'a mut dyn StudyStore,
    executor: &'a mut dyn Executor,
    study: i64,
    config: &'a StudyConfig,
    reps: &'a [Representative],
    nsga2: Nsga2,
    interrupt: &'a AtomicBool,
    observer: &'a mut (dyn FnMut(&Event) + Send),
    done: usize,
}

/// A population member with the id of its evaluation row.
#[derive(Clone)]
struct Member {
    individual: Individual,
    evaluation_id: i64,
    /// A pruned flight: it has no objectives and never enters selection.
    pruned: bool,
}

impl Run<'_> {
    fn run(&mut self) -> Result<RunOutcome, StudyError> {
        let total = self.config.total_evaluations();
        self.done = self.store.progress(self.study)?.evaluations;
        (self.observer)(&Event::Started {
            study: self.study,
            evaluations_done: self.done,
            evaluations_total: total,
            generations: self.config.nsga2.generations,
        });
        let initial = self.nsga2.initial_population();
        let Some(evaluated) = self.evaluate_generation(0, &initial, None)? else {
            return Ok(RunOutcome::Stopped);
        };
        let mut population = self.survive(Vec::new(), evaluated)?;
        let mut stop = self.close_generation(0, &population)?;
        for g in 0..self.config.nsga2.generations as u64 {
            if stop {
                return Ok(RunOutcome::Stopped);
            }
            let parents: Vec<Individual> =
                population.iter().map(|m| m.individual.clone()).collect();
            let children = self.nsga2.offspring(&parents, g)?;
            let rule = self.prune_rule(&population);
            let Some(evaluated) = self.evaluate_generation(g + 1, &children, rule.as_ref())? else {
                return Ok(RunOutcome::Stopped);
            };
            population = self.survive(population, evaluated)?;
            stop = self.close_generation(g + 1, &population)?;
        }
        Ok(RunOutcome::Finished)
    }

    /// The pruning rule for the offspring of `parents`, when the study prunes: the parents
    /// alone decide, so that it is the same in every run of the study ([`crate::pruning`]).
    fn prune_rule(&self, parents: &[Member]) -> Option<PruneRule> {
        if !self.config.pruning {
            return None;
        }
        let objectives: Vec<Option<[f64; 2]>> = parents
            .iter()
            .map(|m| {
                let e = &m.individual.evaluation;
                e.is_feasible().then(|| [e.objectives[0], e.objectives[1]])
            })
            .collect();
        PruneRule::from_parents(&objectives, self.config.nsga2.population_size)
    }

    fn stop_requested(&self) -> Result<bool, StudyError> {
        Ok(self.interrupt.load(Ordering::SeqCst) || self.store.stop_requested(self.study)?)
    }

    /// Elitist survival, keeping track of which row each survivor came from.
    fn survive(
        &self,
        parents: Vec<Member>,
        offspring: Vec<Member>,
    ) -> Result<Vec<Member>, StudyError> {
        // A pruned offspring is strictly dominated by every parent: it can neither survive nor
        // change a survivor's rank or crowding, so selection runs without it.
        let offspring: Vec<Member> = offspring.into_iter().filter(|m| !m.pruned).collect();
        let individuals = |ms: &[Member]| ms.iter().map(|m| m.individual.clone()).collect();
        let survivors = self
            .nsga2
            .survive(individuals(&parents), individuals(&offspring))?;
        let mut pool = parents;
        pool.extend(offspring);
        // `survive` moves individuals out of the pool; find each one's first unused match.
        let mut used = vec![false; pool.len()];
        survivors
            .into_iter()
            .map(|ind| {
                let k = (0..pool.len())
                    .find(|&k| !used[k] && pool[k].individual == ind)
                    .ok_or_else(|| StudyError::Inconsistent {
                        study: self.study,
                        reason: "a survivor is not in the pool".into(),
                    })?;
                used[k] = true;
                Ok(pool[k].clone())
            })
            .collect()
    }

    /// Records a closed generation (fixing the reference point first if needed); returns
    /// whether a stop was requested meanwhile.
    fn close_generation(
        &mut self,
        generation: u64,
        population: &[Member],
    ) -> Result<bool, StudyError> {
        let feasible: Vec<Vec<f64>> = population
            .iter()
            .filter(|m| m.individual.evaluation.is_feasible())
            .map(|m| m.individual.evaluation.objectives.clone())
            .collect();
        let mut reference = self.store.study(self.study)?.reference_point;
        if reference.is_none() && !feasible.is_empty() {
            let worst = |k: usize| {
                feasible
                    .iter()
                    .map(|p| p[k])
                    .fold(f64::NEG_INFINITY, f64::max)
            };
            let proposal = [
                worst(0) * self.config.reference_scale,
                worst(1) * self.config.reference_scale,
            ];
            reference = Some(self.store.fix_reference_point(self.study, proposal)?);
        }
        let front = non_dominated(&feasible);
        let hypervolume = match reference {
            Some(r) => {
                let points: Vec<Vec<f64>> = front.iter().map(|&i| feasible[i].clone()).collect();
                hypervolume_2d(&points, r)?
            }
            None => 0.0,
        };
        let members: Vec<PopulationMember> = population
            .iter()
            .map(|m| {
                Ok(PopulationMember {
                    evaluation_id: m.evaluation_id,
                    genes: serde_json::to_value(&m.individual.genome.values)
                        .map_err(StudyError::json("genes"))?,
                })
            })
            .collect::<Result<_, StudyError>>()?;
        let record = NewGeneration {
            study_id: self.study,
            generation,
            population: members,
            rng: serde_json::json!({
                "generator": "ChaCha8",
                "seed": self.config.nsga2.seed,
                "next_offspring_stream": generation + 1,
            }),
            hypervolume,
            front_size: front.len(),
        };
        if !self.store.close_generation(&record)? {
            // Already closed by an earlier run: it must be what this run recomputed.
            let stored = self
                .store
                .generations(self.study)?
                .into_iter()
                .find(|g| g.generation == generation);
            let ids =
                |p: &[PopulationMember]| p.iter().map(|m| m.evaluation_id).collect::<Vec<_>>();
            if let Some(stored) = stored
                && (ids(&stored.population) != ids(&record.population)
                    || stored.hypervolume.to_bits() != hypervolume.to_bits())
            {
                return Err(StudyError::Inconsistent {
                    study: self.study,
                    reason: format!(
                        "generation {generation} as stored differs from its recomputation (was the study created by another version?)"
                    ),
                });
            }
        }
        (self.observer)(&Event::GenerationClosed {
            generation,
            generations: self.config.nsga2.generations,
            hypervolume,
            front_size: front.len(),
        });
        self.stop_requested()
    }

    /// The evaluated members of one generation, in genome order: stored rows are reused,
    /// missing ones evaluated by the executor and stored as each finishes. `None` when stopped
    /// before the generation was complete.
    fn evaluate_generation(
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
        let missing: Vec<usize> = (0..genomes.len())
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
        if rows.len() < genomes.len() {
            return Ok(None);
        }
        let members = genomes
            .iter()
            .zip(rows.into_values())
            .map(|(genome, row)| Member {
                individual: Individual {
                    genome: genome.clone(),
                    evaluation: match row.objectives {
                        Some(o) if row.feasible => Evaluation::feasible(o.to_vec()),
                        // Also a pruned row's (its unflown fraction): it never reaches selection.
                        _ => Evaluation::infeasible(row.violation),
                    },
                },
                evaluation_id: row.id,
                pruned: row.pruned.is_some(),
            })
            .collect();
        Ok(Some(members))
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
            interrupt: self.interrupt,
            study: self.study,
            generation,
            total: self.config.total_evaluations(),
            done: &mut self.done,
            candidates,
            genes_json,
            missing: missing.iter().copied().collect(),
            stored: Vec::new(),
            last_poll: Instant::now(),
            stopping: false,
            interrupted: false,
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

/// The runner's [`Sink`]: stores each delivered outcome, reports it, and polls for a stop.
struct Collector<'a> {
    store: &'a mut dyn StudyStore,
    observer: &'a mut (dyn FnMut(&Event) + Send),
    interrupt: &'a AtomicBool,
    study: i64,
    generation: u64,
    total: usize,
    done: &'a mut usize,
    candidates: &'a [Candidate],
    genes_json: &'a [String],
    /// Indices not delivered yet.
    missing: BTreeSet<usize>,
    stored: Vec<(usize, EvaluationRow)>,
    last_poll: Instant,
    stopping: bool,
    /// The stop came from the interrupt, not the database flag.
    interrupted: bool,
}

impl Sink for Collector<'_> {
    fn deliver(&mut self, index: usize, outcome: Evaluated, wall_s: f64) -> Result<(), StudyError> {
        if !self.missing.remove(&index) {
            return Ok(());
        }
        let row = store_outcome(
            self.store,
            self.study,
            self.generation,
            index,
            &self.candidates[index],
            &self.genes_json[index],
            outcome,
            wall_s,
        )?;
        *self.done += 1;
        (self.observer)(&Event::Evaluated {
            generation: self.generation,
            index,
            evaluation_id: row.id,
            feasible: row.feasible,
            pruned: row.pruned.is_some(),
            wall_s,
            evaluations_done: *self.done,
            evaluations_total: self.total,
        });
        self.stored.push((index, row));
        Ok(())
    }

    fn is_missing(&self, index: usize) -> bool {
        self.missing.contains(&index)
    }

    fn stop_requested(&mut self) -> Result<bool, StudyError> {
        if self.stopping {
            return Ok(true);
        }
        let mut stop = self.interrupt.load(Ordering::SeqCst);
        self.interrupted = stop;
        if !stop && self.last_poll.elapsed() >= STOP_POLL {
            self.last_poll = Instant::now();
            stop = self.store.stop_requested(self.study)?;
        }
        if stop {
            self.stopping = true;
            (self.observer)(&Event::Stopping);
        }
        Ok(stop)
    }

    fn interrupted(&self) -> bool {
        self.interrupted
    }

    fn store(&mut self) -> &mut dyn StudyStore {
        self.store
    }
}

/// Checks an outcome and stores it as the evaluation (generation, index) of a study.
#[allow(clippy::too_many_arguments)]
fn store_outcome(
    store: &mut dyn StudyStore,
    study: i64,
    generation: u64,
    index: usize,
    candidate: &Candidate,
    genes_json: &str,
    outcome: Evaluated,
    wall_s: f64,
) -> Result<EvaluationRow, StudyError> {
    let record = NewEvaluation {
        study_id: study,
        generation,
        index,
        genes_json: genes_json.to_string(),
        design_id: candidate.design_id,
        cluster: candidate.cluster,
        weights: candidate.weights.0,
        objectives: outcome.outcome.objectives,
        violation: outcome.outcome.violation,
        diagnostics_json: outcome.diagnostics_json(),
        wall_s,
        pruned: outcome.outcome.pruned,
    };
    record.check().map_err(|reason| StudyError::Outcome {
        study,
        generation,
        index,
        reason,
    })?;
    let id = store.insert_evaluation(&record)?;
    Ok(store.evaluation(id)?)
}
