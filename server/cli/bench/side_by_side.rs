//! The yardstick of `bench flight`: our physics alone and MuJoCo's bare physics on the same design
//! for the flight's duration, next to our whole closed-loop flight.
//!
//! Our physics alone is the plant run open loop from the airborne trim with the trim thrusts and
//! the home posture held (`jc_flight::simulate`, as `jetcodesign sim`). MuJoCo steps the MJCF
//! that `model export` writes for the same design, from the same initial state with the same
//! fixed controls, at 1 ms with contacts off, inside MuJoCo (scripts/mujoco-bench.py, embedded
//! here so that the binary needs no source tree). Each repetition runs the three one after the
//! other, so the load of a shared machine falls on all of them alike; medians and ratios are what
//! is reported, in wall time and in CPU time (this thread's, MuJoCo's process time), which a
//! loaded machine disturbs far less.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, bail};
use jc_flight::{SimResult, SimSettings, simulate};
use jc_model::Robot;
use jc_model::export::mjcf::write_mjcf;
use serde::Serialize;
use serde_json::{Value, json};

const HELPER: &str = include_str!("../../../scripts/mujoco-bench.py");

/// MuJoCo's side, once per bench run.
pub struct Mujoco {
    dir: PathBuf,
    xml: PathBuf,
    helper: PathBuf,
    version: Option<String>,
}

/// Whether MuJoCo can be run here, and the exported model if so.
pub enum MujocoSide {
    Ready(Mujoco),
    /// Why not (e.g. "MuJoCo not installed").
    Missing(String),
}

/// One MuJoCo repetition.
pub struct MujocoRun {
    pub wall_s: f64,
    pub cpu_s: f64,
    pub steps: u64,
    /// 1000-step chunks that ended with an active constraint (joint limits; contacts are off).
    pub constrained_chunks: u64,
}

/// The figures of the side-by-side comparison (medians over the repetitions).
#[derive(Serialize)]
pub struct SideBySideFigures {
    pub reps: usize,
    pub duration_s: f64,
    pub steps: u64,
    pub flight_median_s: f64,
    pub flight_cpu_median_s: f64,
    pub physics_median_s: f64,
    pub physics_cpu_median_s: f64,
    pub physics_step_us: f64,
    pub mujoco_version: Option<String>,
    pub mujoco_median_s: Option<f64>,
    pub mujoco_cpu_median_s: Option<f64>,
    pub mujoco_step_us: Option<f64>,
    pub mujoco_constrained_chunks: Option<u64>,
    /// Why MuJoCo was not run.
    pub mujoco_missing: Option<String>,
    /// Our whole closed-loop flight over MuJoCo's bare physics for the same duration.
    pub flight_over_mujoco: Option<f64>,
    /// The same in CPU time.
    pub flight_over_mujoco_cpu: Option<f64>,
    /// Our physics step over MuJoCo's.
    pub physics_step_over_mujoco: Option<f64>,
    /// The same in CPU time.
    pub physics_step_over_mujoco_cpu: Option<f64>,
}

impl MujocoSide {
    /// Checks for `python3` with `mujoco` and exports `robot`'s MJCF into a fresh directory.
    pub fn prepare(robot: &Robot) -> anyhow::Result<Self> {
        let probe = Command::new("python3")
            .args(["-c", "import mujoco; print(mujoco.__version__)"])
            .output();
        let version = match probe {
            Ok(out) if out.status.success() => {
                Some(String::from_utf8_lossy(&out.stdout).trim().to_string())
            }
            Ok(_) => return Ok(Self::Missing("MuJoCo not installed".into())),
            Err(e) => {
                return Ok(Self::Missing(format!(
                    "MuJoCo not installed (cannot run python3: {e})"
                )));
            }
        };
        let dir = std::env::temp_dir().join(format!("jetcodesign-bench-{}", std::process::id()));
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let xml = write_mjcf(robot, &dir.join("mjcf"))?;
        let helper = dir.join("mujoco-bench.py");
        std::fs::write(&helper, HELPER)
            .with_context(|| format!("cannot write {}", helper.display()))?;
        Ok(Self::Ready(Mujoco {
            dir,
            xml,
            helper,
            version,
        }))
    }
}

