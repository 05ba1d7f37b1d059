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

use crate::robust::Statistic;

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

/// The running lower bound of a robust evaluation's statistic (`docs/optimization.md`, "Exact
/// pruning of robust evaluations"), for its scenarios flown one after another in index order.
///
/// Every statistic is non-decreasing in each value and every value is ≥ 0, so the statistic of
/// the scenarios done (their final values), the running bound of the one in flight and 0 for
/// the rest bounds the final statistic from below — when the set of scenarios it is taken over
/// cannot shrink, i.e. once one more failure would make the evaluation infeasible. While
/// failures are still tolerated only `worst` (the largest value done) and `mean` (the sum of
/// the values done over the scenarios that can still count) have a bound; CVaR has none.
#[derive(Debug, Clone)]
pub struct RobustBound {
    statistic: Statistic,
    max_failure: f64,
    count: usize,
    /// The final objectives of the scenarios done, in index order; `None` for a failure.
    done: Vec<Option<[f64; 2]>>,
    /// One objective's values, so that [`Self::bound`] allocates nothing.
    scratch: Vec<f64>,
}

impl RobustBound {
    /// The bound of an evaluation of `count` scenarios reduced by `statistic` with the failure
    /// tolerance `max_failure` ([`crate::robust::reduce`]), before any scenario has flown.
    pub fn new(statistic: Statistic, max_failure: f64, count: usize) -> Self {
        Self {
            statistic,
            max_failure,
            count,
            done: Vec::with_capacity(count),
            scratch: Vec::with_capacity(count),
        }
    }

    /// Scenario [`Self::done`] finished: its objectives, `None` when it failed.
    pub fn push(&mut self, objectives: Option<[f64; 2]>) {
        self.done.push(objectives);
    }

    /// How many scenarios are done (the index of the next one).
    pub fn done(&self) -> usize {
        self.done.len()
    }

    fn failed(&self) -> usize {
        self.done.iter().filter(|o| o.is_none()).count()
    }

    /// Whether `failed` failures make the evaluation infeasible: the same test as
    /// [`crate::robust::reduce`] (no scenario flew, or the failed fraction is above the tolerance,
    /// which is never NaN: `RobustSettings::validate`).
    fn infeasible_with(&self, failed: usize) -> bool {
        failed >= self.count || failed as f64 / self.count as f64 > self.max_failure
    }

