//! `jetcodesign stress`: one (design, weights) flown nominally and on every scenario of a
//! scenario set's draw, on all cores; prints per objective the nominal value and the
//! statistics over the scenarios, the failures and the worst scenario (`docs/scenarios.md`).
//! The stress of a stored evaluation (`--study ID --evaluation E`) is also written to that
//! study's database, where the dashboard and the hand-off bundle find it.

use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, bail};
use clap::Args;
use jc_flight::{FlightOptions, FlightSettings, Perturbation, QpBackend, fly_with};
use jc_model::Robot;
use jc_store::{Store, StoreOptions};
use jc_study::scenarios::stored::{self, ScenarioView, SetView, StressResult};
use jc_study::scenarios::stress::{
    FlightOutcome, JetResolution, StressStatistics, run_parallel, scenario_options, statistics,
};
use jc_study::scenarios::{DEFAULT_ALPHA, ScenarioError, ScenarioSet, draw};
use serde::Serialize;

use crate::fly::FlightArgs;
use crate::model::{Source, pick};
use crate::study::Db;

/// Which scenarios: a set, how many, which draw (shared by `stress` and `fly --scenario`).
#[derive(Args)]
pub(crate) struct ScenarioArgs {
    /// Scenario set: `lab` (built in) or a set file (TOML).
    #[arg(long, value_name = "SET")]
    pub(crate) scenarios: Option<String>,
    /// Number of scenarios drawn (1 to 1024).
    #[arg(long, value_name = "N", default_value_t = 32)]
    scenario_count: usize,
    /// Seed of the draw (the Latin hypercube and every scenario's noise and gust streams).
    #[arg(long, value_name = "S", default_value_t = 1)]
    scenario_seed: u64,
}

/// A set and its draw on one robot.
pub(crate) struct Drawn {
    pub(crate) set: ScenarioSet,
    /// The set's TOML text (stored with a study's stress result).
    pub(crate) text: String,
    pub(crate) hash: String,
    pub(crate) count: usize,
    pub(crate) seed: u64,
    pub(crate) perturbations: Vec<Perturbation>,
}

impl ScenarioArgs {
    /// The set (default `lab`) drawn on `robot`.
    pub(crate) fn draw(&self, robot: &Robot) -> anyhow::Result<Drawn> {
        let name = self.scenarios.as_deref().unwrap_or("lab");
        let (set, text) = ScenarioSet::load_with_text(name)?;
        let perturbations = draw(&set, self.scenario_count, self.scenario_seed, robot)?;
        Ok(Drawn {
            hash: set.hash(),
            set,
            text,
            count: self.scenario_count,
            seed: self.scenario_seed,
            perturbations,
        })
    }
}

/// One scenario of a draw, as `fly --scenario K` reports it.
#[derive(Serialize, Clone)]
pub(crate) struct OneScenario {
    pub(crate) index: usize,
    pub(crate) count: usize,
    pub(crate) scenario_seed: u64,
    pub(crate) set: String,
    pub(crate) set_hash: String,
    /// The plant jet asked for and flown (with a note when they differ).
    pub(crate) jet: Option<JetResolution>,
    pub(crate) perturbation: Perturbation,
}

impl Drawn {
    /// Scenario `k`, or an error naming the draw's size.
    pub(crate) fn one(&self, k: usize) -> anyhow::Result<OneScenario> {
        let Some(p) = self.perturbations.get(k) else {
            let e = ScenarioError::Index {
                index: k,
                count: self.count,
            };
            bail!("--scenario: {e}");
        };
        Ok(OneScenario {
            index: k,
            count: self.count,
            scenario_seed: self.seed,
            set: self.set.name.clone(),
            set_hash: self.hash.clone(),
            jet: None,
            perturbation: p.clone(),
        })
    }
}

