//! Where a flight's MPC ticks went inside the fast QP backend: kernel solves per tick, symbolic
//! set-ups, bound exchanges per input group, multiply-adds and the time of each phase, summed
//! over the flight and split into throttle ticks and the others (`docs/benchmarks.md`, "Where the
//! MPC tick goes", reads them).
//!
//! Filled from the backend's [`SolveProfile`] after every tick, by adding integers into fixed
//! arrays: nothing is allocated in the closed loop. The counts are deterministic (the same bits
//! on every run of a flight); the `time` parts are wall-clock measurements. Neither enters the
//! stored diagnostics of a study ([`crate::TimedDiagnostics`]).

use serde::{Deserialize, Serialize};

use crate::mpc::grid::{JOINT_INPUTS, THROTTLE_INPUTS};
use crate::qp::SolveProfile;

/// Ticks with this many kernel solves or more share the histogram's last bucket.
pub const SOLVES_CAP: usize = 16;

/// The ticks of one flight, split by whether the throttle inputs were re-decided. Empty for a
/// backend that reports no [`SolveProfile`] (clarabel).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TickStats {
    /// Ticks at which the throttle inputs are re-decided (every `calls_per_throttle`-th tick,
    /// `mpc/grid.rs`): the first throttle input is free.
    pub throttle: TickClass,
    /// The other ticks: the first throttle input is pinned at the value in force.
    pub other: TickClass,
}

/// Sums over one class of ticks.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TickClass {
    pub ticks: u64,
    /// `solves_per_tick[k]`: ticks whose QP took k kernel solves (each a full factorisation and
    /// a forward sweep); the last bucket holds the ticks with [`SOLVES_CAP`] or more.
    pub solves_per_tick: [u64; SOLVES_CAP + 1],
    pub kernel_solves: u64,
    /// Kernel solves in the primal active-set fallback.
    pub fallback_solves: u64,
    /// Most kernel solves in one tick.
    pub max_solves: u32,
    /// Symbolic analyses built (misses of the kernel's cache of fixed sets).
    pub symbolic_builds: u64,
    pub ticks_with_symbolic_build: u64,
    /// Ticks whose solution has some input at another bound than the active set the solve
    /// started from (the previous tick's, with this tick's pins).
    pub ticks_with_exchange: u64,
    /// Input components that reached a bound in the tick's solve, per input group.
    pub entered: InputGroups,
    /// Input components that left a bound in the tick's solve, per input group.
    pub left: InputGroups,
    /// The kernel's multiply-adds as its loops run them (4-wide blocks with their padding).
    pub multiply_adds: u64,
    /// The same on the live entries only.
    pub live_multiply_adds: u64,
    pub time: KernelTime,
}

/// Counts per input group of the MPC's QP (`mpc/problem.rs`): the joint increments Δs_j drive
/// stage j (the last one the tail), the throttle input v_0 the fine part, v_t large step t.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct InputGroups {
    pub joint: [u64; JOINT_INPUTS],
    pub throttle: [u64; THROTTLE_INPUTS],
}

/// Wall-clock time of one class of ticks (ns).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct KernelTime {
    /// The backend's whole solve, as it timed it (`QpStats::solve_time_s`).
    pub solve_ns: u64,
    /// Factorisations: the maps' values and the backward elimination.
    pub factor_ns: u64,
    /// Forward sweeps.
    pub sweep_ns: u64,
    /// Symbolic analyses.
    pub symbolic_ns: u64,
    /// The passes over the problem's values around each kernel solve.
    pub values_ns: u64,
}

impl InputGroups {
    /// Adds the per-group counts of the MPC's layout (joint groups first, then throttle).
    fn add(&mut self, per_group: &[u32]) {
        for (g, &c) in per_group.iter().enumerate() {
            let slot = if g < JOINT_INPUTS {
                self.joint.get_mut(g)
            } else {
                self.throttle.get_mut(g - JOINT_INPUTS)
            };
            if let Some(slot) = slot {
                *slot += u64::from(c);
            }
        }
    }

    /// Joint and throttle totals.
    pub fn totals(&self) -> (u64, u64) {
        (self.joint.iter().sum(), self.throttle.iter().sum())
    }
}

