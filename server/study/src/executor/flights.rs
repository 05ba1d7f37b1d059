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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluator::{Outcome, not_started};
    use crate::robust::Statistic;
    use crate::scenarios::ScenarioSet;

    fn robust(n: usize) -> RobustSettings {
        let set = ScenarioSet::builtin("lab").unwrap().unwrap();
        RobustSettings::new("lab", set, n, 1, Statistic::Worst, Some(0.5)).unwrap()
    }

    fn flight(index: usize, scenario: usize, outcome: Outcome, wall_s: f64) -> FlownFlight {
        FlownFlight {
            index,
            scenario: Some((scenario, true)),
            evaluated: outcome.into(),
            wall_s,
        }
    }

    #[test]
    fn flights_are_numbered_by_evaluation_then_scenario() {
        let plan = FlightPlan::new(Some(&robust(3)));
        assert_eq!(plan.flights_of(2).collect::<Vec<_>>(), [6, 7, 8]);
        assert_eq!((plan.evaluation(7), plan.scenario(7)), (2, Some(1)));
        let nominal = FlightPlan::new(None);
        assert_eq!(nominal.flights_of(2).collect::<Vec<_>>(), [2]);
        assert_eq!((nominal.evaluation(2), nominal.scenario(2)), (2, None));
    }

    #[test]
    fn an_evaluation_is_reduced_in_scenario_order_once_all_its_scenarios_are_in() {
        let r = robust(3);
        let outcomes = [
            Outcome::feasible(0.1, 30.0),
            Outcome::infeasible(0.4, "CoM error"),
            Outcome::feasible(0.2, 10.0),
        ];
        let mut reduction = Reduction::new(Some(&r));
        // Arriving as 2, 0, (0 again), 1, with evaluation 5's scenario in between.
        assert!(
            reduction
                .take(flight(4, 2, outcomes[2].clone(), 1.0))
                .is_none()
        );
        assert!(
            reduction
                .take(flight(4, 0, outcomes[0].clone(), 2.0))
                .is_none()
        );
        assert!(
            reduction
                .take(flight(4, 0, outcomes[2].clone(), 9.0))
                .is_none()
        );
        assert!(
            reduction
                .take(flight(5, 0, outcomes[1].clone(), 1.0))
                .is_none()
        );
        let (index, e, wall_s) = reduction
            .take(flight(4, 1, outcomes[1].clone(), 4.0))
            .unwrap();
        assert_eq!((index, wall_s), (4, 7.0));
        let records: Vec<ScenarioRecord> = outcomes
            .iter()
            .enumerate()
            .map(|(i, o)| ScenarioRecord::of(i, &o.clone().into()))
            .collect();
        let (objectives, violation, reason) = reduce(r.statistic, r.max_failure, &records);
        // 1 of 3 failed, tolerated at 0.5: the worst of the two that flew.
        assert_eq!(objectives, Some([0.2, 30.0]));
        assert_eq!(e.outcome.objectives, objectives);
        assert_eq!(
            (e.outcome.violation, e.outcome.failure_reason),
            (violation, reason)
        );
        assert_eq!(e.outcome.scenarios, records);
        assert_eq!(e.timings, None);
    }

    #[test]
    fn a_design_that_does_not_realise_is_the_whole_evaluation_s_failure() {
        let mut reduction = Reduction::new(Some(&robust(2)));
        let failed = FlownFlight {
            index: 3,
            scenario: Some((1, false)),
            evaluated: not_started("design: no trim"),
            wall_s: 0.0,
        };
        let (index, e, _) = reduction.take(failed).unwrap();
        assert_eq!(index, 3);
        assert_eq!(e, not_started("design: no trim"));
        assert!(e.outcome.scenarios.is_empty());
    }
}
