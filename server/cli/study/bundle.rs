//! `jetcodesign study bundle ID --evaluation E --out FILE.tar`: the hand-off bundle of one
//! evaluation ([`jc_study::bundle`], the same bytes as `GET
//! /api/studies/{id}/evaluations/{eid}/bundle`).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use jc_store::{Store, StoreOptions};

use super::Db;

#[derive(Args)]
pub(super) struct BundleArgs {
    /// Study id.
    id: i64,
    /// Evaluation id (see `study export`).
    #[arg(long)]
    evaluation: i64,
    /// Output file (a tar archive).
    #[arg(long, value_name = "FILE.tar")]
    out: PathBuf,
    #[command(flatten)]
    db: Db,
}

pub(super) fn run(a: BundleArgs) -> anyhow::Result<()> {
    let path = a.db.path();
    if !path.exists() {
        anyhow::bail!("no study database at {}", path.display());
    }
    // Writable: a replay log flown for the bundle is stored, as `study log` does.
    let store = Store::open_writable(&path, false, StoreOptions::default())?;
    let bundle = jc_study::bundle::bundle(&store, a.id, a.evaluation)?;
    jc_design::io::write_atomic(&a.out, &bundle.bytes)
        .with_context(|| format!("cannot write {}", a.out.display()))?;
    println!(
        "wrote the bundle of evaluation {} of study {} ({} files in {}/) to {}{}",
        a.evaluation,
        a.id,
        bundle.members.len(),
        bundle.folder,
        a.out.display(),
        if bundle.log_flown {
            " (its replay log flown again and stored)"
        } else {
            ""
        }
    );
    match &bundle.refly.robust {
        // A robust evaluation's objectives are a statistic of its scenarios' flights.
        Some(r) => {
            println!(
                "re-fly its {} scenarios inside {}/ with the commands of its README (the {} of \
                 them is the stored objectives){}",
                r.scenarios.len(),
                bundle.folder,
                r.statistic,
                r.scenarios
                    .first()
                    .map(|s| format!("; scenario 0: {}", s.command_line))
                    .unwrap_or_default()
            );
            println!(
                "the design in the ideal world (no scenario): {}",
                bundle.refly.command_line
            );
        }
        None => println!(
            "re-fly it inside {}/: {}",
            bundle.folder, bundle.refly.command_line
        ),
    }
    Ok(())
}
