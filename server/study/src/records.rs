//! The plain records a study reads from and writes to its database ([`crate::persist`]).

use serde::{Deserialize, Serialize};

use crate::pruning::PrunedBound;

jc_model::named_enum! {
    /// Life cycle of a study (its name is what the database stores).
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum StudyState("study state") {
        /// Created, not started yet.
        Queued = "queued",
        /// A runner is (or was, if it was killed) working on it.
        Running = "running",
        /// Stopped on request; resumable.
        Stopped = "stopped",
        /// Every generation closed, or its stop rule finished it early (the study's
        /// `finish_reason` says so).
        Finished = "finished",
        /// The runner hit an error (recorded in the study's `error`); resumable.
        Failed = "failed",
    }
}

/// A design set to record: its DoE settings (JSON) and content hash.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewDesignSet {
    pub settings_json: String,
    pub design_count: usize,
    pub content_hash: String,
}

/// A clustering to record: settings (JSON), content hash and the representatives (JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewClustering {
    pub settings_json: String,
    pub cluster_count: usize,
    pub content_hash: String,
    pub representatives_json: String,
}

/// A stored clustering with the design set it clusters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClusteringRow {
    pub id: i64,
    pub design_set_id: i64,
    pub design_settings_json: String,
    pub design_count: usize,
    pub design_hash: String,
    pub settings_json: String,
    pub cluster_count: usize,
    pub content_hash: String,
    pub representatives_json: String,
}

/// A study to create (state `queued`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewStudy {
    pub name: String,
    pub preset: String,
    /// The full study configuration (JSON).
    pub config_json: String,
    pub seed: u64,
    pub population_size: usize,
    pub generations: usize,
    /// The robot's record (JSON, `jc_design::RobotRecord`).
    pub robot_json: String,
}

/// A stored study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyRow {
    pub id: i64,
    pub name: String,
    pub preset: String,
    pub config_json: String,
    pub seed: u64,
    pub state: StudyState,
    pub stop_requested: bool,
    pub clustering_id: i64,
    pub population_size: usize,
    pub generations: usize,
    /// Hypervolume reference point (MSE_total m², E J), once fixed.
    pub reference_point: Option<[f64; 2]>,
    /// Process id of the runner that last set the state to running.
    pub runner_pid: Option<u32>,
    pub error: Option<String>,
    /// UTC, ISO 8601.
    pub created_at: String,
    /// UTC, ISO 8601.
    pub updated_at: String,
    /// The robot's record (JSON, `jc_design::RobotRecord`); `None` for a study created before
    /// robots were recorded, which co-designs the built-in iRonCub-Mk3.
    pub robot_json: Option<String>,
    /// Why a finished study finished before its last generation (its stop rule fired,
    /// [`crate::stall`]); `None` for every other study.
    pub finish_reason: Option<String>,
    /// The user's free-text note ([`crate::note`]); empty when none.
    pub note: String,
}

impl StudyRow {
    /// Evaluations of a complete study: the initial population plus one offspring batch per generation.
    pub fn total_evaluations(&self) -> usize {
        self.population_size * (self.generations + 1)
    }
}

/// A finished evaluation to record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewEvaluation {
    pub study_id: i64,
    /// 0 = the initial population, g = the offspring bred from generation g − 1.
    pub generation: u64,
    /// Position in its generation's genome list.
    pub index: usize,
    /// The genome (JSON), exactly as the optimiser produced it.
    pub genes_json: String,
    pub design_id: u32,
    pub cluster: usize,
    /// The 8 weight multipliers flown.
    pub weights: [f64; 8],
    /// (MSE_total m², E J) of a feasible evaluation; `None` for a failed one.
    pub objectives: Option<[f64; 2]>,
    /// 0 for a feasible evaluation, > 0 for an infeasible or pruned one.
    pub violation: f64,
    pub diagnostics_json: String,
    pub wall_s: f64,
    /// A flight stopped because it could not survive selection: its lower bounds and flown
    /// time (then `objectives` is `None` and `violation` the unflown fraction of the track).
    pub pruned: Option<PrunedBound>,
    /// A robust evaluation's scenarios in index order (stored with it); empty otherwise.
    pub scenarios: Vec<crate::robust::ScenarioRecord>,
}