impl Mujoco {
    /// Steps the exported MJCF from `ours.initial` with `ours`'s held controls for `ours`'s duration.
    pub fn run(&self, ours: &SimResult, robot: &Robot) -> anyhow::Result<MujocoRun> {
        let mut ctrl: BTreeMap<String, f64> = ours
            .joint_targets_rad
            .iter()
            .map(|(j, &q)| (format!("{j}_motor"), q))
            .collect();
        for (jet, &t) in robot.jets.iter().zip(&ours.thrusts_n) {
            ctrl.insert(jet.clone(), t);
        }
        let run = json!({
            "duration_s": ours.final_state.time_s - ours.initial.time_s,
            "timestep": jc_flight::PHYSICS_DT_S,
            "reps": 1,
            "base_position_m": ours.initial.base_position_m,
            "base_quat_wxyz": ours.initial.base_quat_wxyz,
            "joint_positions_rad": ours.initial.joint_positions_rad,
            "ctrl": ctrl,
        });
        let run_file = self.dir.join("run.json");
        std::fs::write(&run_file, run.to_string())
            .with_context(|| format!("cannot write {}", run_file.display()))?;
        let out = Command::new("python3")
            .arg(&self.helper)
            .arg(&self.xml)
            .arg(&run_file)
            .output()
            .context("cannot run python3 for the MuJoCo benchmark")?;
        if !out.status.success() {
            bail!(
                "the MuJoCo benchmark failed ({}): {}",
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            );
        }
        let v: Value =
            serde_json::from_slice(&out.stdout).context("the MuJoCo benchmark printed no JSON")?;
        let field = |name: &str| {
            v[name]
                .as_f64()
                .with_context(|| format!("the MuJoCo benchmark's output has no '{name}'"))
        };
        let cpu_s = v["cpu_s"][0]
            .as_f64()
            .context("the MuJoCo benchmark's output has no 'cpu_s'")?;
        Ok(MujocoRun {
            wall_s: field("median_wall_s")?,
            cpu_s,
            steps: field("steps")? as u64,
            constrained_chunks: field("chunks_with_constraints")? as u64,
        })
    }

    pub fn version(&self) -> Option<&str> {
        self.version.as_deref()
    }
}

impl Drop for Mujoco {
    fn drop(&mut self) {
        // Best effort: a leftover temporary directory is harmless.
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// Wall and CPU time of one run.
#[derive(Debug, Clone, Copy)]
pub struct Timed {
    pub wall_s: f64,
    pub cpu_s: f64,
}

/// Runs `f`, timing it in wall time and in this thread's CPU time.
pub fn timed<T>(f: impl FnOnce() -> T) -> (Timed, T) {
    let (wall, cpu) = (Instant::now(), thread_cpu_s());
    let out = f();
    let t = Timed {
        wall_s: wall.elapsed().as_secs_f64(),
        cpu_s: thread_cpu_s() - cpu,
    };
    (t, out)
}

/// CPU time of the calling thread (s).
fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec into the valid pointer it is given.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// Our plant alone for `duration_s`: open loop from the trim with its controls held.
pub fn our_physics(robot: &Robot, duration_s: f64) -> anyhow::Result<(Timed, SimResult)> {
    let (t, result) = timed(|| {
        simulate(
            robot,
            &SimSettings {
                duration_s,
                ..Default::default()
            },
        )
    });
    Ok((t, result?))
}

/// The median of a non-empty list.
pub fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Prints the comparison.
pub fn print(f: &SideBySideFigures, track: &str) {
    println!(
        "side by side on {track} ({:.1} s, median of {}, interleaved):",
        f.duration_s, f.reps
    );
    println!(
        "  {:<34} {:>8} {:>8} {:>9}",
        "", "wall s", "CPU s", "µs/step"
    );
    println!(
        "  {:<34} {:>8.2} {:>8.2}",
        "our closed loop (MPC + physics)", f.flight_median_s, f.flight_cpu_median_s
    );
    println!(
        "  {:<34} {:>8.2} {:>8.2} {:>9.2}",
        "our physics alone (open loop)",
        f.physics_median_s,
        f.physics_cpu_median_s,
        f.physics_step_us
    );
    match (&f.mujoco_missing, f.mujoco_median_s, f.mujoco_step_us) {
        (None, Some(s), Some(us)) => {
            let label = format!(
                "MuJoCo {} bare physics",
                f.mujoco_version.as_deref().unwrap_or("?")
            );
            println!(
                "  {label:<34} {s:>8.2} {:>8.2} {us:>9.2}",
                f.mujoco_cpu_median_s.unwrap_or(f64::NAN)
            );
            println!(
                "  (MuJoCo: the exported MJCF, 1 ms, Euler, contacts off; {} of {} 1000-step chunks ended with a joint limit active)",
                f.mujoco_constrained_chunks.unwrap_or(0),
                f.steps.div_ceil(1000),
            );
            let x = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.2}×"));
            println!(
                "  closed loop / MuJoCo: {} wall, {} CPU;  physics step / MuJoCo step: {} wall, {} CPU",
                x(f.flight_over_mujoco),
                x(f.flight_over_mujoco_cpu),
                x(f.physics_step_over_mujoco),
                x(f.physics_step_over_mujoco_cpu)
            );
        }
        _ => println!(
            "  MuJoCo: {}",
            f.mujoco_missing.as_deref().unwrap_or("no result")
        ),
    }
}