#[derive(Args)]
pub struct StressArgs {
    #[command(flatten)]
    source: Source,
    #[command(flatten)]
    flight: FlightArgs,
    /// Stress a stored evaluation of this study (its design, weights, track and flight
    /// options) instead of --design and the flight flags.
    #[arg(long, value_name = "ID", requires = "evaluation", conflicts_with_all = [
        "design", "designs", "weights", "weights_file", "track", "mpc_period_ms", "qp",
        "jet_plant", "mpc_model", "model", "package_root", "variation",
    ])]
    study: Option<i64>,
    /// The evaluation of --study (see `study export`).
    #[arg(long, value_name = "E", requires = "study")]
    evaluation: Option<i64>,
    #[command(flatten)]
    db: Db,
    #[command(flatten)]
    scenarios: ScenarioArgs,
    /// α of the conditional value at risk: the mean of the ⌈α·N⌉ worst outcomes, in (0, 1].
    #[arg(long, default_value_t = DEFAULT_ALPHA)]
    alpha: f64,
    /// Threads flying the scenarios [default: one per core].
    #[arg(long)]
    threads: Option<usize>,
    /// Write the worst scenario's replay log (JSON, 50 Hz, as `fly --log`) to this file.
    #[arg(long, value_name = "FILE")]
    log_worst: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// What one flight took: its thread's CPU time inside the flight and in the whole job.
#[derive(Clone, Copy, Default)]
struct Cost {
    flight_cpu_s: f64,
    job_cpu_s: f64,
}

/// CPU time of the calling thread (s).
fn thread_cpu_s() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    unsafe {
        libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t);
    }
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

#[derive(Serialize)]
struct SetOut {
    name: String,
    given_as: String,
    sha256: String,
    count: usize,
    seed: u64,
}

#[derive(Serialize)]
struct ScenarioOut {
    index: usize,
    #[serde(flatten)]
    outcome: FlightOutcome,
    perturbation: Perturbation,
}

/// How the flights used the machine; measured, so it differs between runs.
#[derive(Serialize)]
struct TimingOut {
    threads: usize,
    flights: usize,
    /// Wall time of all flights (the nominal one and the scenarios), s.
    wall_s: f64,
    /// Σ over the flights of their thread's CPU time inside the flight, s.
    flight_cpu_s: f64,
    /// flight_cpu_s / wall_s: how many cores the flights kept busy.
    speedup: f64,
    /// Mean CPU time per flight outside the flight itself (setting up the scenario, recording
    /// its outcome), s, and as a fraction of the mean flight.
    overhead_per_flight_s: f64,
    overhead_fraction: f64,
}

#[derive(Serialize)]
struct StressOut {
    design: String,
    track: String,
    weights: BTreeMap<String, f64>,
    nominal_options: FlightOptions,
    scenario_options: FlightOptions,
    jet: JetResolution,
    set: SetOut,
    alpha: f64,
    nominal: FlightOutcome,
    statistics: StressStatistics,
    scenarios: Vec<ScenarioOut>,
    timing: TimingOut,
}

/// The flight to stress: from the command line or from a stored evaluation.
struct Subject {
    /// (study, evaluation, design) of a stored evaluation, whose result is stored too.
    stored: Option<(i64, i64, u32)>,
    label: String,
    track: String,
    robot: Robot,
    settings: FlightSettings,
    backend: QpBackend,
}

fn subject(args: &StressArgs) -> anyhow::Result<Subject> {
    match (args.study, args.evaluation) {
        (Some(study), Some(evaluation)) => {
            let store = Store::open_writable(&args.db.path(), false, StoreOptions::default())?;
            let f = jc_study::report::stored_flight(&store, study, evaluation)?;
            Ok(Subject {
                stored: Some((study, evaluation, f.design_id)),
                label: format!(
                    "study {study} evaluation {evaluation} (design {})",
                    f.design_id
                ),
                track: f.track_source,
                robot: f.robot,
                settings: f.settings,
                backend: f.backend,
            })
        }
        _ => {
            let settings = args.flight.settings(true)?;
            let picked = pick(&args.source)?;
            Ok(Subject {
                stored: None,
                robot: picked.realise()?,
                label: picked.label,
                track: args.flight.track.clone(),
                settings,
                backend: args.flight.qp,
            })
        }
    }
}

