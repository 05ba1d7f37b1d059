//! `jetcodesign survey …`: fly every design of a design set once with one weight setting and
//! read the statistics (a survey is a stored study: `study resume|stop|export` work on it).

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::{Args, Subcommand};
use jc_design::io::read_designs;
use jc_store::{RunnerLock, Store};
use jc_study::config::parse_survey_weights;
use jc_study::designs::{design_set_hash, sample};
use jc_study::survey::{RESPONSES, SurveyReport, survey_report};
use jc_study::{Overrides, StudyConfig, create_study};

use crate::robot::RobotArgs;
use crate::study::{Db, ExecutorArgs, execute};

/// Design surveys: every design of a DoE flown once with one weight setting.
#[derive(Args)]
pub struct SurveyArgs {
    #[command(subcommand)]
    command: SurveyCommand,
}

#[derive(Subcommand)]
enum SurveyCommand {
    /// Create a survey and fly every design (resume and stop it with `study resume|stop`).
    Run(Box<RunArgs>),
    /// Show a survey's statistics: variance within clusters, per-cluster spread, main effects.
    Show(ShowArgs),
}

#[derive(Args)]
struct RunArgs {
    /// A `designs generate` output file (JSON or CSV): checked to be the DoE of its number of
    /// designs and `--design-seed` on this robot, which the survey regenerates on resume.
    #[arg(long, value_name = "FILE")]
    designs: Option<PathBuf>,
    /// Number of DoE designs flown [default: the file's count, else 5000].
    #[arg(long, value_name = "N")]
    design_count: Option<usize>,
    /// Seed of the DoE and the clustering [default: 1].
    #[arg(long, value_name = "S")]
    design_seed: Option<u64>,
    /// Number of clusters; the representatives are the clustering's [default: 100].
    #[arg(long)]
    k: Option<usize>,
    /// 8 comma-separated weight-group multipliers, each finite and > 0 [default: the lab's,
    /// all 1].
    #[arg(long, value_name = "W1,...,W8")]
    weights: Option<String>,
    /// `gates`, `short` or a track file (TOML or JSON) [default: gates].
    #[arg(long)]
    track: Option<String>,
    /// MPC period in milliseconds (must divide 100 ms) [default: 5].
    #[arg(long)]
    mpc_period_ms: Option<f64>,
    /// Survey name [default: "survey of N designs (seed S, K K) on TRACK"].
    #[arg(long)]
    name: Option<String>,
    #[command(flatten)]
    robot: RobotArgs,
    #[command(flatten)]
    executor: ExecutorArgs,
    #[command(flatten)]
    db: Db,
}

#[derive(Args)]
struct ShowArgs {
    /// Survey (study) id.
    id: i64,
    /// Print JSON (every flight included).
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    db: Db,
}

/// Runs a `survey` subcommand.
pub fn run(args: SurveyArgs) -> anyhow::Result<()> {
    match args.command {
        SurveyCommand::Run(a) => run_new(*a),
        SurveyCommand::Show(a) => show(a),
    }
}

