//! `jetcodesign designs …`: sample the design space (DoE), cluster it, or both in one go.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::{Args, Subcommand};
use jc_design::io::{read_design_set, write_clustering, write_design_set};
use jc_design::{ClusterSettings, Clustering, DesignSet, DoeSettings, Format, Generation, cluster};

use crate::robot::RobotArgs;

/// Design-space commands: DoE sampling and K-means clustering.
#[derive(Args)]
pub struct DesignsArgs {
    #[command(subcommand)]
    command: DesignsCommand,
}

#[derive(Subcommand)]
enum DesignsCommand {
    /// Sample N designs of the robot (default: the built-in iRonCub-Mk3) by a balanced Latin
    /// hypercube on the grid.
    Generate(GenerateArgs),
    /// Cluster a design file with K-means and report each cluster's representative and spread.
    Cluster(ClusterArgs),
    /// Generate and cluster in one go, writing designs.json and clusters.json to a directory.
    Run(RunArgs),
}

#[derive(Args)]
struct GenerateArgs {
    #[command(flatten)]
    robot: RobotArgs,
    /// Number of designs.
    #[arg(long, default_value_t = jc_design::doe::DEFAULT_COUNT)]
    count: usize,
    /// Seed of the sampling (same base model, count and seed → same designs and ids).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output design file.
    #[arg(long)]
    out: PathBuf,
    /// Output format, json or csv (default: from the extension of --out, else json).
    #[arg(long)]
    format: Option<Format>,
}

#[derive(Args)]
struct ClusterArgs {
    #[command(flatten)]
    robot: RobotArgs,
    /// Design file to cluster (JSON or CSV).
    #[arg(long)]
    designs: PathBuf,
    /// Number of clusters (presets in the paper: 50, 100, 250).
    #[arg(long, default_value_t = jc_design::cluster::DEFAULT_K)]
    k: usize,
    /// Seed of the k-means++ restarts.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Number of k-means++ restarts; the lowest inertia is kept.
    #[arg(long, default_value_t = jc_design::cluster::DEFAULT_RESTARTS)]
    restarts: usize,
    /// Output cluster file.
    #[arg(long)]
    out: PathBuf,
    /// Output format, json or csv (default: from the extension of --out, else json).
    #[arg(long)]
    format: Option<Format>,
}

#[derive(Args)]
struct RunArgs {
    #[command(flatten)]
    robot: RobotArgs,
    /// Number of designs.
    #[arg(long, default_value_t = jc_design::doe::DEFAULT_COUNT)]
    count: usize,
    /// Number of clusters.
    #[arg(long, default_value_t = jc_design::cluster::DEFAULT_K)]
    k: usize,
    /// Seed of both the sampling and the clustering.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Directory that receives designs.json and clusters.json (created if missing).
    #[arg(long, default_value = ".")]
    out_dir: PathBuf,
}

/// Runs a `designs` subcommand.
pub fn run(args: DesignsArgs) -> anyhow::Result<()> {
    match args.command {
        DesignsCommand::Generate(a) => {
            let format = output_format(&a.out, a.format);
            let set = sample(&a.robot, a.count, a.seed)?;
            write_design_set(&a.out, &set, format)?;
            print_generation(&set);
            println!(
                "wrote {} designs to {} ({format})",
                set.designs.len(),
                a.out.display()
            );
        }
        DesignsCommand::Cluster(a) => {
            let format = output_format(&a.out, a.format);
            // The designs are parameter vectors, clustered whatever the robot; building it
            // still checks the option group as every design command does.
            a.robot.workbench()?;
            let set = read_design_set(&a.designs)?;
            let settings = ClusterSettings {
                restarts: a.restarts,
                ..ClusterSettings::new(a.k, a.seed)
            };
            let clustering = cluster(&set.designs, &settings)?;
            write_clustering(&a.out, &clustering, format)?;
            print_clustering(&clustering);
            println!(
                "wrote {} clusters to {} ({format})",
                clustering.clusters.len(),
                a.out.display()
            );
        }
        DesignsCommand::Run(a) => {
            // Check everything that can fail cheaply before the (long) sampling starts.
            if a.k == 0 || a.k > a.count {
                bail!("--k {} must be between 1 and --count {}", a.k, a.count);
            }
            std::fs::create_dir_all(&a.out_dir).with_context(|| {
                format!("cannot create output directory {}", a.out_dir.display())
            })?;
            let designs_path = a.out_dir.join("designs.json");
            let clusters_path = a.out_dir.join("clusters.json");
            let set = sample(&a.robot, a.count, a.seed)?;
            let clustering = cluster(&set.designs, &ClusterSettings::new(a.k, a.seed))?;
            write_design_set(&designs_path, &set, Format::Json)?;
            write_clustering(&clusters_path, &clustering, Format::Json)?;
            print_generation(&set);
            println!();
            print_clustering(&clustering);
            println!();
            println!(
                "wrote {} designs to {}",
                set.designs.len(),
                designs_path.display()
            );
            println!(
                "wrote {} clusters to {}",
                clustering.clusters.len(),
                clusters_path.display()
            );
        }
    }
    Ok(())
}

fn output_format(out: &Path, format: Option<Format>) -> Format {
    format
        .or_else(|| Format::from_extension(out))
        .unwrap_or_default()
}

/// The DoE of the chosen robot: infeasible designs are those failing the structural and
/// assembly screening, and the report carries the realised mass range.
fn sample(robot: &RobotArgs, count: usize, seed: u64) -> anyhow::Result<DesignSet> {
    let settings = DoeSettings::new(count, seed);
    let (designs, report) = robot.workbench()?.sample(&settings)?;
    Ok(DesignSet {
        generation: Some(Generation { settings, report }),
        designs,
    })
}

fn print_generation(set: &DesignSet) {
    if let Some(g) = &set.generation {
        println!("{}", g.report);
    }
}

fn print_clustering(clustering: &Clustering) {
    println!("{clustering}");
}
