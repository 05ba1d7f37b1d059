//! `jetcodesign sim`: an open-loop plant run from the airborne trim with fixed thrusts and joint
//! targets; prints the initial and final pose of `root_link` and the joint angles.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use jc_flight::{SimSettings, parse_joint_targets, parse_thrusts, simulate};

use crate::model::{Source, pick};

#[derive(Args)]
pub struct SimArgs {
    #[command(flatten)]
    source: Source,
    /// Simulated time (s).
    #[arg(long, allow_negative_numbers = true)]
    duration: f64,
    /// Thrusts held fixed `T1,T2,T3,T4` (N; l_arm, r_arm, chest_l, chest_r); default: the trim's.
    #[arg(long, allow_negative_numbers = true)]
    thrusts: Option<String>,
    /// Joint targets `NAME=RAD,...` replacing the home posture's.
    #[arg(long, allow_negative_numbers = true)]
    joint_targets: Option<String>,
    /// Write the replay log (JSON, 50 Hz) to this file.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// Runs `sim`.
pub fn run(args: SimArgs) -> anyhow::Result<()> {
    let settings = SimSettings {
        duration_s: args.duration,
        thrusts_n: args.thrusts.as_deref().map(parse_thrusts).transpose()?,
        joint_targets_rad: args
            .joint_targets
            .as_deref()
            .map(parse_joint_targets)
            .transpose()?
            .unwrap_or_default(),
        log_rate_hz: args.log.as_ref().map(|_| 50.0),
    };
    let picked = pick(&args.source)?;
    let robot = picked.realise()?;
    let label = picked.label;
    let result = simulate(&robot, &settings)?;
    if let (Some(path), Some(log)) = (&args.log, &result.log) {
        let text = serde_json::to_string(log)?;
        jc_design::io::write_atomic(path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&result)?);
        return Ok(());
    }
    println!(
        "design {label}: {:.3} s open loop",
        result.final_state.time_s
    );
    println!(
        "thrusts (N)     {}",
        result
            .thrusts_n
            .iter()
            .map(|t| format!("{t:.2}"))
            .collect::<Vec<_>>()
            .join(" / ")
    );
    for (name, s) in [("initial", &result.initial), ("final", &result.final_state)] {
        let p = s.base_position_m;
        let q = s.base_quat_wxyz;
        println!(
            "{name:<8} root_link at ({:.4}, {:.4}, {:.4}) m, quaternion wxyz ({:.5}, {:.5}, {:.5}, {:.5})",
            p[0], p[1], p[2], q[0], q[1], q[2], q[3]
        );
    }
    println!("joint angles (rad)  initial -> final");
    for (name, q0) in &result.initial.joint_positions_rad {
        let q1 = result.final_state.joint_positions_rad[name];
        println!("  {name:<22} {q0:>9.5} -> {q1:>9.5}");
    }
    Ok(())
}
