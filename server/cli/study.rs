//! `jetcodesign study …`: run, list, show, resume, stop and export co-design studies kept in
//! the study database (SQLite; default in the user's data folder, see `--db`).

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::Context;
use clap::{Args, Subcommand, ValueEnum};
use jc_flight::mpc::weights::WEIGHT_NAMES;
use jc_flight::qp::QpBackend;
use jc_store::{LockHolder, RunnerLock, Store, StoreOptions, StudyState};
use jc_study::executor::{ExecutorRequest, ExecutorSettings, Origin};
use jc_study::report::{EvaluationView, evaluation_views, write_csv};
use jc_study::runner::study_config;
use jc_study::summary::{ExecutorView, StudyDetail, study_detail, study_items};
use jc_study::{Event, Overrides, Preset, RunOutcome, StudyConfig, create_study, run_stored_study};

use crate::robot::RobotArgs;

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
}

#[derive(Args)]
struct Db {
    /// Study database [default: $XDG_DATA_HOME/jetcodesign/jetcodesign.db, else
    /// ~/.local/share/jetcodesign/jetcodesign.db].
    #[arg(long, value_name = "FILE")]
    db: Option<PathBuf>,
}

impl Db {
    fn path(&self) -> PathBuf {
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
    /// Number of clusters (representative designs).
    #[arg(long)]
    k: Option<usize>,
    /// Population size (even, >= 4).
    #[arg(long)]
    population: Option<usize>,
    /// Generations after the initial population.
    #[arg(long)]
    generations: Option<usize>,
    /// Number of DoE designs clustered [default: 5000].
    #[arg(long)]
    design_count: Option<usize>,
    /// `gates`, `short` or a track file (TOML or JSON) [default: gates].
    #[arg(long)]
    track: Option<String>,
    /// Seed of the DoE, the clustering and NSGA-II [default: 1].
    #[arg(long)]
    seed: Option<u64>,
    /// MPC period in milliseconds (must divide 100 ms) [default: 5].
    #[arg(long)]
    mpc_period_ms: Option<f64>,
    /// QP backend of the MPC [default: the library's default].
    #[arg(long)]
    qp: Option<QpBackend>,
    /// Plant jet: `polynomial` or `lab-nn` (needs --jet-nn) [default: polynomial].
    #[arg(long)]
    jet_plant: Option<jc_flight::options::JetPlantKind>,
    /// The lab's jet network checkpoint for `--jet-plant lab-nn` (stored with the study as an
    /// absolute path).
    #[arg(long)]
    jet_nn: Option<std::path::PathBuf>,
    /// MPC prediction model: `attitude` or `lab` [default: attitude].
    #[arg(long)]
    mpc_model: Option<jc_flight::options::MpcModel>,
    /// Study name [default: "<preset> seed <seed> on <track>"].
    #[arg(long)]
    name: Option<String>,
    /// Fly every offspring in full: no exact pruning of flights that cannot survive selection
    /// (always so with `--executor slurm`).
    #[arg(long)]
    no_pruning: bool,
    #[command(flatten)]
    robot: RobotArgs,
    #[command(flatten)]
    executor: ExecutorArgs,
    #[command(flatten)]
    db: Db,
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
struct ExecutorArgs {
    /// Where evaluations run. The results are the same either way.
    #[arg(long, value_enum, default_value = "local")]
    executor: ExecutorKind,
    /// Slurm partition [default: the cluster's default].
    #[arg(long, value_name = "P")]
    slurm_partition: Option<String>,
    /// Evaluations per Slurm array task [default: 4].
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
    fn settings(&self) -> anyhow::Result<ExecutorSettings> {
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
    }
}

fn run_new(a: RunArgs) -> anyhow::Result<()> {
    // Everything is validated before the database is touched: bad input writes nothing.
    let preset: Preset = a.preset.parse()?;
    let executor = a.executor.settings()?;
    let overrides = Overrides {
        pruning: Some(executor.pruning(a.no_pruning.then_some(false))?),
        name: a.name,
        k: a.k,
        population: a.population,
        generations: a.generations,
        design_count: a.design_count,
        track: a.track,
        seed: a.seed,
        mpc_period_s: a.mpc_period_ms.map(|ms| ms / 1000.0),
        qp_backend: a.qp,
        flight_options: if a.jet_plant.is_some() || a.jet_nn.is_some() || a.mpc_model.is_some() {
            let jet_nn = match a.jet_nn {
                Some(p) => Some(
                    std::path::absolute(&p).with_context(|| format!("--jet-nn {}", p.display()))?,
                ),
                None => None,
            };
            let options = jc_flight::options::FlightOptions {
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
    };
    let config = StudyConfig::from_preset(preset, &overrides)?;
    let robot = a.robot.workbench()?;
    let path = a.db.path();
    let mut store = Store::open(&path)?;
    let lock = RunnerLock::acquire(&path)?;
    println!(
        "sampling {} designs and clustering them into {} (seed {})",
        config.doe.count, config.clustering.k, config.seed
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
        println!("study {} is already finished", a.id);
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

fn execute(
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
        RunOutcome::Finished => {
            let s = study_detail(store, id)?;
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

/// The progress display: one redrawn line on a terminal, plain lines otherwise.
struct Progress {
    tty: bool,
    started: Instant,
    session_done: usize,
    hypervolume: Option<f64>,
    generations: usize,
    drawn: bool,
    stopping: bool,
    /// What happens to running evaluations on a stop.
    stop_note: &'static str,
}

impl Progress {
    fn new(tty: bool, executor: &ExecutorSettings) -> Self {
        Self {
            stop_note: match executor {
                ExecutorSettings::Local => "stop requested: the running evaluations finish first",
                // The executor says what becomes of its tasks (cancelled, or left running).
                ExecutorSettings::Slurm(_) => "stop requested",
            },
            tty,
            started: Instant::now(),
            session_done: 0,
            hypervolume: None,
            generations: 0,
            drawn: false,
            stopping: false,
        }
    }

    fn line(&mut self, text: &str, transient: bool) {
        let mut out = std::io::stdout().lock();
        if self.tty {
            let _ = write!(out, "\r\x1b[2K{text}");
            if !transient {
                let _ = writeln!(out);
            }
            self.drawn = transient;
        } else {
            let _ = writeln!(out, "{text}");
        }
        let _ = out.flush();
    }

    fn event(&mut self, e: &Event) {
        match *e {
            Event::Started {
                evaluations_done,
                evaluations_total,
                generations,
                ..
            } => {
                self.generations = generations;
                self.line(
                    &format!("{evaluations_done} of {evaluations_total} evaluations stored"),
                    false,
                );
            }
            Event::Evaluated {
                generation,
                index,
                feasible,
                pruned,
                wall_s,
                evaluations_done,
                evaluations_total,
                ..
            } => {
                self.session_done += 1;
                let remaining = evaluations_total.saturating_sub(evaluations_done);
                let per_eval = self.started.elapsed().as_secs_f64() / self.session_done as f64;
                let eta = duration(per_eval * remaining as f64);
                let hv = self
                    .hypervolume
                    .map(|h| format!("{h:.4e}"))
                    .unwrap_or("-".into());
                let text = if self.tty {
                    format!(
                        "generation {generation}/{} | evaluations {evaluations_done}/{evaluations_total} | ETA {eta} | hypervolume {hv}",
                        self.generations
                    )
                } else {
                    format!(
                        "generation {generation}/{} evaluation {evaluations_done}/{evaluations_total} (index {index}, {}, {wall_s:.1} s) ETA {eta} hypervolume {hv}",
                        self.generations,
                        match (feasible, pruned) {
                            (true, _) => "feasible",
                            (false, true) => "pruned",
                            (false, false) => "infeasible",
                        }
                    )
                };
                self.line(&text, true);
            }
            Event::GenerationClosed {
                generation,
                generations,
                hypervolume,
                front_size,
            } => {
                self.hypervolume = Some(hypervolume);
                self.line(
                    &format!(
                        "generation {generation}/{generations} closed: hypervolume {hypervolume:.6e}, {front_size} on the front"
                    ),
                    false,
                );
            }
            Event::Stopping => {
                if !self.stopping {
                    self.stopping = true;
                    self.line(self.stop_note, false);
                }
            }
        }
    }

    fn finish(&mut self) {
        if self.tty && self.drawn {
            println!();
            self.drawn = false;
        }
    }
}

/// `h:mm:ss`.
fn duration(seconds: f64) -> String {
    if !seconds.is_finite() {
        return "-".into();
    }
    let s = seconds.round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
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
        "{:>4}  {:<10} {:<9} {:>13} {:>11} {:>12}  {:<24} name",
        "id", "preset", "state", "evaluations", "generations", "hypervolume", "created"
    );
    for r in items {
        println!(
            "{:>4}  {:<10} {:<9} {:>13} {:>11} {:>12}  {:<24} {}",
            r.id,
            r.preset,
            r.state.as_str(),
            format!("{}/{}", r.evaluations_done, r.evaluations_total),
            // The initial population counts as a generation to close.
            format!("{}/{}", r.generations_closed, r.generations + 1),
            r.hypervolume
                .map(|h| format!("{h:.4e}"))
                .unwrap_or("-".into()),
            r.created_at,
            r.name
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
    print_executor(&detail.executor);
    Ok(())
}

fn print_executor(executor: &ExecutorView) {
    println!();
    let Some(s) = &executor.slurm else {
        println!("executor     local thread pool");
        return;
    };
    println!(
        "executor     slurm (partition {}, {} evaluations per task, {} CPUs per task, {} retries{}{})",
        s.partition.as_deref().unwrap_or("default"),
        s.chunk,
        s.cpus_per_task,
        s.retries,
        s.workdir
            .as_ref()
            .map(|d| format!(", work directory {}", d.display()))
            .unwrap_or_default(),
        if s.extra_args.is_empty() {
            String::new()
        } else {
            format!(", sbatch {}", s.extra_args.join(" "))
        }
    );
    let Some(last) = executor.slurm_generation else {
        println!("slurm        no job submitted yet");
        return;
    };
    let jobs = &executor.slurm_jobs;
    println!(
        "slurm        generation {last}: job{} {}",
        if jobs.len() == 1 { "" } else { "s" },
        if jobs.is_empty() {
            "-".to_string()
        } else {
            jobs.join(", ")
        }
    );
    for t in &executor.slurm_tasks {
        println!(
            "             task {:>3} (job {}): {}{}, evaluations {:?}, {} submission{}, {} failure{}",
            t.chunk,
            t.job_id.as_deref().unwrap_or("-"),
            t.state,
            t.slurm_state
                .as_deref()
                .map(|s| format!(" (last Slurm state {s})"))
                .unwrap_or_default(),
            t.indices,
            t.submissions,
            if t.submissions == 1 { "" } else { "s" },
            t.failures,
            if t.failures == 1 { "" } else { "s" },
        );
    }
}

fn print_summary(s: &StudyDetail) {
    let c = &s.config;
    let st = &s.item;
    println!("study {} '{}'", st.id, st.name);
    println!(
        "state        {}{}",
        st.state,
        st.error
            .as_deref()
            .map(|e| format!(" ({e})"))
            .unwrap_or_default()
    );
    println!(
        "preset       {} (K {}, population {}, generations {}, designs {}, seed {})",
        c.preset, c.clustering.k, c.nsga2.population_size, c.nsga2.generations, c.doe.count, c.seed
    );
    println!(
        "track        {} ({}; {:.1} s), MPC period {} ms, QP {:?}",
        c.track.name(),
        c.track_source,
        c.track.duration_s(),
        c.mpc_period_s * 1e3,
        c.qp_backend
    );
    println!(
        "search       gene 0 {} over {} representatives, genes 1-8 log10 weight multipliers in [{}, {}]",
        c.search.representative_gene,
        c.clustering.k,
        c.search.log10_weight_bounds[0],
        c.search.log10_weight_bounds[1]
    );
    println!(
        "progress     {}/{} evaluations, {}/{} generations closed",
        st.evaluations_done,
        st.evaluations_total,
        st.generations_closed,
        c.nsga2.generations + 1
    );
    let p = &s.pruning;
    if p.enabled {
        println!(
            "pruning      on: {} of {} evaluations pruned, {:.1} s of {:.1} s of flight time saved ({:.1} %)",
            p.pruned,
            s.item.evaluations_done,
            p.flight_time_saved_s,
            p.flight_time_s,
            100.0 * p.flight_time_saved_s / p.flight_time_s.max(f64::MIN_POSITIVE)
        );
    } else {
        println!("pruning      off (every evaluation flown in full)");
    }
    match s.reference_point {
        Some(r) => println!(
            "reference    MSE_total {:.6e} m², E {:.6e} J ({} × worst feasible of the first population with any)",
            r.mse_total_m2, r.energy_j, c.reference_scale
        ),
        None => {
            println!("reference    not fixed yet (no feasible evaluation in a closed generation)")
        }
    }
    println!("designs      sha256 {}", s.design_set_hash);
    println!("clustering   sha256 {}", s.clustering_hash);
    println!("created      {} (updated {})", st.created_at, st.updated_at);
    if !s.generations.is_empty() {
        println!();
        println!(
            "{:>10}  {:>14}  {:>5}",
            "generation", "hypervolume", "front"
        );
        for g in &s.generations {
            println!(
                "{:>10}  {:>14.6e}  {:>5}",
                g.generation, g.hypervolume, g.front_size
            );
        }
    }
    println!();
    print_front(&s.front);
}

fn print_front(front: &[EvaluationView]) {
    if front.is_empty() {
        println!("front: no feasible evaluation yet");
        return;
    }
    println!("front ({} points, by MSE_total):", front.len());
    print!(
        "{:>6} {:>4} {:>4} {:>6} {:>7}",
        "eval", "gen", "idx", "design", "cluster"
    );
    for n in WEIGHT_NAMES {
        print!(" {n:>7}");
    }
    println!(" {:>13} {:>11}", "MSE_total_m2", "E_J");
    for v in front {
        print!(
            "{:>6} {:>4} {:>4} {:>6} {:>7}",
            v.evaluation_id, v.generation, v.index, v.design_id, v.cluster
        );
        for n in WEIGHT_NAMES {
            print!(" {:>7.3}", v.weights[n]);
        }
        println!(
            " {:>13.6e} {:>11.4}",
            v.mse_total_m2.unwrap_or(f64::NAN),
            v.energy_j.unwrap_or(f64::NAN)
        );
    }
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
