//! `jetcodesign bench flight`: the flight evaluation benchmark — the nominal design flown with
//! both QP backends in the same run (wall time, real-time factor, per-component split, answers and
//! their differences), side by side with our physics alone and MuJoCo's bare physics on the same
//! design (`side_by_side`), and the 100 cluster representatives × default weights on all cores.

mod side_by_side;
mod tick;

use std::time::Instant;

use anyhow::bail;
use clap::{Args, Subcommand};
use jc_design::{ClusterSettings, DoeSettings, cluster};
use jc_flight::{
    BUILTIN_TRACKS, FlightResult, FlightSettings, QpBackend, Track, WeightMultipliers, fly_with,
};
use jc_model::DesignParams;
use jc_study::protocol::{EvaluationSettings, PreparedEvaluation, evaluate_batch};
use serde::Serialize;

use crate::robot::RobotArgs;

/// Benchmarks.
#[derive(Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    command: BenchCommand,
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Flight evaluation speed: nominal with both QP backends, then a batch of representatives.
    Flight(FlightBenchArgs),
    /// A real study (paper-100 on gates) for a few generations: evaluations/s, pruning, cost
    /// by outcome, and the projected wall time of the full preset.
    Study(crate::bench_study::StudyBenchArgs),
}

#[derive(Args)]
struct FlightBenchArgs {
    #[command(flatten)]
    robot: RobotArgs,
    /// `gates`, `short`, or a track file.
    #[arg(long, default_value = "gates")]
    track: String,
    /// Flights of the nominal design with the fast backend (the fastest and the median are shown).
    #[arg(long, default_value_t = 3)]
    reps: usize,
    /// Skip the clarabel reference flight.
    #[arg(long)]
    no_clarabel: bool,
    /// Skip the batch of cluster representatives.
    #[arg(long)]
    no_batch: bool,
    /// Skip the side-by-side runs of our physics alone and of MuJoCo (one of each per flight).
    #[arg(long)]
    no_mujoco: bool,
    /// Designs sampled for the batch.
    #[arg(long, default_value_t = 5000)]
    count: usize,
    /// Clusters (= representatives flown) of the batch.
    #[arg(long, default_value_t = 100)]
    k: usize,
    /// Seed of the sampling and the clustering.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Threads of the batch (default: one per core).
    #[arg(long)]
    threads: Option<usize>,
    /// Print the figures as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct FlightFigures {
    backend: String,
    wall_s: f64,
    /// CPU time of the flight's thread (fast flights only).
    cpu_s: Option<f64>,
    realtime_factor: f64,
    flown_s: f64,
    physics_s: f64,
    linearisation_s: f64,
    qp_s: f64,
    mean_solve_us: f64,
    feasible: bool,
    failure_reason: Option<String>,
    mse_total_m2: Option<f64>,
    energy_j: Option<f64>,
}

#[derive(Serialize)]
struct BatchFigures {
    designs: usize,
    representatives: usize,
    threads: usize,
    wall_s: f64,
    mean_flight_wall_s: f64,
    feasible: usize,
    could_not_start: usize,
}

#[derive(Serialize)]
struct Report {
    track: String,
    track_duration_s: f64,
    fast: Vec<FlightFigures>,
    clarabel: Option<FlightFigures>,
    speedup: Option<f64>,
    mse_total_rel_diff: Option<f64>,
    energy_rel_diff: Option<f64>,
    side_by_side: Option<side_by_side::SideBySideFigures>,
    /// Where the median fast flight's MPC ticks went inside the QP backend.
    tick: tick::TickFigures,
    batch: Option<BatchFigures>,
}

/// Runs a `bench` subcommand.
pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    match args.command {
        BenchCommand::Flight(a) => flight(&a),
        BenchCommand::Study(a) => crate::bench_study::run(&a),
    }
}

