//! `jetcodesign study …`: run, list, show, resume, stop, export and bundle co-design studies kept in
//! the study database (SQLite; default in the user's data folder, see `--db`).

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use clap::{Args, Subcommand, ValueEnum};
use jc_flight::QpBackend;
use jc_store::{LockHolder, RunnerLock, Store, StoreOptions, StudyState};
use jc_study::executor::{ExecutorRequest, ExecutorSettings, Origin};
use jc_study::note::{check_note, shorten};
use jc_study::report::{evaluation_views, write_csv};
use jc_study::runner::study_config;
use jc_study::summary::{study_detail, study_items};
use jc_study::{
    Event, Overrides, Preset, RunOutcome, StallRule, StudyConfig, StudyMode, create_study,
    run_stored_study,
};

use crate::robot::RobotArgs;

mod bundle;
pub(crate) mod compare;
mod pick;
mod print;
mod progress;

use print::{print_executor, print_front, print_summary};
use progress::Progress;

/// Co-design studies: NSGA-II over (representative design, 8 MPC weights), persisted.
#[derive(Args)]
pub struct StudyArgs {
    #[command(subcommand)]
    command: StudyCommand,
}

#[derive(Subcommand)]
enum StudyCommand {
    /// Create a study from a preset (with overrides) and run it.
    Run(Box<RunArgs>),
    /// List the studies of a database.
    List(ListArgs),
    /// Show a study: configuration, state, hypervolume per generation and its Pareto front.
    Show(ShowArgs),
    /// Resume a stopped, failed or interrupted study where it left off.
    Resume(IdArgs),
    /// Ask a running study to stop (from another terminal); it stops after its running evaluations.
    Stop(IdArgs),
    /// Export every evaluation of a study as CSV or JSON.
    Export(ExportArgs),
    /// Write the replay log of one evaluation (flown again and stored on first request).
    Log(LogArgs),
    /// Compare studies: hypervolumes against one common reference point, per configuration
    /// (median, range) and Mann-Whitney rank tests between configurations.
    Compare(CompareArgs),
    /// Pick one design on a study's front: its knees, the compromise point for weights, or the
    /// point nearest weights by pseudo-weights.
    Pick(pick::PickArgs),
    /// Write the hand-off bundle of one evaluation (a tar): its URDF and MJCF with meshes,
    /// weights, track, flight options, replay log and the exact command that re-flies it.
    Bundle(bundle::BundleArgs),
    /// Set (or, with "", clear) a study's free-text note; shown by `study list` and `study show`.
    Note(NoteArgs),
}

#[derive(Args)]
struct NoteArgs {
    /// Study id.
    id: i64,
    /// The note: plain text, at most 4000 characters ("" clears it).
    text: String,
    #[command(flatten)]
    db: Db,
}

#[derive(Args)]
struct CompareArgs {
    /// Study ids (at least one, each once).
    #[arg(required = true, num_args = 1..)]
    ids: Vec<i64>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    db: Db,
}

#[derive(Args)]
pub(crate) struct Db {
    /// Study database [default: $XDG_DATA_HOME/jetcodesign/jetcodesign.db, else
    /// ~/.local/share/jetcodesign/jetcodesign.db].
    #[arg(long, value_name = "FILE")]
    db: Option<PathBuf>,
}

impl Db {
    pub(crate) fn path(&self) -> PathBuf {
        self.db
            .clone()
            .unwrap_or_else(jc_store::default_database_path)
    }
}

