//! The flights of a generation on a remote executor. A nominal study flies one flight per
//! evaluation; a robust study flies N, one per scenario of its draw, each its own flight (a
//! Slurm array task of its own with `--slurm-chunk 1`). Flight `f` of a generation is scenario
//! `f mod N` of evaluation `f div N`, so the numbers of one evaluation's flights are
//! consecutive and every flight has one number whatever was already flown.
//!
//! [`Reduction`] gathers the scenarios of each evaluation as they come back, in any order, and
//! once all N are in reduces them in scenario order with the same [`reduce`] as the in-process
//! evaluator (`FlightEvaluator`'s robust outcome), so the stored rows are those of a local run.

use std::collections::BTreeMap;

use super::batch::FlownFlight;
use crate::evaluator::{Evaluated, Outcome};
use crate::robust::{RobustSettings, ScenarioRecord, reduce};

/// How a generation's evaluations are numbered as flights.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightPlan {
    /// N for a robust study, `None` for a nominal one.
    scenarios: Option<usize>,
}

impl FlightPlan {
    /// The plan of a study with `robust` settings (`None`: one nominal flight per evaluation).
    pub fn new(robust: Option<&RobustSettings>) -> Self {
        Self {
            scenarios: robust.map(|r| r.scenario_count),
        }
    }

    /// Flights per evaluation.
    pub fn per_evaluation(&self) -> usize {
        self.scenarios.unwrap_or(1)
    }

    /// The flights of evaluation `index`, in scenario order.
    pub fn flights_of(&self, index: usize) -> impl Iterator<Item = usize> {
        let n = self.per_evaluation();
        index * n..(index + 1) * n
    }

    /// The evaluation flight `flight` belongs to.
    pub fn evaluation(&self, flight: usize) -> usize {
        flight / self.per_evaluation()
    }

    /// The scenario flight `flight` flies (`None`: the nominal flight).
    pub fn scenario(&self, flight: usize) -> Option<usize> {
        self.scenarios.map(|n| flight % n)
    }
}

/// The scenarios of robust evaluations gathered so far, by evaluation index.
#[derive(Debug)]
pub struct Reduction {
    robust: Option<RobustSettings>,
    /// Per evaluation, its scenarios' records and flight times (by scenario index).
    partial: BTreeMap<usize, Vec<Option<(ScenarioRecord, f64)>>>,
}

impl Reduction {
    /// Gathers for a study with `robust` settings (`None`: every flight is an evaluation).
    pub fn new(robust: Option<&RobustSettings>) -> Self {
        Self {
            robust: robust.cloned(),
            partial: BTreeMap::new(),
        }
    }

    /// Takes one flight; gives the evaluation it completes, with its flight time (a robust
    /// evaluation's: the sum of its scenarios'), if it completes one. A flight for a scenario
    /// already taken is ignored.
    pub fn take(&mut self, flight: FlownFlight) -> Option<(usize, Evaluated, f64)> {
        let FlownFlight {
            index,
            scenario,
            evaluated,
            wall_s,
        } = flight;
        let (Some(robust), Some((scenario, drawn))) = (&self.robust, scenario) else {
            return Some((index, evaluated, wall_s));
        };
        if !drawn {
            // The design or the draw failed: the same for every scenario, and the in-process
            // evaluator's outcome for the evaluation as a whole.
            self.partial.remove(&index);
            return Some((index, evaluated, wall_s));
        }
        let n = robust.scenario_count;
        let slots = self.partial.entry(index).or_insert_with(|| vec![None; n]);
        let slot = slots.get_mut(scenario)?;
        if slot.is_none() {
            *slot = Some((ScenarioRecord::of(scenario, &evaluated), wall_s));
        }
        if slots.iter().any(Option::is_none) {
            return None;
        }
        let (records, walls): (Vec<ScenarioRecord>, Vec<f64>) =
            self.partial.remove(&index)?.into_iter().flatten().unzip();
        let (objectives, violation, failure_reason) =
            reduce(robust.statistic, robust.max_failure, &records);
        let outcome = Outcome {
            objectives,
            violation,
            failure_reason,
            flight: None,
            pruned: None,
            scenarios: records,
        };
        Some((index, outcome.into(), walls.iter().sum()))
    }
}