impl NewEvaluation {
    /// Checks the feasibility, objectives and violation agree; `Err` names the problem.
    pub fn check(&self) -> Result<(), String> {
        if let Some(p) = &self.pruned {
            p.check()?;
            if self.objectives.is_some() {
                return Err(format!(
                    "a pruned evaluation has no objectives (got {:?})",
                    self.objectives
                ));
            }
        }
        match self.objectives {
            Some(o) => {
                if !o.iter().all(|v| v.is_finite()) {
                    return Err(format!("feasible objectives {o:?} must be finite"));
                }
                if self.violation != 0.0 {
                    return Err(format!(
                        "feasible evaluation has violation {} (must be 0)",
                        self.violation
                    ));
                }
            }
            None => {
                if !(self.violation.is_finite() && self.violation > 0.0) {
                    return Err(format!(
                        "infeasible evaluation has violation {} (must be finite and > 0)",
                        self.violation
                    ));
                }
            }
        }
        if !self.weights.iter().all(|w| w.is_finite() && *w > 0.0) {
            return Err(format!("weights {:?} must be finite and > 0", self.weights));
        }
        if !(self.wall_s.is_finite() && self.wall_s >= 0.0) {
            return Err(format!(
                "wall time {} s must be finite and >= 0",
                self.wall_s
            ));
        }
        Ok(())
    }
}

/// A stored evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluationRow {
    pub id: i64,
    pub study_id: i64,
    pub generation: u64,
    pub index: usize,
    pub genes_json: String,
    pub design_id: u32,
    pub cluster: usize,
    pub weights: [f64; 8],
    pub objectives: Option<[f64; 2]>,
    pub feasible: bool,
    pub violation: f64,
    pub diagnostics_json: String,
    pub wall_s: f64,
    /// UTC, ISO 8601.
    pub finished_at: String,
    /// Set for a pruned evaluation (see [`NewEvaluation::pruned`]).
    pub pruned: Option<PrunedBound>,
    /// A robust evaluation's scenarios by index ([`NewEvaluation::scenarios`]); empty otherwise.
    pub scenarios: Vec<crate::robust::ScenarioRecord>,
}

/// One member of a closed generation's population.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PopulationMember {
    pub evaluation_id: i64,
    pub genes: serde_json::Value,
}

/// A closed generation to record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewGeneration {
    pub study_id: i64,
    pub generation: u64,
    /// The surviving population, best first.
    pub population: Vec<PopulationMember>,
    /// Where the next generation's randomness comes from.
    pub rng: serde_json::Value,
    pub hypervolume: f64,
    /// Feasible non-dominated members of the population.
    pub front_size: usize,
}

/// A stored generation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GenerationRow {
    pub study_id: i64,
    pub generation: u64,
    pub population: Vec<PopulationMember>,
    pub rng: serde_json::Value,
    pub hypervolume: f64,
    pub front_size: usize,
    /// UTC, ISO 8601.
    pub closed_at: String,
}

/// How far a study has come.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyProgress {
    /// Evaluations stored.
    pub evaluations: usize,
    /// Generations closed (0 = none).
    pub generations_closed: usize,
    /// Hypervolume of the last closed generation.
    pub hypervolume: Option<f64>,
}

/// Which executor a study's evaluations run on, with its options (JSON).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ExecutorRow {
    /// `local` or `slurm`.
    pub kind: String,
    pub settings_json: String,
}