/// Runs `stress`.
pub fn run(args: StressArgs) -> anyhow::Result<()> {
    jc_study::scenarios::statistics::check_alpha(args.alpha)?;
    if args.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    let subject = subject(&args)?;
    let drawn = args.scenarios.draw(&subject.robot)?;
    let network = args
        .flight
        .jet_nn
        .clone()
        .or_else(|| subject.settings.options.jet_nn.clone());
    let (options, jet) =
        scenario_options(&drawn.set, &subject.settings.options, network.as_deref());
    // The text report prints the note itself; JSON carries it in `jet.note`.
    if let (Some(note), true) = (&jet.note, args.json) {
        eprintln!("note: {note}");
    }
    // Job 0 is the nominal flight, job i + 1 scenario i.
    let settings_of = |job: usize| -> FlightSettings {
        match job {
            0 => subject.settings.clone(),
            i => FlightSettings {
                options: options.clone(),
                perturbation: drawn.perturbations[i - 1].clone(),
                ..subject.settings.clone()
            },
        }
    };
    let jobs = drawn.count + 1;
    let tty = std::io::stderr().is_terminal();
    let progress = |done: usize| {
        if tty {
            let mut err = std::io::stderr().lock();
            let _ = write!(err, "\r\x1b[2Kstress: {done} of {jobs} flights");
            let _ = err.flush();
        }
    };
    let started = Instant::now();
    let flown = run_parallel(jobs, args.threads, &progress, |job| {
        let job_start = thread_cpu_s();
        let settings = settings_of(job);
        let flight_start = thread_cpu_s();
        let result = fly_with(&subject.robot, &settings, subject.backend);
        let flight_cpu_s = thread_cpu_s() - flight_start;
        let outcome = FlightOutcome::of(&result);
        drop(result);
        let cost = Cost {
            flight_cpu_s,
            job_cpu_s: thread_cpu_s() - job_start,
        };
        (outcome, cost)
    })?;
    let wall_s = started.elapsed().as_secs_f64();
    if tty {
        eprintln!();
    }
    let nominal = flown[0].0.clone();
    let outcomes: Vec<FlightOutcome> = flown[1..].iter().map(|(o, _)| o.clone()).collect();
    let stats = statistics(&nominal, &outcomes, args.alpha)?;
    let flight_cpu_s: f64 = flown.iter().map(|(_, c)| c.flight_cpu_s).sum();
    let job_cpu_s: f64 = flown.iter().map(|(_, c)| c.job_cpu_s).sum();
    let overhead_per_flight_s = (job_cpu_s - flight_cpu_s) / jobs as f64;
    let threads = args.threads.unwrap_or_else(rayon::current_num_threads);
    let timing = TimingOut {
        threads,
        flights: jobs,
        wall_s,
        flight_cpu_s,
        speedup: flight_cpu_s / wall_s.max(1e-12),
        overhead_per_flight_s,
        overhead_fraction: overhead_per_flight_s / (flight_cpu_s / jobs as f64).max(1e-12),
    };
    if let Some(path) = &args.log_worst {
        let settings = FlightSettings {
            log_rate_hz: Some(50.0),
            ..settings_of(stats.worst.scenario + 1)
        };
        let result = fly_with(&subject.robot, &settings, subject.backend)?;
        let text = serde_json::to_string(&result.log.unwrap_or_default())?;
        jc_design::io::write_atomic(path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        eprintln!(
            "wrote the replay log of scenario {} to {}",
            stats.worst.scenario,
            path.display()
        );
    }
    // Built before the report takes the outcomes; written after it is printed, so a database
    // that refuses it loses nothing of the output.
    let to_store = subject
        .stored
        .map(|(study, evaluation, design_id)| StressResult {
            study_id: study,
            evaluation_id: evaluation,
            design_id,
            set: SetView {
                name: drawn.set.name.clone(),
                sha256: drawn.hash.clone(),
                count: drawn.count,
                seed: drawn.seed,
            },
            jet: jet.clone(),
            nominal_options: subject.settings.options.clone(),
            scenario_options: options.clone(),
            alpha: args.alpha,
            nominal: nominal.clone(),
            statistics: stats.clone(),
            scenarios: outcomes
                .iter()
                .enumerate()
                .map(|(index, outcome)| ScenarioView {
                    index,
                    outcome: outcome.clone(),
                })
                .collect(),
        });
    let out = StressOut {
        design: subject.label.clone(),
        track: subject.track.clone(),
        weights: subject.settings.weights.by_name(),
        nominal_options: subject.settings.options.clone(),
        scenario_options: options.clone(),
        jet,
        set: SetOut {
            name: drawn.set.name.clone(),
            given_as: args
                .scenarios
                .scenarios
                .clone()
                .unwrap_or_else(|| "lab".into()),
            sha256: drawn.hash.clone(),
            count: drawn.count,
            seed: drawn.seed,
        },
        alpha: args.alpha,
        nominal,
        statistics: stats,
        scenarios: outcomes
            .into_iter()
            .zip(&drawn.perturbations)
            .enumerate()
            .map(|(index, (outcome, p))| ScenarioOut {
                index,
                outcome,
                perturbation: p.clone(),
            })
            .collect(),
        timing,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        print_text(&out);
    }
    if let Some(result) = &to_store {
        store_result(&args, result, &drawn.text, &out.scenario_options)?;
    }
    Ok(())
}

/// Writes the result of a stored evaluation's stress to its study database (one already
/// stored under the same key is kept: the flights are deterministic).
fn store_result(
    args: &StressArgs,
    result: &StressResult,
    set_text: &str,
    scenario_options: &FlightOptions,
) -> anyhow::Result<()> {
    let network = stored::flown_network(scenario_options).map_err(anyhow::Error::msg)?;
    let record = stored::record(result, set_text, network.as_ref()).map_err(anyhow::Error::msg)?;
    let store = Store::open_writable(&args.db.path(), false, StoreOptions::default())?;
    let (id, written) = store.insert_stress_result(&record)?;
    eprintln!(
        "{} stress result {id} of study {} evaluation {} in {}",
        if written { "stored" } else { "already stored:" },
        result.study_id,
        result.evaluation_id,
        store.path().display()
    );
    Ok(())
}

fn print_text(out: &StressOut) {
    println!(
        "design {} on track {}: nominal {}, scenarios {}",
        out.design,
        out.track,
        out.nominal_options.label(),
        out.scenario_options.label()
    );
    println!(
        "scenario set {} (sha256 {}): {} scenarios by Latin hypercube, seed {}",
        out.set.name, out.set.sha256, out.set.count, out.set.seed
    );
    if let Some(note) = &out.jet.note {
        println!("note: {note}");
    }
    let s = &out.statistics;
    let cvar = format!("CVaR {}", out.alpha);
    println!(
        "\n{:<16} {:>12} {:>12} {:>12} {:>12} {:>12} {:>12}",
        "objective", "nominal", "mean", "std", "min", "max", cvar
    );
    // Six decimals, or six significant digits for the small values of a hover.
    let f = |v: Option<f64>| match v {
        None => "-".to_string(),
        Some(v) if v != 0.0 && v.abs() < 1e-3 => format!("{v:.5e}"),
        Some(v) => format!("{v:.6}"),
    };
    for o in &s.objectives {
        let m = o.summary.as_ref();
        println!(
            "{:<16} {:>12} {:>12} {:>12} {:>12} {:>12} {:>12}",
            format!("{} ({})", o.name, o.unit),
            f(o.nominal),
            f(m.map(|m| m.mean)),
            f(m.map(|m| m.std)),
            f(m.map(|m| m.min)),
            f(m.map(|m| m.max)),
            f(m.map(|m| m.cvar)),
        );
    }
    if let Some(m) = s.objectives[0].summary.as_ref() {
        println!(
            "(over the {} scenarios that flew; CVaR averages the {} worst; min in scenario {}, max in scenario {})",
            m.count, m.cvar_count, m.min_scenario, m.max_scenario
        );
    }
    if !out.nominal.feasible {
        println!(
            "the nominal flight failed: {}",
            out.nominal.failure_reason.as_deref().unwrap_or("")
        );
    }
    println!(
        "\nfailures        {} of {} (probability {:.3})",
        s.failures.len(),
        s.scenarios,
        s.failure_probability
    );
    for fail in &s.failures {
        println!(
            "  scenario {:>4} at t = {:>6.2} s: {}",
            fail.scenario, fail.at_s, fail.reason
        );
    }
    println!("worst scenario  {} ({})", s.worst.scenario, s.worst.why);
    let t = &out.timing;
    println!(
        "\nspeed-up        {:.2} on {} thread{} (flight CPU time {:.2} s / wall time {:.2} s, {} flights)",
        t.speedup,
        t.threads,
        if t.threads == 1 { "" } else { "s" },
        t.flight_cpu_s,
        t.wall_s,
        t.flights
    );
    println!(
        "overhead        {:.3} ms CPU per flight outside the flight itself ({:.3} % of a flight)",
        t.overhead_per_flight_s * 1e3,
        t.overhead_fraction * 100.0
    );
}