fn figures(backend: QpBackend, r: &FlightResult) -> FlightFigures {
    let (d, t) = (&r.diagnostics, &r.timings);
    FlightFigures {
        backend: backend.to_string(),
        wall_s: t.wall_s,
        cpu_s: None,
        realtime_factor: t.realtime_factor,
        flown_s: d.flown_s,
        physics_s: t.physics_s,
        linearisation_s: t.linearisation_s,
        qp_s: t.qp_s,
        mean_solve_us: t.mean_solve_s * 1e6,
        feasible: d.feasible,
        failure_reason: d.failure_reason.clone(),
        mse_total_m2: r.objectives.map(|o| o.mse_total_m2),
        energy_j: r.objectives.map(|o| o.energy_j),
    }
}

fn print_flight(f: &FlightFigures) {
    let opt = |v: Option<f64>, p: usize| v.map_or("-".into(), |v| format!("{v:.p$}"));
    println!(
        "{:<9} {:>8.2} {:>7.1} {:>8.2} {:>8.2} {:>8.2} {:>9.1} {:>13} {:>12}  {}",
        f.backend,
        f.wall_s,
        f.realtime_factor,
        f.physics_s,
        f.linearisation_s,
        f.qp_s,
        f.mean_solve_us,
        opt(f.mse_total_m2, 9),
        opt(f.energy_j, 4),
        match &f.failure_reason {
            None => format!("feasible, {:.1} s flown", f.flown_s),
            Some(r) => format!("infeasible ({r}), {:.2} s flown", f.flown_s),
        }
    );
}

