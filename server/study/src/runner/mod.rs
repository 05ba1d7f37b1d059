//! Creating, running and resuming studies.
//!
//! A study is replayed from its database every time it runs: generation 0 is the Latin
//! hypercube of (seed), generation g + 1 the offspring of generation g's survivors (random
//! stream g + 1 of the seed), and each genome's evaluation is read from its row when the row
//! exists and computed (then stored at once) when it does not. The optimiser has no other
//! state, so a study stopped or killed anywhere resumes to exactly the results of an
//! uninterrupted run, re-running only the evaluations whose rows are missing.
//!
//! - [`setup`]: creating a study and reading back what it was created with (configuration,
//!   robot, representatives).
//! - [`events`]: the progress reports a run sends its observer.
//! - `generations`: the generation loop (evaluate, survive, close), replayed from the seed.
//! - `resume`: a generation's stored rows reused, the missing ones handed to the executor.
//! - `collector`: each delivered outcome checked and stored at once.

mod collector;
pub mod events;
mod generations;
mod resume;
pub mod setup;
mod steady;
mod survey;

use std::sync::atomic::AtomicBool;
use std::time::Duration;

use jc_optimize::nsga2::Nsga2;

use crate::error::StudyError;
use crate::evaluator::{Evaluator, FlightEvaluator};
use crate::executor::{Executor, ExecutorSettings, LocalExecutor, SlurmExecutor};
use crate::persist::{RunnerLease, StudyStore};
use crate::records::StudyState;

pub use events::Event;
pub use setup::{create_study, representatives, robot_label, study_config, study_robot};

use generations::Run;
use survey::SurveyPlan;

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
    // A survey flies the designs of its DoE; a co-design study searches with NSGA-II.
    enum Plan {
        Survey(SurveyPlan),
        Search(Nsga2),
    }
    let plan = match config.survey {
        Some(_) => Plan::Survey(SurveyPlan::prepare(&*store, &study, &config)?),
        None => Plan::Search(Nsga2::new(config.space(), config.nsga2.clone())?),
    };
    store.mark_running(study_id, std::process::id())?;
    let mut run = Run {
        store,
        executor,
        study: study_id,
        config: &config,
        reps: &reps,
        interrupt,
        observer,
        done: 0,
    };
    let result = match &plan {
        Plan::Survey(plan) => run.run_survey(plan),
        Plan::Search(nsga2) => run.run(nsga2),
    };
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
