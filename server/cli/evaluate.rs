//! `jetcodesign evaluate`: flies a batch of (design, weights, track, settings) requests on all
//! cores and writes objectives and diagnostics in input order — the worker a cluster job calls.
//! File formats: `jc_study::protocol`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use clap::Args;
use jc_study::protocol::{EvaluationOutput, evaluate_batch, parse_batch};

use crate::robot::RobotArgs;

#[derive(Args)]
pub struct EvaluateArgs {
    /// Batch of requests (JSON: an array, or {"requests": [...]}).
    #[arg(long)]
    batch: PathBuf,
    /// Results file (JSON, written atomically).
    #[arg(long)]
    out: PathBuf,
    /// Worker threads (default: one per core).
    #[arg(long)]
    threads: Option<usize>,
    #[command(flatten)]
    robot: RobotArgs,
    /// A study's robot record (JSON, written by the Slurm executor): the robot is rebuilt from
    /// it and every file checked against its SHA-256 (instead of --model/--package-root/--variation).
    #[arg(long, conflicts_with_all = ["model", "package_root", "variation"])]
    robot_record: Option<PathBuf>,
}

/// Runs `evaluate`.
pub fn run(args: EvaluateArgs) -> anyhow::Result<()> {
    if args.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    let text = std::fs::read_to_string(&args.batch)
        .with_context(|| format!("cannot read {}", args.batch.display()))?;
    let base_dir = args
        .batch
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let requests = parse_batch(&text, &args.batch.display().to_string(), base_dir)?;
    let bench = match &args.robot_record {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            let record: jc_design::RobotRecord = serde_json::from_str(&text)
                .with_context(|| format!("{} is not a robot record", path.display()))?;
            jc_design::Workbench::from_record(&record)
                .with_context(|| format!("the robot of {}", path.display()))?
        }
        None => args.robot.workbench()?,
    };
    let started = Instant::now();
    let results = evaluate_batch(bench.base(), bench.spec(), &requests, args.threads)?;
    let wall = started.elapsed().as_secs_f64();
    let text = serde_json::to_string_pretty(&EvaluationOutput {
        results: results.clone(),
    })?;
    jc_design::io::write_atomic(&args.out, text.as_bytes())
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    let feasible = results
        .iter()
        .filter(|r| {
            r.diagnostics
                .as_ref()
                .is_some_and(|d| d.diagnostics.feasible)
        })
        .count();
    let errors = results.iter().filter(|r| r.error.is_some()).count();
    println!(
        "evaluated {} requests in {wall:.2} s on {} threads: {feasible} feasible, {} infeasible, {errors} could not start",
        results.len(),
        args.threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        results.len() - feasible - errors
    );
    println!("wrote {}", args.out.display());
    Ok(())
}