#[derive(Args)]
struct RunArgs {
    /// paper-50 (K 50, population 26 = the paper's 25 made even), paper-100 (K 100, 40) or
    /// paper-250 (K 250, 100); 60 generations each.
    #[arg(long)]
    preset: String,
    #[command(flatten)]
    search: SearchArgs,
    /// Seed of NSGA-II, and of the DoE and the clustering unless --design-seed is given
    /// [default: 1].
    #[arg(long)]
    seed: Option<u64>,
    /// Seed of the DoE and the clustering, so searches with different --seed share one design
    /// set and clustering [default: the --seed].
    #[arg(long)]
    design_seed: Option<u64>,
    /// Plant jet: `polynomial` or `lab-nn` (needs --jet-nn) [default: polynomial].
    #[arg(long)]
    jet_plant: Option<jc_flight::JetPlantKind>,
    /// The lab's jet network checkpoint for `--jet-plant lab-nn` (stored with the study as an
    /// absolute path).
    #[arg(long)]
    jet_nn: Option<std::path::PathBuf>,
    /// MPC prediction model: `attitude` or `lab` [default: attitude].
    #[arg(long)]
    mpc_model: Option<jc_flight::MpcModel>,
    /// Study name [default: "<preset> seed <seed> on <track>"].
    #[arg(long)]
    name: Option<String>,
    /// `generational` (the paper's NSGA-II) or `steady-state` (asynchronous μ + 1: a child is
    /// bred whenever an evaluation slot frees; flies every child in full) [default: generational].
    #[arg(long)]
    mode: Option<String>,
    /// Finish early once the hypervolume stalls: after generation g >= G, when HV_g > 0 and
    /// HV_g < (1 + TOL) × HV_(g-G) (G >= 1, TOL >= 0; e.g. 5:0.01). Steady-state studies count
    /// generation-equivalents. `study resume` honours it.
    #[arg(long, value_name = "G:TOL", value_parser = parse_stall_rule)]
    stop_when_stalled: Option<StallRule>,
    #[command(flatten)]
    robust: RobustArgs,
    #[command(flatten)]
    robot: RobotArgs,
    #[command(flatten)]
    executor: ExecutorArgs,
    #[command(flatten)]
    db: Db,
}

/// The preset's sizes, the track and the MPC a study overrides: the flags `study run` and
/// `campaign run` share (seeds, name, mode and robot are each command's own).
#[derive(Args)]
pub(crate) struct SearchArgs {
    /// Number of clusters (representative designs) [default: the preset's].
    #[arg(long)]
    k: Option<usize>,
    /// Population size (even, >= 4) [default: the preset's].
    #[arg(long)]
    population: Option<usize>,
    /// Generations after the initial population [default: the preset's].
    #[arg(long)]
    generations: Option<usize>,
    /// Number of DoE designs clustered [default: 5000].
    #[arg(long)]
    design_count: Option<usize>,
    /// `gates`, `short` or a track file (TOML or JSON) [default: gates].
    #[arg(long)]
    track: Option<String>,
    /// MPC period in milliseconds (must divide 100 ms) [default: 5].
    #[arg(long)]
    mpc_period_ms: Option<f64>,
    /// QP backend of the MPC [default: the library's default].
    #[arg(long)]
    qp: Option<QpBackend>,
    /// Fly every offspring in full: no exact pruning of flights that cannot survive selection
    /// (always so on Slurm and in steady-state mode).
    #[arg(long)]
    pub(crate) no_pruning: bool,
}

impl SearchArgs {
    /// The overrides these flags set; pruning, seeds and the rest are left to the caller.
    pub(crate) fn overrides(&self) -> Overrides {
        Overrides {
            k: self.k,
            population: self.population,
            generations: self.generations,
            design_count: self.design_count,
            track: self.track.clone(),
            mpc_period_s: self.mpc_period_ms.map(|ms| ms / 1000.0),
            qp_backend: self.qp,
            ..Overrides::default()
        }
    }
}

/// A robust study: every evaluation flies the same scenarios (docs/optimization.md).
#[derive(Args)]
pub(crate) struct RobustArgs {
    /// Make the study robust: its objectives are `mean`, `cvar:ALPHA` (the mean of the
    /// ceil(ALPHA N) worst, 0 < ALPHA <= 1) or `worst` of the scenarios that flew.
    #[arg(long, value_name = "STAT")]
    robust: Option<String>,
    /// Scenario set of a robust study: `lab` (built in) or a set file (stored with the study)
    /// [default: lab].
    #[arg(long, value_name = "SET")]
    scenarios: Option<String>,
    /// Scenarios every evaluation of a robust study flies (1 to 1024).
    #[arg(long, value_name = "N")]
    scenario_count: Option<usize>,
    /// Seed of the scenario draw (the same for every evaluation) [default: 1].
    #[arg(long, value_name = "S")]
    scenario_seed: Option<u64>,
    /// Fraction of scenarios allowed to fail before an evaluation is infeasible, in [0, 1]
    /// [default: 0].
    #[arg(long, value_name = "P")]
    max_failure: Option<f64>,
}

