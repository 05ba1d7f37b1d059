//! The `jetcodesign` command line: parses arguments and calls the library.

use clap::{Parser, Subcommand};

/// CAD-driven co-design of jet-powered flying humanoids.
#[derive(Parser)]
#[command(name = "jetcodesign", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {}
}