fn run_new(a: RunArgs) -> anyhow::Result<()> {
    // Everything is validated before the database is touched: bad input writes nothing.
    let weights = match &a.weights {
        Some(text) => parse_survey_weights(text)?,
        None => [1.0; 8],
    };
    let executor = a.executor.settings()?;
    let file = match &a.designs {
        Some(path) => {
            Some(read_designs(path).with_context(|| format!("--designs {}", path.display()))?)
        }
        None => None,
    };
    let design_count = match (&file, a.design_count) {
        (Some(f), Some(n)) if f.len() != n => bail!(
            "--design-count {n} but --designs {} has {} designs",
            a.designs
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
            f.len()
        ),
        (Some(f), _) => Some(f.len()),
        (None, n) => n,
    };
    let overrides = Overrides {
        name: a.name,
        k: a.k,
        design_count,
        track: a.track,
        seed: a.design_seed,
        mpc_period_s: a.mpc_period_ms.map(|ms| ms / 1000.0),
        ..Overrides::default()
    };
    let config = StudyConfig::survey(&overrides, weights)?;
    let robot = a.robot.workbench()?;
    if let (Some(designs), Some(path)) = (&file, &a.designs) {
        let expected = design_set_hash(&sample(&config, &robot)?)?;
        let got = design_set_hash(designs)?;
        if got != expected {
            bail!(
                "--designs {}: not the DoE of {} designs with seed {} on this robot (design set sha256 {} instead of {}); a survey flies a DoE it can regenerate (`designs generate --count {} --seed {}`)",
                path.display(),
                config.doe.count,
                config.seed,
                &got[..12],
                &expected[..12],
                config.doe.count,
                config.seed
            );
        }
    }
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
        "created survey {id} '{}' in {}: {} flights, weights {:?}",
        config.name,
        path.display(),
        config.total_evaluations(),
        weights
    );
    execute(&mut store, &lock, id, &config)
}

fn show(a: ShowArgs) -> anyhow::Result<()> {
    let store = Store::open_read_only(a.db.path())?;
    let report = survey_report(&store, a.id)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    print_report(&report);
    Ok(())
}

fn opt(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.4e}")).unwrap_or("-".into())
}

fn print_report(r: &SurveyReport) {
    let s = &r.statistics;
    println!("survey {} '{}'", r.study_id, r.name);
    println!(
        "state        {} ({} designs, K {}, seed {}, track {}, weights {:?})",
        r.state, r.design_count, r.k, r.seed, r.track, r.weights
    );
    println!(
        "flights      {} flown of {}: {} feasible, {} failed; flight time {:.1} s (sum over threads)",
        s.flown, r.design_count, s.feasible, s.failed, s.flight_wall_s
    );
    println!(
        "wall time    created {}, last flight {}",
        r.created_at,
        r.last_flight_at.as_deref().unwrap_or("-")
    );
    println!("within-cluster fraction of the variance (feasible flights):");
    for v in &s.variance {
        println!(
            "  {:<20} {}",
            v.response,
            v.within_cluster_fraction
                .map(|f| format!("{f:.4}"))
                .unwrap_or("-".into())
        );
    }
    println!("main effects: {}", s.main_effects_method);
    print!("  {:<20} {:>6} {:>7}", "response", "n", "R^2");
    for p in &s.main_effects[0].parameters {
        print!(" {:>14}", p.parameter);
    }
    println!();
    for m in &s.main_effects {
        print!(
            "  {:<20} {:>6} {:>7}",
            m.response,
            m.n,
            m.r_squared.map(|v| format!("{v:.4}")).unwrap_or("-".into())
        );
        for p in &m.parameters {
            print!(
                " {:>14}",
                p.src.map(|v| format!("{v:+.4}")).unwrap_or("-".into())
            );
        }
        println!();
    }
    println!("per cluster ({} and {}):", RESPONSES[0], RESPONSES[1]);
    println!(
        "  {:>7} {:>6} {:>5} {:>6} {:>8}  {:>11} {:>11} {:>11} {:>11} {:>11} {:>11}  (same for E)",
        "cluster",
        "rep",
        "size",
        "flown",
        "feasible",
        "rep",
        "mean",
        "std",
        "min",
        "max",
        "mean|d|"
    );
    for c in &s.clusters {
        let mut line = format!(
            "  {:>7} {:>6} {:>5} {:>6} {:>8}",
            c.cluster, c.representative_id, c.size, c.flown, c.feasible
        );
        for o in &c.objectives {
            line.push_str(&format!(
                "  {:>11} {:>11} {:>11} {:>11} {:>11} {:>11}",
                opt(o.representative),
                opt(o.members.map(|m| m.mean)),
                opt(o.members.map(|m| m.std)),
                opt(o.members.map(|m| m.min)),
                opt(o.members.map(|m| m.max)),
                opt(o.mean_abs_deviation_from_representative)
            ));
        }
        println!("{line}");
    }
}
