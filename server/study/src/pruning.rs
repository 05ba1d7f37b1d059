//! Exact pruning of offspring flights that cannot survive NSGA-II's (μ + λ) selection
//! (`docs/optimization.md`, "Exact pruning", has the argument).
//!
//! Both objectives only grow during a flight, so its running lower bound
//! ([`jc_flight::ObjectiveAccumulator::lower_bound`]) bounds its final objectives.
//! Once that bound is strictly dominated by at least μ (the population size) individuals of the
//! selection pool whose objectives are known, the flight can neither survive nor change any
//! survivor's rank or crowding distance: it is stopped and stored as *pruned*.
//!
//! The dominators are the generation's parents only. They are known before the generation's
//! first flight starts, and they are the same whatever the thread count, the order in which
//! offspring finish, or where a study was stopped and resumed, so whether (and where) an
//! offspring is pruned is a function of the study alone. Counting offspring that finished
//! earlier would prune more, but the stored rows (pruned or flown, and at which instant) would
//! then depend on the completion order.

use serde::{Deserialize, Serialize};

/// The decision rule of one generation: the parents' objectives and how many of them must
/// dominate a bound. Built once per generation; [`PruneRule::cannot_survive`] is
/// allocation-free, as the closed loop needs.
#[derive(Debug, Clone, PartialEq)]
pub struct PruneRule {
    /// (MSE_total m², E J) of the feasible parents.
    dominators: Vec<[f64; 2]>,
    /// μ: an offspring dominated by this many pool members cannot survive.
    needed: usize,
}

impl PruneRule {
    /// The rule for the offspring of `parents` (each parent's objectives, `None` when it is
    /// infeasible) under a population size of `population`; `None` when fewer than
    /// `population` parents are feasible, since then no bound can be dominated often enough.
    pub fn from_parents(parents: &[Option<[f64; 2]>], population: usize) -> Option<Self> {
        let dominators: Vec<[f64; 2]> = parents.iter().flatten().copied().collect();
        (population > 0 && dominators.len() >= population).then_some(Self {
            dominators,
            needed: population,
        })
    }

    /// Whether a flight whose objectives can only end at or above `bound` (MSE_total m², E J)
    /// is certain not to survive: at least μ parents are ≤ it in both objectives and < in one.
    pub fn cannot_survive(&self, bound: [f64; 2]) -> bool {
        if !(bound[0] >= 0.0 && bound[1] >= 0.0) {
            // A NaN bound proves nothing.
            return false;
        }
        let mut count = 0;
        for d in &self.dominators {
            if d[0] <= bound[0] && d[1] <= bound[1] && (d[0] < bound[0] || d[1] < bound[1]) {
                count += 1;
                if count >= self.needed {
                    return true;
                }
            }
        }
        false
    }
}

/// What is stored for a pruned evaluation instead of objectives: the lower bounds when it was
/// stopped and how much of the track it had flown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PrunedBound {
    /// MSE_total could only have ended at or above this (m²).
    pub mse_total_m2: f64,
    /// E could only have ended at or above this (J).
    pub energy_j: f64,
    /// Simulated time flown before the stop (s).
    pub flown_s: f64,
}

impl PrunedBound {
    /// Checks the values are usable; `Err` names the problem.
    pub fn check(&self) -> Result<(), String> {
        for (name, v) in [
            ("MSE_total bound", self.mse_total_m2),
            ("energy bound", self.energy_j),
            ("flown time", self.flown_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!(
                    "pruned evaluation: {name} {v} must be finite and >= 0"
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn needs_every_one_of_mu_dominators() {
        let parents = [Some([1.0, 10.0]), Some([2.0, 5.0]), Some([3.0, 1.0])];
        let rule = PruneRule::from_parents(&parents, 3).unwrap();
        // Dominated by all three (≥ the componentwise worst, strictly in one objective).
        assert!(rule.cannot_survive([3.0, 10.5]));
        assert!(rule.cannot_survive([3.5, 10.0]));
        // At the componentwise worst, (3, 10): each parent is < in one objective.
        assert!(rule.cannot_survive([3.0, 10.0]));
        // Only two dominate it.
        assert!(!rule.cannot_survive([2.5, 10.0]));
        assert!(!rule.cannot_survive([100.0, 0.5]));
        assert!(!rule.cannot_survive([f64::NAN, 100.0]));
        // A bound equal to a parent is not dominated by that parent.
        let rule = PruneRule::from_parents(&[Some([1.0, 1.0]), Some([1.0, 1.0])], 2).unwrap();
        assert!(!rule.cannot_survive([1.0, 1.0]));
        assert!(rule.cannot_survive([1.0, 1.0 + 1e-12]));
    }

    #[test]
    fn no_rule_without_mu_feasible_parents() {
        let parents = [Some([1.0, 1.0]), None, Some([2.0, 2.0]), Some([0.5, 3.0])];
        assert_eq!(PruneRule::from_parents(&parents, 4), None);
        assert!(PruneRule::from_parents(&parents, 3).is_some());
        assert_eq!(PruneRule::from_parents(&[], 0), None);
    }

    #[test]
    fn only_the_local_executor_prunes() {
        use crate::executor::{ExecutorSettings, SlurmSettings};
        let local = ExecutorSettings::Local;
        assert_eq!(local.pruning(None).unwrap(), true);
        assert_eq!(local.pruning(Some(false)).unwrap(), false);
        let slurm = ExecutorSettings::Slurm(SlurmSettings::default());
        assert_eq!(slurm.pruning(None).unwrap(), false);
        assert_eq!(slurm.pruning(Some(false)).unwrap(), false);
        let e = slurm.pruning(Some(true)).unwrap_err().to_string();
        assert!(e.contains("pruning") && e.contains("Slurm"), "{e}");
    }

    #[test]
    fn bounds_are_checked() {
        let ok = PrunedBound {
            mse_total_m2: 0.01,
            energy_j: 2000.0,
            flown_s: 12.3,
        };
        assert_eq!(ok.check(), Ok(()));
        let bad = PrunedBound {
            energy_j: f64::INFINITY,
            ..ok
        };
        assert!(bad.check().unwrap_err().contains("energy bound"));
    }
}
