//! The `jetcodesign` command line: parses arguments and calls the library.

mod designs;
mod fly;
mod model;

use clap::{Parser, Subcommand};

/// CAD-driven co-design of jet-powered flying humanoids.
#[derive(Parser)]
#[command(name = "jetcodesign", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Sample the design space (DoE), cluster it, or both.
    Designs(designs::DesignsArgs),
    /// Inspect or export one design's robot model.
    Model(model::ModelArgs),
    /// Fly one design with the MPC along a track and print the objectives.
    Fly(fly::FlyArgs),
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Designs(args) => designs::run(args),
        Command::Model(args) => model::run(args),
        Command::Fly(args) => fly::run(args),
    }
}