fn flight(a: &FlightBenchArgs) -> anyhow::Result<()> {
    if a.reps == 0 {
        bail!("--reps must be at least 1");
    }
    let track = if BUILTIN_TRACKS.contains(&a.track.as_str()) {
        Track::builtin(&a.track)?
    } else {
        Track::load(&a.track)?
    };
    let bench = a.robot.workbench()?;
    let robot = bench.realise(&DesignParams::nominal())?;
    let settings = FlightSettings {
        track: track.clone(),
        weights: WeightMultipliers::default(),
        mpc_period_s: 0.005,
        log_rate_hz: None,
        push: None,
        duration_s: None,
        options: Default::default(),
        perturbation: Default::default(),
    };
    if !a.json {
        println!(
            "nominal design on {} ({:.1} s), MPC at 200 Hz, one thread",
            track.name(),
            track.end_time_s()
        );
        println!(
            "{:<9} {:>8} {:>7} {:>8} {:>8} {:>8} {:>9} {:>13} {:>12}",
            "backend", "wall s", "RT", "physics", "lin.", "QP", "solve µs", "MSE_total m²", "E J"
        );
    }
    let duration_s = track.end_time_s();
    let mujoco = if a.no_mujoco {
        None
    } else {
        Some(side_by_side::MujocoSide::prepare(&robot)?)
    };
    let (mut physics_runs, mut mujoco_runs, mut flight_cpus) = (Vec::new(), Vec::new(), Vec::new());
    let mut fast = Vec::new();
    for _ in 0..a.reps {
        let (t, r) = side_by_side::timed(|| fly_with(&robot, &settings, QpBackend::Fast));
        let r = r?;
        flight_cpus.push(t.cpu_s);
        let mut f = figures(QpBackend::Fast, &r);
        f.cpu_s = Some(t.cpu_s);
        if !a.json {
            print_flight(&f);
        }
        fast.push((f, r));
        // The yardsticks right after each flight, so that all three see the same machine load.
        if let Some(side) = &mujoco {
            let (t, ours) = side_by_side::our_physics(&robot, duration_s)?;
            physics_runs.push(t);
            if let side_by_side::MujocoSide::Ready(m) = side {
                mujoco_runs.push(m.run(&ours, &robot)?);
            }
        }
    }
    let flight_walls: Vec<f64> = fast.iter().map(|(f, _)| f.wall_s).collect();
    fast.sort_by(|x, y| x.0.wall_s.total_cmp(&y.0.wall_s));
    let clarabel = if a.no_clarabel {
        None
    } else {
        let r = fly_with(&robot, &settings, QpBackend::Clarabel)?;
        let f = figures(QpBackend::Clarabel, &r);
        if !a.json {
            print_flight(&f);
        }
        Some((f, r))
    };
    let best = &fast[0];
    let median = &fast[fast.len() / 2];
    let tick_figures = tick::TickFigures::new(
        &median.1.tick,
        median.0.cpu_s.unwrap_or(f64::NAN) / median.0.wall_s,
    );
    let rel = |x: Option<f64>, y: Option<f64>| match (x, y) {
        (Some(x), Some(y)) if y != 0.0 => Some((x - y).abs() / y.abs()),
        _ => None,
    };
    let (speedup, mse_diff, e_diff) = match &clarabel {
        Some((c, _)) => (
            Some(c.wall_s / median.0.wall_s),
            rel(median.0.mse_total_m2, c.mse_total_m2),
            rel(median.0.energy_j, c.energy_j),
        ),
        None => (None, None, None),
    };
    if !a.json {
        println!(
            "fast: best {:.2} s, median {:.2} s of {} flights",
            best.0.wall_s,
            median.0.wall_s,
            fast.len()
        );
        let m = &median.0;
        let ticks = (m.flown_s / settings.mpc_period_s).round().max(1.0);
        let steps = (m.flown_s / jc_flight::PHYSICS_DT_S).round().max(1.0);
        println!(
            "per tick of the median flight: MPC {:.1} µs (of which QP solve {:.1} µs), measurement {:.1} µs, physics {:.2} µs per 1 ms step",
            m.qp_s / ticks * 1e6,
            m.mean_solve_us,
            m.linearisation_s / ticks * 1e6,
            m.physics_s / steps * 1e6
        );
        tick::print(&tick_figures);
        if let (Some(s), Some((c, _))) = (speedup, &clarabel) {
            println!(
                "clarabel / fast (median) wall time: {s:.1}× ({:.2} s / {:.2} s)",
                c.wall_s, median.0.wall_s
            );
            let pct = |v: Option<f64>| v.map_or("-".into(), |v| format!("{:.2e} %", 100.0 * v));
            println!(
                "relative difference fast vs clarabel: MSE_total {}, E {}",
                pct(mse_diff),
                pct(e_diff)
            );
        }
    }

    let side = mujoco.map(|side| {
        let steps = (duration_s / jc_flight::PHYSICS_DT_S).round() as u64;
        let flight_median_s = side_by_side::median(&flight_walls);
        let flight_cpu_median_s = side_by_side::median(&flight_cpus);
        let physics_walls: Vec<f64> = physics_runs.iter().map(|t| t.wall_s).collect();
        let physics_cpus: Vec<f64> = physics_runs.iter().map(|t| t.cpu_s).collect();
        let physics_median_s = side_by_side::median(&physics_walls);
        let physics_cpu_median_s = side_by_side::median(&physics_cpus);
        let physics_step_us = physics_median_s / steps as f64 * 1e6;
        let (version, missing) = match &side {
            side_by_side::MujocoSide::Ready(m) => (m.version().map(str::to_string), None),
            side_by_side::MujocoSide::Missing(why) => (None, Some(why.clone())),
        };
        let mj = (!mujoco_runs.is_empty()).then(|| {
            let walls: Vec<f64> = mujoco_runs.iter().map(|r| r.wall_s).collect();
            let cpus: Vec<f64> = mujoco_runs.iter().map(|r| r.cpu_s).collect();
            let median_s = side_by_side::median(&walls);
            let steps = mujoco_runs[0].steps.max(1);
            let constrained = mujoco_runs.iter().map(|r| r.constrained_chunks).max();
            (
                median_s,
                median_s / steps as f64 * 1e6,
                constrained,
                side_by_side::median(&cpus),
            )
        });
        side_by_side::SideBySideFigures {
            reps: flight_walls.len(),
            duration_s,
            steps,
            flight_median_s,
            flight_cpu_median_s,
            physics_median_s,
            physics_cpu_median_s,
            physics_step_us,
            mujoco_version: version,
            mujoco_median_s: mj.map(|m| m.0),
            mujoco_cpu_median_s: mj.map(|m| m.3),
            mujoco_step_us: mj.map(|m| m.1),
            mujoco_constrained_chunks: mj.and_then(|m| m.2),
            mujoco_missing: missing,
            flight_over_mujoco: mj.map(|m| flight_median_s / m.0),
            flight_over_mujoco_cpu: mj.map(|m| flight_cpu_median_s / m.3),
            physics_step_over_mujoco: mj.map(|m| physics_step_us / m.1),
            // Same step count on both sides, so the per-step ratio is the run-time ratio.
            physics_step_over_mujoco_cpu: mj.map(|m| physics_cpu_median_s / m.3),
        }
    });
    if let (Some(f), false) = (&side, a.json) {
        side_by_side::print(f, track.name());
    }

    let batch = if a.no_batch {
        None
    } else {
        Some(representatives_batch(a, &track)?)
    };
    let fast_figures = fast.into_iter().map(|(f, _)| f).collect();
    if a.json {
        let report = Report {
            track: track.name().to_string(),
            track_duration_s: track.end_time_s(),
            fast: fast_figures,
            clarabel: clarabel.map(|(f, _)| f),
            speedup,
            mse_total_rel_diff: mse_diff,
            energy_rel_diff: e_diff,
            side_by_side: side,
            tick: tick_figures,
            batch,
        };
        println!("{}", serde_json::to_string_pretty(&report)?);
    }
    Ok(())
}

