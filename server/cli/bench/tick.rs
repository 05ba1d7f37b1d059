//! Where the MPC tick goes, for `bench flight`: the median fast flight's [`TickStats`] — kernel
//! solves per tick, symbolic set-ups, bound exchanges, ns per factorisation and sweep, and
//! multiply-adds per ns — for throttle ticks, the others, and all ticks.

use jc_flight::flight::SOLVES_CAP;
use jc_flight::{TickClass, TickStats};
use serde::Serialize;

/// One class of ticks: its sums (`jc_flight::TickClass`) and the figures derived from them.
#[derive(Serialize)]
pub struct TickClassFigures {
    #[serde(flatten)]
    pub sums: TickClass,
    pub mean_solves: f64,
    /// The backend's solve per tick (µs).
    pub solve_us_per_tick: f64,
    pub factor_ns_per_solve: f64,
    pub sweep_ns_per_solve: f64,
    pub values_ns_per_solve: f64,
    pub ns_per_symbolic_build: f64,
    pub multiply_adds_per_solve: f64,
    pub live_multiply_adds_per_solve: f64,
    pub multiply_adds_per_ns: f64,
    /// The same per ns of CPU time, if the flight's thread ran all along at its whole flight's
    /// CPU share.
    pub multiply_adds_per_cpu_ns: f64,
    /// Share of the backend's solve time spent in factorisations and sweeps.
    pub kernel_share: f64,
}

/// The `tick` key of `bench flight --json`.
#[derive(Serialize)]
pub struct TickFigures {
    /// The flight's CPU time over its wall time: the times below are wall times, so on a loaded
    /// machine they include the time the thread waited for a core.
    pub cpu_share: f64,
    pub throttle: TickClassFigures,
    pub other: TickClassFigures,
    pub all: TickClassFigures,
}

fn per(a: u64, b: u64) -> f64 {
    if b > 0 { a as f64 / b as f64 } else { f64::NAN }
}

fn class(c: TickClass, cpu_share: f64) -> TickClassFigures {
    let t = c.time;
    TickClassFigures {
        mean_solves: c.mean_solves(),
        solve_us_per_tick: per(t.solve_ns, c.ticks) * 1e-3,
        factor_ns_per_solve: c.factor_ns_per_solve(),
        sweep_ns_per_solve: c.sweep_ns_per_solve(),
        values_ns_per_solve: per(t.values_ns, c.kernel_solves),
        ns_per_symbolic_build: c.ns_per_symbolic_build(),
        multiply_adds_per_solve: c.multiply_adds_per_solve(),
        live_multiply_adds_per_solve: per(c.live_multiply_adds, c.kernel_solves),
        multiply_adds_per_ns: c.multiply_adds_per_ns(),
        multiply_adds_per_cpu_ns: c.multiply_adds_per_ns() / cpu_share,
        kernel_share: per(t.factor_ns + t.sweep_ns, t.solve_ns),
        sums: c,
    }
}

impl TickFigures {
    /// The figures of `s`, of a flight that had `cpu_share` of a core.
    pub fn new(s: &TickStats, cpu_share: f64) -> Self {
        Self {
            cpu_share,
            throttle: class(s.throttle.clone(), cpu_share),
            other: class(s.other.clone(), cpu_share),
            all: class(s.all(), cpu_share),
        }
    }
}

/// Histogram buckets printed: (label, first, last) kernel solves.
const BUCKETS: [(&str, usize, usize); 8] = [
    ("0", 0, 0),
    ("1", 1, 1),
    ("2", 2, 2),
    ("3", 3, 3),
    ("4", 4, 4),
    ("5–8", 5, 8),
    ("9–15", 9, SOLVES_CAP - 1),
    ("16+", SOLVES_CAP, SOLVES_CAP),
];

pub fn print(f: &TickFigures) {
    println!(
        "where the MPC tick goes (median fast flight; every kernel solve factorises all 17 stages afresh):"
    );
    print!("  {:<9} {:>6} {:>7}", "ticks", "count", "solves");
    for (label, _, _) in BUCKETS {
        print!(" {label:>6}");
    }
    println!(" {:>4} {:>8}", "max", "fallback");
    for (name, c) in [
        ("throttle", &f.throttle),
        ("other", &f.other),
        ("all", &f.all),
    ] {
        let s = &c.sums;
        print!("  {name:<9} {:>6} {:>7.2}", s.ticks, c.mean_solves);
        for (_, a, b) in BUCKETS {
            print!(" {:>6}", s.solves_per_tick[a..=b].iter().sum::<u64>());
        }
        println!(" {:>4} {:>8}", s.max_solves, s.fallback_solves);
    }
    for (name, c) in [
        ("throttle", &f.throttle),
        ("other", &f.other),
        ("all", &f.all),
    ] {
        let s = &c.sums;
        let (ej, et) = s.entered.totals();
        let (lj, lt) = s.left.totals();
        println!(
            "  {name:<9} symbolic builds {} (in {} ticks, {:.1} µs each); ticks with a bound exchange {}; entered joint {ej} / throttle {et}, left joint {lj} / throttle {lt}",
            s.symbolic_builds,
            s.ticks_with_symbolic_build,
            c.ns_per_symbolic_build * 1e-3,
            s.ticks_with_exchange,
        );
    }
    for (name, c) in [
        ("throttle", &f.throttle),
        ("other", &f.other),
        ("all", &f.all),
    ] {
        println!(
            "  {name:<9} QP solve {:.1} µs/tick; per kernel solve: factorisation {:.2} µs, sweep {:.2} µs, value passes {:.2} µs; {:.0} multiply-adds ({:.0} live), {:.2} per ns ({:.2} per CPU ns); kernel {:.0} % of the solve",
            c.solve_us_per_tick,
            c.factor_ns_per_solve * 1e-3,
            c.sweep_ns_per_solve * 1e-3,
            c.values_ns_per_solve * 1e-3,
            c.multiply_adds_per_solve,
            c.live_multiply_adds_per_solve,
            c.multiply_adds_per_ns,
            c.multiply_adds_per_cpu_ns,
            100.0 * c.kernel_share,
        );
    }
    println!(
        "  (wall times; the flight's thread ran {:.0} % of its wall time, so \"per CPU ns\" divides by that share)",
        100.0 * f.cpu_share
    );
}