impl RobustArgs {
    fn settings(&self) -> anyhow::Result<Option<jc_study::robust::RobustSettings>> {
        Ok(jc_study::robust::request(
            self.scenarios.as_deref(),
            self.scenario_count,
            self.scenario_seed,
            self.robust.as_deref(),
            self.max_failure,
            jc_study::robust::SetSource::BuiltinOrFile,
        )?)
    }
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ExecutorKind {
    /// This machine's cores.
    Local,
    /// Slurm job arrays (`sbatch` on the PATH; work directory and binary shared with the nodes).
    Slurm,
}

/// Where the evaluations run; stored with the study, so `study resume` uses it again.
#[derive(Args)]
pub(crate) struct ExecutorArgs {
    /// Where evaluations run. The results are the same either way.
    #[arg(long, value_enum, default_value = "local")]
    executor: ExecutorKind,
    /// Slurm partition [default: the cluster's default].
    #[arg(long, value_name = "P")]
    slurm_partition: Option<String>,
    /// Evaluations per Slurm array task, (evaluation, scenario) flights for a robust study
    /// [default: 4].
    #[arg(long, value_name = "N")]
    slurm_chunk: Option<usize>,
    /// CPUs per array task, also the worker's threads [default: 1].
    #[arg(long, value_name = "C")]
    slurm_cpus_per_task: Option<usize>,
    /// More sbatch arguments, split at white space (e.g. "--time=2:00:00 --qos=short").
    #[arg(long, value_name = "ARGS", allow_hyphen_values = true)]
    slurm_extra: Option<String>,
    /// How often a failed or vanished array task is submitted again [default: 3].
    #[arg(long, value_name = "N")]
    slurm_retries: Option<u32>,
    /// The jetcodesign binary as the nodes see it [default: this binary].
    #[arg(long, value_name = "PATH")]
    slurm_worker: Option<PathBuf>,
    /// Shared work directory for batch and results files [default: <db>.slurm next to the database].
    #[arg(long, value_name = "DIR")]
    workdir: Option<PathBuf>,
}

impl ExecutorArgs {
    /// The executor settings, checked as the API checks its keys ([`ExecutorRequest`]).
    pub(crate) fn settings(&self) -> anyhow::Result<ExecutorSettings> {
        // Relative paths are the user's, from this directory; the study stores them absolute.
        let absolute = |flag: &str, p: &Option<PathBuf>| -> anyhow::Result<Option<PathBuf>> {
            p.as_ref()
                .map(|p| std::path::absolute(p).with_context(|| format!("{flag} {}", p.display())))
                .transpose()
        };
        let request = ExecutorRequest {
            executor: Some(
                match self.executor {
                    ExecutorKind::Local => "local",
                    ExecutorKind::Slurm => "slurm",
                }
                .into(),
            ),
            slurm_partition: self.slurm_partition.clone(),
            slurm_chunk: self.slurm_chunk.map(|n| n as u64),
            slurm_cpus_per_task: self.slurm_cpus_per_task.map(|n| n as u64),
            slurm_extra: self.slurm_extra.clone(),
            slurm_retries: self.slurm_retries.map(u64::from),
            slurm_worker: absolute("--slurm-worker", &self.slurm_worker)?,
            workdir: absolute("--workdir", &self.workdir)?,
        };
        request
            .resolve(Origin::CommandLine)
            .map_err(|e| anyhow::anyhow!(e.message(Origin::CommandLine)))
    }
}

#[derive(Args)]
struct ListArgs {
    /// Print JSON.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    db: Db,
}

#[derive(Args)]
struct ShowArgs {
    /// Study id.
    id: i64,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    db: Db,
}

#[derive(Args)]
struct IdArgs {
    /// Study id.
    id: i64,
    #[command(flatten)]
    db: Db,
}

#[derive(Clone, Copy, ValueEnum)]
enum ExportFormat {
    Csv,
    Json,
}

#[derive(Args)]
struct ExportArgs {
    /// Study id.
    id: i64,
    /// Output format.
    #[arg(long, value_enum)]
    format: ExportFormat,
    /// Output file [default: stdout].
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    db: Db,
}

#[derive(Args)]
struct LogArgs {
    /// Study id.
    id: i64,
    /// Evaluation id (see `study export`).
    #[arg(long)]
    evaluation: i64,
    /// Output file [default: stdout].
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    db: Db,
}

/// Runs a `study` subcommand.
pub fn run(args: StudyArgs) -> anyhow::Result<()> {
    match args.command {
        StudyCommand::Run(a) => run_new(*a),
        StudyCommand::List(a) => list(a),
        StudyCommand::Show(a) => show(a),
        StudyCommand::Resume(a) => resume(a),
        StudyCommand::Stop(a) => stop(a),
        StudyCommand::Export(a) => export(a),
        StudyCommand::Log(a) => log(a),
        StudyCommand::Compare(a) => compare(a),
        StudyCommand::Pick(a) => pick::run(a),
        StudyCommand::Bundle(a) => bundle::run(a),
        StudyCommand::Note(a) => note(a),
    }
}

fn parse_stall_rule(text: &str) -> Result<StallRule, String> {
    StallRule::parse(text).map_err(|e| e.to_string())
}

fn run_new(a: RunArgs) -> anyhow::Result<()> {
    // Everything is validated before the database is touched: bad input writes nothing.
    let preset: Preset = a.preset.parse()?;
    let executor = a.executor.settings()?;
    let mode: Option<StudyMode> = a.mode.as_deref().map(str::parse).transpose()?;
    let steady = mode == Some(StudyMode::SteadyState);
    let robust = a.robust.settings()?;
    let overrides = Overrides {
        mode,
        stop_when_stalled: a.stop_when_stalled,
        pruning: Some(executor.pruning((a.search.no_pruning || steady).then_some(false))?),
        robust,
        name: a.name,
        seed: a.seed,
        design_seed: a.design_seed,
        flight_options: if a.jet_plant.is_some() || a.jet_nn.is_some() || a.mpc_model.is_some() {
            let jet_nn = match a.jet_nn {
                Some(p) => Some(
                    std::path::absolute(&p).with_context(|| format!("--jet-nn {}", p.display()))?,
                ),
                None => None,
            };
            let options = jc_flight::FlightOptions {
                jet_plant: a.jet_plant.unwrap_or_default(),
                jet_nn,
                mpc_model: a.mpc_model.unwrap_or_default(),
            };
            // Fail now on a bad checkpoint rather than in the first flight.
            options.load_network()?;
            Some(options)
        } else {
            None
        },
        ..a.search.overrides()
    };
    let config = StudyConfig::from_preset(preset, &overrides)?;
    if let Some(r) = &config.robust {
        // Which jet the scenarios fly (the set's network, or the polynomial jet said so).
        let network = config.flight_options.jet_nn.as_deref();
        let (_, jet) =
            jc_study::scenarios::stress::scenario_options(&r.set, &config.flight_options, network);
        println!(
            "robust study: {} over {} scenarios of '{}' (sha256 {}, scenario seed {}), max failure {}",
            r.statistic, r.scenario_count, r.set.name, r.set_sha256, r.scenario_seed, r.max_failure
        );
        if let Some(note) = jet.note {
            println!("note: {note}");
        }
    }
    let robot = a.robot.workbench()?;
    let path = a.db.path();
    let mut store = Store::open(&path)?;
    let lock = RunnerLock::acquire(&path)?;
    println!(
        "sampling {} designs and clustering them into {} (design seed {})",
        config.doe.count,
        config.clustering.k,
        config.design_seed()
    );
    let id = create_study(&mut store, &config, &robot)?;
    executor.save(&store, id)?;
    println!(
        "created study {id} '{}' in {}: {} evaluations (population {}, the initial one and {} generation{} of offspring)",
        config.name,
        path.display(),
        config.total_evaluations(),
        config.nsga2.population_size,
        config.nsga2.generations,
        if config.nsga2.generations == 1 {
            ""
        } else {
            "s"
        }
    );
    execute(&mut store, &lock, id, &config)
}

fn resume(a: IdArgs) -> anyhow::Result<()> {
    let path = a.db.path();
    let mut store = Store::open_writable(&path, false, StoreOptions::default())?;
    let lock = RunnerLock::acquire(&path)?;
    let study = store.study(a.id)?;
    if study.state == StudyState::Finished {
        match &study.finish_reason {
            Some(reason) => println!("study {} is already finished: {reason}", a.id),
            None => println!("study {} is already finished", a.id),
        }
        return Ok(());
    }
    let config = study_config(&study)?;
    println!(
        "resuming study {} '{}' ({}) from {}",
        a.id,
        study.name,
        study.state,
        path.display()
    );
    execute(&mut store, &lock, a.id, &config)
}

/// Set by the first Ctrl-C; the runner stops at the next evaluation boundary.
static INTERRUPT: AtomicBool = AtomicBool::new(false);

pub(crate) fn execute(
    store: &mut Store,
    lock: &RunnerLock,
    id: i64,
    config: &StudyConfig,
) -> anyhow::Result<()> {
    ctrlc::set_handler(|| {
        if INTERRUPT.swap(true, Ordering::SeqCst) {
            eprintln!("\ninterrupted again: quitting now (running evaluations are lost and re-run on resume)");
            std::process::exit(130);
        }
        eprintln!(
            "\nstopping after the running evaluations finish (Ctrl-C again to quit now; Slurm tasks keep running and are picked up on resume)"
        );
    })
    .context("cannot install the Ctrl-C handler")?;
    let executor = ExecutorSettings::load(store, id)?;
    let tty = std::io::stdout().is_terminal();
    let mut progress = Progress::new(tty, &executor);
    let mut observer = |e: &Event| progress.event(e);
    // Executor notes (submitted jobs, retries) as lines of their own.
    let log = Box::new(move |text: &str| {
        if tty {
            println!("\r\x1b[2K{text}");
        } else {
            println!("{text}");
        }
    });
    let outcome = run_stored_study(store, lock, id, &INTERRUPT, &mut observer, log);
    progress.finish();
    let db = store.path().display().to_string();
    match outcome? {
        RunOutcome::Finished if config.is_survey() => {
            let p = store.progress(id)?;
            println!(
                "survey {id} finished: {} flights (statistics: jetcodesign survey show {id} --db {db})",
                p.evaluations
            );
        }
        RunOutcome::Finished => {
            let s = study_detail(store, id)?;
            if let Some(reason) = &s.item.finish_reason {
                println!("study {id} finished early: {reason}");
            }
            println!(
                "study {id} finished: {} evaluations, front of {} points, hypervolume {}",
                s.item.evaluations_done,
                s.front.len(),
                s.item
                    .hypervolume
                    .map(|h| format!("{h:.6e}"))
                    .unwrap_or("-".into())
            );
            print_front(&s.front);
            println!("(details: jetcodesign study show {id} --db {db})");
        }
        RunOutcome::Stopped => {
            let p = store.progress(id)?;
            println!(
                "study {id} stopped after {} of {} evaluations; resume with: jetcodesign study resume {id} --db {db}",
                p.evaluations,
                config.total_evaluations()
            );
        }
    }
    Ok(())
}

fn list(a: ListArgs) -> anyhow::Result<()> {
    let path = a.db.path();
    if !path.exists() {
        if a.json {
            println!("[]");
        } else {
            println!("no studies (no database at {})", path.display());
        }
        return Ok(());
    }
    let store = Store::open_read_only(&path)?;
    let items = study_items(&store, &store.studies()?)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&items)?);
        return Ok(());
    }
    if items.is_empty() {
        println!("no studies in {}", path.display());
        return Ok(());
    }
    println!(
        "{:>4}  {:<10} {:<17} {:>13} {:>11} {:>12}  {:<24} {:<NOTE_WIDTH$}  name",
        "id", "preset", "state", "evaluations", "generations", "hypervolume", "created", "note"
    );
    for r in items {
        // A study its stop rule finished early says so; `study show` gives the reason.
        let state = match (&r.finish_reason, r.state) {
            (Some(_), StudyState::Finished) => "finished (stalled)".to_string(),
            _ => r.state.name().to_string(),
        };
        println!(
            "{:>4}  {:<10} {:<17} {:>13} {:>11} {:>12}  {:<24} {:<NOTE_WIDTH$}  {}",
            r.id,
            r.preset,
            state,
            format!("{}/{}", r.evaluations_done, r.evaluations_total),
            // The initial population counts as a generation to close.
            format!("{}/{}", r.generations_closed, r.generations + 1),
            r.hypervolume
                .map(|h| format!("{h:.4e}"))
                .unwrap_or("-".into()),
            r.created_at,
            if r.note.is_empty() {
                "-".to_string()
            } else {
                shorten(&r.note, NOTE_WIDTH)
            },
            r.name
        );
    }
    Ok(())
}