jc_model::named_enum! {
    /// Life cycle of one chunk of a generation (one Slurm array task; its name is what the
    /// database stores).
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum SlurmTaskState("Slurm task state") {
        /// Defined (batch file written), not submitted yet.
        New = "new",
        /// Submitted, waiting for resources.
        Pending = "pending",
        /// Running on a node.
        Running = "running",
        /// Its results are stored.
        Ingested = "ingested",
        /// Ended without a results file (failed, timed out, cancelled by someone else, …).
        Failed = "failed",
        /// Cancelled because the study was stopped; re-submitted on resume.
        Cancelled = "cancelled",
        /// Slurm no longer knows the task and it left no results file.
        Lost = "lost",
    }
}

impl SlurmTaskState {
    /// Whether the task has been submitted and may still produce results.
    pub fn in_flight(self) -> bool {
        matches!(self, Self::Pending | Self::Running)
    }
}

/// A stored chunk of a generation: the evaluations it runs and what became of its task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SlurmTaskRow {
    pub study_id: i64,
    pub generation: u64,
    /// Also the task's array index.
    pub chunk: u32,
    /// Evaluation indices within the generation.
    pub indices: Vec<usize>,
    /// The job array of the latest submission.
    pub job_id: Option<String>,
    pub state: SlurmTaskState,
    /// The last state Slurm reported (`PENDING`, `RUNNING`, `COMPLETED`, `FAILED`, …).
    pub slurm_state: Option<String>,
    pub submissions: u32,
    pub failures: u32,
    pub updated_at: String,
}

/// A campaign to record: the studies presets × seeds on one design seed, with the overrides
/// every study shares ([`crate::campaign`]), and the ids of its studies (preset-major order).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewCampaign {
    pub name: String,
    /// Preset names, in the order given.
    pub presets: Vec<String>,
    /// NSGA-II seeds, in the order given.
    pub seeds: Vec<u64>,
    pub design_seed: u64,
    /// The overrides every study of the campaign shares (a JSON object; keys as the API's).
    pub overrides_json: String,
    /// One study per (preset, seed), preset-major: study k has preset k / seeds and seed k % seeds.
    pub study_ids: Vec<i64>,
}

/// A stored campaign. `study_ids` holds the studies still stored (a deleted study leaves its
/// campaign), in the campaign's order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignRow {
    pub id: i64,
    pub name: String,
    pub presets: Vec<String>,
    pub seeds: Vec<u64>,
    pub design_seed: u64,
    pub overrides_json: String,
    pub study_ids: Vec<i64>,
    /// UTC, ISO 8601.
    pub created_at: String,
}

/// What identifies a stored stress test: the evaluation, the scenario set by its SHA-256, the
/// draw (count, seed), CVaR α, and the plant jet its scenarios flew (`lab-nn` with the
/// network's SHA-256, or `polynomial`), so a result is only ever answered for the same flights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StressKey {
    pub study_id: i64,
    pub evaluation_id: i64,
    pub set_sha256: String,
    pub scenario_count: usize,
    pub scenario_seed: u64,
    pub alpha: f64,
    /// `JetResolution::flown`: `polynomial` or `lab-nn`.
    pub jet_flown: String,
    /// The SHA-256 of the `lab-nn` network flown; `None` for the polynomial jet.
    pub jet_network_sha256: Option<String>,
}

/// A finished stress test to record (`jc_study::scenarios::stored` builds it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewStressResult {
    pub key: StressKey,
    /// The set's name as the result names it.
    pub set_name: String,
    /// The set's TOML text, whose canonical form hashes to `key.set_sha256`.
    pub set_toml: String,
    /// `JetResolution::asked`: the plant jet the set asks for.
    pub jet_asked: String,
    /// Where the `lab-nn` network flown was read from (with `key.jet_network_sha256`).
    pub jet_network_path: Option<String>,
    /// `JetResolution::note`: why the flown jet is not the one asked for.
    pub jet_note: Option<String>,
    /// The result as the API returns it (`jc_study::scenarios::stored::StressResult`).
    pub result_json: String,
}

/// A stored stress test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StressResultRow {
    pub id: i64,
    pub stored: NewStressResult,
    /// UTC, ISO 8601.
    pub created_at: String,
}