    /// A lower bound of the (MSE_total m², E J) the evaluation's statistic ends with, given
    /// `running`, the running bound of scenario [`Self::done`] in flight (`None` between
    /// scenarios: 0). `None` when there is none: the evaluation can no longer be feasible, or
    /// failures are still tolerated and the statistic is CVaR.
    pub fn bound(&mut self, running: Option<[f64; 2]>) -> Option<[f64; 2]> {
        let failed = self.failed();
        if self.infeasible_with(failed) {
            return None;
        }
        let fixed = self.infeasible_with(failed + 1);
        let mut out = [0.0; 2];
        for (k, out) in out.iter_mut().enumerate() {
            let flown = self.done.iter().flatten().map(|o| o[k]);
            *out = if fixed {
                // Every scenario not done counts: the statistic of all of them, scenario
                // order, with the running bound and zeros for those not done.
                self.scratch.clear();
                self.scratch.extend(flown);
                if self.done.len() < self.count {
                    self.scratch.push(running.map_or(0.0, |r| r[k]));
                }
                self.scratch.resize(self.count - failed, 0.0);
                self.statistic.of_in_place(&mut self.scratch)
            } else {
                match self.statistic {
                    // The largest value done is in the final set whatever fails later.
                    Statistic::Worst => flown.fold(0.0, f64::max),
                    // The final sum has the values done at their places and others ≥ 0 among
                    // them; it divides by at most the scenarios that have not failed.
                    Statistic::Mean => flown.sum::<f64>() / (self.count - failed) as f64,
                    Statistic::Cvar(_) => return None,
                }
            };
        }
        Some(out)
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

    use crate::robust::{ScenarioRecord, reduce};

    /// A deterministic stream of numbers in [0, 1) (a 64-bit LCG's top bits).
    struct Lcg(u64);

    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    fn record(i: usize, o: Option<[f64; 2]>) -> ScenarioRecord {
        ScenarioRecord {
            scenario: i,
            feasible: o.is_some(),
            objectives: o,
            violation: if o.is_some() { 0.0 } else { 0.5 },
            failure_reason: o.is_none().then(|| "failed".into()),
        }
    }

    /// Flies made-up evaluations scenario by scenario, each scenario's running bound growing
    /// from 0 to its final values in ten steps, and checks every bound given along the way is
    /// ≤ the statistic the evaluation ends with (bit for bit, no tolerance) when it ends
    /// feasible. Returns how many bounds were checked and how many of them were positive.
    fn check_bounds(statistic: Statistic, max_failure: f64, failure_rate: f64) -> (usize, usize) {
        let mut rng = Lcg(7);
        let (mut checked, mut positive) = (0, 0);
        for _ in 0..400 {
            let n = 1 + (rng.next() * 6.0) as usize;
            // Values of very different sizes, so that rounding is exercised.
            let finals: Vec<Option<[f64; 2]>> = (0..n)
                .map(|_| {
                    (rng.next() >= failure_rate)
                        .then(|| [rng.next() * 1e-2, 1e3 * rng.next() + 1e-7 * rng.next()])
                })
                .collect();
            let records: Vec<ScenarioRecord> = finals
                .iter()
                .enumerate()
                .map(|(i, o)| record(i, *o))
                .collect();
            let (objectives, _, _) = reduce(statistic, max_failure, &records);
            let mut bound = RobustBound::new(statistic, max_failure, n);
            let mut bounds = Vec::new();
            for f in &finals {
                bounds.extend(bound.bound(None));
                // A scenario that fails had running bounds too, up to its failure.
                let end = f.unwrap_or([rng.next() * 1e-2, rng.next() * 1e3]);
                let steps = if f.is_some() {
                    10
                } else {
                    1 + (rng.next() * 9.0) as usize
                };
                for k in 1..=steps {
                    let s = k as f64 / 10.0;
                    bounds.extend(bound.bound(Some([end[0] * s, end[1] * s])));
                }
                bound.push(*f);
            }
            bounds.extend(bound.bound(None));
            if let Some(o) = objectives {
                for b in &bounds {
                    assert!(
                        b[0] <= o[0] && b[1] <= o[1],
                        "{statistic} P {max_failure}: bound {b:?} above {o:?} of {finals:?}"
                    );
                    checked += 1;
                    positive += usize::from(b[0] > 0.0);
                }
                // With every scenario done and none tolerated to fail, the bound is the
                // statistic itself.
                if finals.iter().all(Option::is_some) && max_failure == 0.0 {
                    assert_eq!(bounds.last(), Some(&o));
                }
            }
        }
        (checked, positive)
    }

    #[test]
    fn robust_bounds_stay_below_the_final_statistic() {
        for statistic in [
            Statistic::Mean,
            Statistic::Worst,
            Statistic::Cvar(0.5),
            Statistic::Cvar(0.2),
        ] {
            for (max_failure, failure_rate) in [(0.0, 0.0), (0.0, 0.1), (0.3, 0.2), (0.6, 0.3)] {
                let (checked, positive) = check_bounds(statistic, max_failure, failure_rate);
                // The test proves something: many positive bounds were compared.
                assert!(
                    checked > 1000 && positive > 300,
                    "{statistic} P {max_failure}: {checked} checked, {positive} positive"
                );
            }
        }
    }

    #[test]
    fn robust_bounds_of_each_statistic() {
        let full = |statistic| {
            let mut b = RobustBound::new(statistic, 0.0, 3);
            b.push(Some([1.0, 10.0]));
            b.push(Some([4.0, 2.0]));
            b
        };
        // No failure tolerated: scenarios 0 and 1 done, 2 in flight at (0.5, 3), or 0.
        let mut mean = full(Statistic::Mean);
        assert_eq!(mean.bound(Some([0.5, 3.0])), Some([5.5 / 3.0, 15.0 / 3.0]));
        assert_eq!(mean.bound(None), Some([5.0 / 3.0, 12.0 / 3.0]));
        let mut worst = full(Statistic::Worst);
        assert_eq!(worst.bound(Some([0.5, 30.0])), Some([4.0, 30.0]));
        // ⌈0.5 · 3⌉ = 2 largest.
        let mut cvar = full(Statistic::Cvar(0.5));
        assert_eq!(cvar.bound(Some([0.5, 3.0])), Some([2.5, 6.5]));
        assert_eq!(cvar.done(), 2);
        // A failure at P = 0 makes the evaluation infeasible: no bound.
        let mut failed = full(Statistic::Mean);
        failed.push(None);
        assert_eq!(failed.bound(None), None);

        // One failure of 4 tolerated (P = 0.25); scenario 0 flew (1, 10), 1 is in flight.
        let tolerant = |statistic| {
            let mut b = RobustBound::new(statistic, 0.25, 4);
            b.push(Some([1.0, 10.0]));
            b
        };
        // Worst: scenario 1 may still fail and drop out, so its running bound does not count.
        assert_eq!(
            tolerant(Statistic::Worst).bound(Some([8.0, 80.0])),
            Some([1.0, 10.0])
        );
        // Mean: the sum done over the 4 scenarios that may still count.
        assert_eq!(
            tolerant(Statistic::Mean).bound(Some([8.0, 80.0])),
            Some([0.25, 2.5])
        );
        // CVaR: ⌈α·n⌉ changes with n, no bound.
        assert_eq!(
            tolerant(Statistic::Cvar(0.5)).bound(Some([8.0, 80.0])),
            None
        );
        // After one failure none more is tolerated: the 3 that can count, bounded as above.
        for (statistic, want) in [
            (Statistic::Mean, [9.0 / 3.0, 90.0 / 3.0]),
            (Statistic::Worst, [8.0, 80.0]),
            (Statistic::Cvar(0.5), [4.5, 45.0]),
        ] {
            let mut b = tolerant(statistic);
            b.push(None);
            assert_eq!(b.bound(Some([8.0, 80.0])), Some(want), "{statistic}");
        }
    }

    #[test]
    fn in_place_statistics_are_the_statistics() {
        let values = [3.0, 0.1, 7.25, 7.25, 1e-9, 2.0 / 3.0];
        for statistic in [
            Statistic::Mean,
            Statistic::Worst,
            Statistic::Cvar(0.2),
            Statistic::Cvar(0.5),
            Statistic::Cvar(1.0),
        ] {
            let mut scratch = values;
            assert_eq!(
                statistic.of_in_place(&mut scratch).to_bits(),
                statistic.of(&values).to_bits(),
                "{statistic}"
            );
        }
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
