//! `jetcodesign study pick ID --method knee|compromise|pseudo-weights`: one design on a study's
//! front ([`jc_study::pick`], the same report as `GET /api/studies/{id}/pick`).

use clap::Args;
use jc_flight::mpc::weights::WEIGHT_NAMES;
use jc_store::Store;
use jc_study::StudyError;
use jc_study::pick::{PickMethod, PickReport, parse_weights, pick};

use super::Db;

#[derive(Args)]
pub(super) struct PickArgs {
    /// Study id.
    id: i64,
    /// `knee` (the high trade-off points), `compromise` (compromise programming: the smallest
    /// achievement scalarising function on the front normalised by its ideal and nadir) or
    /// `pseudo-weights` (the point whose pseudo-weights are nearest the weights).
    #[arg(long)]
    method: PickMethod,
    /// Weights of MSE_total and E for compromise and pseudo-weights, each finite and >= 0, not
    /// both 0; scaled to sum 1 [default: 0.5,0.5].
    #[arg(long, value_name = "W1,W2", allow_hyphen_values = true)]
    weights: Option<String>,
    /// Print JSON (the API's `pick` answer).
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    db: Db,
}

pub(super) fn run(a: PickArgs) -> anyhow::Result<()> {
    // The flag's own name in every complaint about its value.
    let flag = |e: StudyError| match e {
        StudyError::Setting {
            field: "weights",
            value,
            reason,
        } => anyhow::anyhow!("--weights {value}: {reason}"),
        e => e.into(),
    };
    let weights = a
        .weights
        .as_deref()
        .map(parse_weights)
        .transpose()
        .map_err(flag)?;
    let store = Store::open_read_only(a.db.path())?;
    let report = pick(&store, a.id, a.method, weights.as_deref()).map_err(flag)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_report(&report);
    }
    Ok(())
}

fn describe(r: &PickReport) -> String {
    let w = r
        .weights
        .as_ref()
        .map(|w| format!(", weights MSE_total {:.3}, E {:.3}", w[0], w[1]))
        .unwrap_or_default();
    match r.method {
        PickMethod::Knee => "high trade-off points (knees)".to_string(),
        PickMethod::Compromise => format!(
            "compromise programming (ASF on the front normalised by its ideal and nadir){w}"
        ),
        PickMethod::PseudoWeights => format!("pseudo-weights nearest the weights{w}"),
    }
}

fn print_report(r: &PickReport) {
    println!(
        "study {}, front of {} point{}: {}",
        r.study_id,
        r.front.len(),
        if r.front.len() == 1 { "" } else { "s" },
        describe(r)
    );
    if let Some(message) = &r.message {
        println!("{message}");
    }
    for (v, p) in r.picked.iter().filter_map(|v| {
        Some((
            v,
            r.front
                .iter()
                .find(|p| p.evaluation_id == v.evaluation_id)?,
        ))
    }) {
        println!();
        println!(
            "picked evaluation {} (generation {}, index {}): design {} (representative of cluster {})",
            v.evaluation_id, v.generation, v.index, v.design_id, v.cluster
        );
        println!(
            "  MPC weights  {}",
            WEIGHT_NAMES
                .iter()
                .map(|n| format!("{n} {:.4}", v.weights[*n]))
                .collect::<Vec<_>>()
                .join("  ")
        );
        println!(
            "  objectives   MSE_total {:.6e} m², E {:.4} J",
            p.mse_total_m2, p.energy_j
        );
        println!(
            "  pseudo-weights MSE_total {:.4}, E {:.4}{}",
            p.pseudo_weights[0],
            p.pseudo_weights[1],
            p.asf.map(|a| format!("; ASF {a:.6}")).unwrap_or_default()
        );
    }
    if r.front.is_empty() {
        return;
    }
    println!();
    println!(
        "{:>6} {:>6} {:>7} {:>13} {:>11} {:>7} {:>7} {:>11} {:>4} {:>6}",
        "eval",
        "design",
        "cluster",
        "MSE_total_m2",
        "E_J",
        "pw_MSE",
        "pw_E",
        "trade-off",
        "knee",
        "picked"
    );
    for p in &r.front {
        println!(
            "{:>6} {:>6} {:>7} {:>13.6e} {:>11.4} {:>7.4} {:>7.4} {:>11} {:>4} {:>6}",
            p.evaluation_id,
            p.design_id,
            p.cluster,
            p.mse_total_m2,
            p.energy_j,
            p.pseudo_weights[0],
            p.pseudo_weights[1],
            p.tradeoff.map(|t| format!("{t:.4e}")).unwrap_or("-".into()),
            if p.knee { "yes" } else { "" },
            if p.picked { "*" } else { "" }
        );
    }
}