/// The cluster representatives of a seeded DoE (as `designs run`) × default weights on `track`.
fn representatives_batch(a: &FlightBenchArgs, track: &Track) -> anyhow::Result<BatchFigures> {
    let bench = a.robot.workbench()?;
    let (designs, _) = bench.sample(&DoeSettings::new(a.count, a.seed))?;
    let clustering = cluster(&designs, &ClusterSettings::new(a.k, a.seed))?;
    let requests: Vec<PreparedEvaluation> = clustering
        .clusters
        .iter()
        .map(|c| PreparedEvaluation {
            label: Some(format!("cluster {}", c.index)),
            design_id: Some(c.representative_id),
            params: c.representative,
            weights: WeightMultipliers::default(),
            track: track.clone(),
            settings: EvaluationSettings::default(),
            scenario: None,
        })
        .collect();
    let threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let started = Instant::now();
    let results = evaluate_batch(bench.base(), bench.spec(), &requests, Some(threads))?;
    let wall = started.elapsed().as_secs_f64();
    let flights: f64 = results
        .iter()
        .filter_map(|r| r.diagnostics.as_ref().map(|d| d.timings.wall_s))
        .sum();
    let figures = BatchFigures {
        designs: designs.len(),
        representatives: requests.len(),
        threads,
        wall_s: wall,
        mean_flight_wall_s: flights / results.len().max(1) as f64,
        feasible: results
            .iter()
            .filter(|r| {
                r.diagnostics
                    .as_ref()
                    .is_some_and(|d| d.diagnostics.feasible)
            })
            .count(),
        could_not_start: results.iter().filter(|r| r.error.is_some()).count(),
    };
    if !a.json {
        println!(
            "batch: {} representatives of {} designs (seed {}, K = {}) × default weights on {}, {} threads: {:.1} s ({:.2} s per flight on average, {} feasible, {} could not start)",
            figures.representatives,
            figures.designs,
            a.seed,
            a.k,
            track.name(),
            figures.threads,
            figures.wall_s,
            figures.mean_flight_wall_s,
            figures.feasible,
            figures.could_not_start
        );
    }
    Ok(figures)
}