/// Characters of a note `study list` shows (`study show` has it whole).
const NOTE_WIDTH: usize = 24;

fn note(a: NoteArgs) -> anyhow::Result<()> {
    check_note(&a.text)?;
    let path = a.db.path();
    let store = Store::open_writable(&path, false, StoreOptions::default())?;
    store.set_note(a.id, &a.text)?;
    if a.text.is_empty() {
        println!("note of study {} cleared", a.id);
    } else {
        println!(
            "note of study {} saved ({} characters)",
            a.id,
            a.text.chars().count()
        );
    }
    Ok(())
}

fn show(a: ShowArgs) -> anyhow::Result<()> {
    let store = Store::open_read_only(a.db.path())?;
    let detail = study_detail(&store, a.id)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&detail)?);
        return Ok(());
    }
    print_summary(&detail);
    println!("robot        {}", detail.item.robot);
    print_executor(&detail.executor, detail.config.robust.is_some());
    Ok(())
}

fn compare(a: CompareArgs) -> anyhow::Result<()> {
    let path = a.db.path();
    if !path.exists() {
        anyhow::bail!("no study database at {}", path.display());
    }
    let store = Store::open_read_only(&path)?;
    let comparison = jc_study::compare::compare(&store, &a.ids)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&comparison)?);
    } else {
        compare::print_comparison(&comparison);
    }
    Ok(())
}