impl TickStats {
    /// Adds one tick's solve.
    pub fn record(&mut self, throttle_tick: bool, solve_time_s: f64, p: &SolveProfile) {
        let c = if throttle_tick {
            &mut self.throttle
        } else {
            &mut self.other
        };
        c.ticks += 1;
        c.solves_per_tick[(p.kernel_solves as usize).min(SOLVES_CAP)] += 1;
        c.kernel_solves += u64::from(p.kernel_solves);
        c.fallback_solves += u64::from(p.fallback_solves);
        c.max_solves = c.max_solves.max(p.kernel_solves);
        c.symbolic_builds += u64::from(p.symbolic_builds);
        c.ticks_with_symbolic_build += u64::from(p.symbolic_builds > 0);
        let exchanged = p.entered.iter().chain(&p.left).any(|&n| n > 0);
        c.ticks_with_exchange += u64::from(exchanged);
        c.entered.add(&p.entered);
        c.left.add(&p.left);
        c.multiply_adds += p.multiply_adds;
        c.live_multiply_adds += p.live_multiply_adds;
        let t = &mut c.time;
        t.solve_ns += (solve_time_s * 1e9).round() as u64;
        t.factor_ns += p.factor_ns;
        t.sweep_ns += p.sweep_ns;
        t.symbolic_ns += p.symbolic_ns;
        t.values_ns += p.values_ns;
    }

    /// Both classes summed.
    pub fn all(&self) -> TickClass {
        let (a, b) = (&self.throttle, &self.other);
        let sum = |x: &InputGroups, y: &InputGroups| InputGroups {
            joint: std::array::from_fn(|g| x.joint[g] + y.joint[g]),
            throttle: std::array::from_fn(|g| x.throttle[g] + y.throttle[g]),
        };
        TickClass {
            ticks: a.ticks + b.ticks,
            solves_per_tick: std::array::from_fn(|k| a.solves_per_tick[k] + b.solves_per_tick[k]),
            kernel_solves: a.kernel_solves + b.kernel_solves,
            fallback_solves: a.fallback_solves + b.fallback_solves,
            max_solves: a.max_solves.max(b.max_solves),
            symbolic_builds: a.symbolic_builds + b.symbolic_builds,
            ticks_with_symbolic_build: a.ticks_with_symbolic_build + b.ticks_with_symbolic_build,
            ticks_with_exchange: a.ticks_with_exchange + b.ticks_with_exchange,
            entered: sum(&a.entered, &b.entered),
            left: sum(&a.left, &b.left),
            multiply_adds: a.multiply_adds + b.multiply_adds,
            live_multiply_adds: a.live_multiply_adds + b.live_multiply_adds,
            time: KernelTime {
                solve_ns: a.time.solve_ns + b.time.solve_ns,
                factor_ns: a.time.factor_ns + b.time.factor_ns,
                sweep_ns: a.time.sweep_ns + b.time.sweep_ns,
                symbolic_ns: a.time.symbolic_ns + b.time.symbolic_ns,
                values_ns: a.time.values_ns + b.time.values_ns,
            },
        }
    }
}

impl TickClass {
    /// Kernel solves per tick.
    pub fn mean_solves(&self) -> f64 {
        ratio(self.kernel_solves as f64, self.ticks as f64)
    }

    /// ns per factorisation (every kernel solve factorises afresh: there are no re-solves).
    pub fn factor_ns_per_solve(&self) -> f64 {
        ratio(self.time.factor_ns as f64, self.kernel_solves as f64)
    }

    /// ns per forward sweep.
    pub fn sweep_ns_per_solve(&self) -> f64 {
        ratio(self.time.sweep_ns as f64, self.kernel_solves as f64)
    }

    /// ns per symbolic analysis.
    pub fn ns_per_symbolic_build(&self) -> f64 {
        ratio(self.time.symbolic_ns as f64, self.symbolic_builds as f64)
    }

    /// Multiply-adds per kernel solve, as run.
    pub fn multiply_adds_per_solve(&self) -> f64 {
        ratio(self.multiply_adds as f64, self.kernel_solves as f64)
    }

    /// Multiply-adds (as run) per ns of factorisation and sweep.
    pub fn multiply_adds_per_ns(&self) -> f64 {
        ratio(
            self.multiply_adds as f64,
            (self.time.factor_ns + self.time.sweep_ns) as f64,
        )
    }
}

/// a / b, NaN when b is 0.
fn ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 { a / b } else { f64::NAN }
}