fn stop(a: IdArgs) -> anyhow::Result<()> {
    let path = a.db.path();
    let store = Store::open_writable(&path, false, StoreOptions::default())?;
    let study = store.study(a.id)?;
    match study.state {
        StudyState::Finished | StudyState::Failed | StudyState::Stopped => {
            println!("study {} is not running (state {})", a.id, study.state);
        }
        StudyState::Queued | StudyState::Running => match RunnerLock::holder(&path)? {
            LockHolder::Held(pid)
                if study.state == StudyState::Running
                    && (pid.is_none() || pid == study.runner_pid) =>
            {
                store.request_stop(a.id)?;
                println!(
                    "stop requested: study {} stops after its running evaluations finish (runner process {})",
                    a.id,
                    pid.map(|p| p.to_string()).unwrap_or("?".into())
                );
            }
            _ => {
                // No live runner works on it (its process was killed, or it never started).
                store.set_state(a.id, StudyState::Stopped, None)?;
                println!(
                    "study {} was not being run by any process ({}); marked stopped",
                    a.id,
                    if study.state == StudyState::Queued {
                        "queued"
                    } else {
                        "interrupted"
                    }
                );
            }
        },
    }
    Ok(())
}

fn export(a: ExportArgs) -> anyhow::Result<()> {
    let store = Store::open_read_only(a.db.path())?;
    let views = evaluation_views(&store.evaluations(a.id)?);
    let mut bytes = Vec::new();
    match a.format {
        ExportFormat::Csv => write_csv(&views, &mut bytes)?,
        ExportFormat::Json => {
            serde_json::to_writer_pretty(&mut bytes, &views)?;
            bytes.push(b'\n');
        }
    }
    emit(a.out.as_deref(), &bytes)?;
    if let Some(out) = &a.out {
        eprintln!("wrote {} evaluations to {}", views.len(), out.display());
    }
    Ok(())
}

fn log(a: LogArgs) -> anyhow::Result<()> {
    let store = Store::open_writable(&a.db.path(), false, StoreOptions::default())?;
    let (data, fresh) = jc_study::report::flight_log(&store, a.id, a.evaluation)?;
    emit(a.out.as_deref(), &data)?;
    if let Some(out) = &a.out {
        eprintln!(
            "wrote the flight log of evaluation {} to {}{}",
            a.evaluation,
            out.display(),
            if fresh {
                " (flown again and stored)"
            } else {
                ""
            }
        );
    }
    Ok(())
}

fn emit(out: Option<&Path>, bytes: &[u8]) -> anyhow::Result<()> {
    match out {
        Some(path) => jc_design::io::write_atomic(path, bytes)
            .with_context(|| format!("cannot write {}", path.display()))?,
        None => {
            let mut stdout = std::io::stdout().lock();
            stdout.write_all(bytes)?;
            stdout.flush()?;
        }
    }
    Ok(())
}
