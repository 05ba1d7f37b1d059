//! Study configuration: the paper's presets (Table II), overrides, validation, and the
//! 9-gene search space.

use std::path::Path;

use jc_design::{ClusterSettings, DoeSettings, ModelSource, Workbench};
use jc_flight::{BUILTIN_TRACKS, FlightOptions, Grid, PHYSICS_DT_S, QpBackend, Track};
use jc_optimize::nsga2::Nsga2Settings;
use jc_optimize::space::{Gene, SearchSpace};
use serde::{Deserialize, Serialize};

use crate::error::StudyError;
use crate::robust::RobustSettings;
use crate::stall::StallRule;

/// Number of designs sampled when not overridden (the paper's 5,000).
pub const DEFAULT_DESIGN_COUNT: usize = jc_design::doe::DEFAULT_COUNT;
/// Seed when not overridden.
pub const DEFAULT_SEED: u64 = 1;
/// Track when not overridden: the lab's gate loop, the paper's evaluation track.
pub const DEFAULT_TRACK: &str = "gates";
/// Clusters of a survey when not overridden (the representatives of paper-100).
pub const DEFAULT_SURVEY_K: usize = 100;
/// MPC period when not overridden (the lab's 200 Hz).
pub const DEFAULT_MPC_PERIOD_S: f64 = 0.005;
/// `base_model` of a study of the built-in iRonCub-Mk3 with its own spec.
pub const BASE_MODEL: &str = "builtin:ironcub-mk3";

/// How `base_model` starts for any other robot (a URDF, or the built-in with its own spec).
pub const RECORDED_MODEL_PREFIX: &str = "recorded:";

/// What `base_model` says for `robot`: [`BASE_MODEL`] for the built-in with its own spec (so
/// built-in studies store the configuration they always did), otherwise the model's file
/// name and the record's content hash (URDF, meshes and spec), which identify the robot
/// wherever its files live.
pub fn base_model_of(robot: &Workbench) -> String {
    let source = robot.source();
    if source.is_builtin() {
        return BASE_MODEL.into();
    }
    let model = match &source.model {
        ModelSource::Builtin => "builtin".to_string(),
        ModelSource::Urdf { path, .. } => path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        ),
    };
    format!(
        "{RECORDED_MODEL_PREFIX}{model} sha256:{}",
        robot.record().sha256
    )
}
/// The hypervolume reference point is this factor times the worst feasible objectives of the
/// first closed population that has feasible members.
pub const REFERENCE_SCALE: f64 = 1.1;

jc_model::named_enum! {
    /// How a study's NSGA-II proceeds.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
    pub enum StudyMode("mode") {
        /// Generation after generation (μ + λ), each one's evaluations finishing before the
        /// next is bred: the paper's NSGA-II.
        #[default]
        Generational = "generational",
        /// Asynchronous (μ + 1): after the initial population, a child is bred and submitted
        /// whenever an evaluation slot frees, and each finished child is integrated at once
        /// ([`crate::runner`]'s steady-state loop).
        SteadyState = "steady-state",
    }
}

impl StudyMode {
    fn is_default(&self) -> bool {
        *self == Self::Generational
    }
}

jc_model::named_enum! {
    /// A preset of the paper's Table II.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum Preset("preset") {
        Paper50 = "paper-50",
        Paper100 = "paper-100",
        Paper250 = "paper-250",
    }
}

impl Preset {
    /// Number of clusters K.
    pub fn k(self) -> usize {
        match self {
            Self::Paper50 => 50,
            Self::Paper100 => 100,
            Self::Paper250 => 250,
        }
    }

    /// The population size the paper reports.
    pub fn paper_population(self) -> usize {
        match self {
            Self::Paper50 => 25,
            Self::Paper100 => 40,
            Self::Paper250 => 100,
        }
    }

    /// The population size used: the paper's, rounded up to even because NSGA-II breeds pairs
    /// (paper-50's 25 becomes 26, so a study never evaluates fewer candidates than the paper).
    pub fn population(self) -> usize {
        self.paper_population().next_multiple_of(2)
    }

    /// Generations after the initial population.
    pub fn generations(self) -> usize {
        60
    }
}

/// Settings a user may change on top of a preset; `None` keeps the preset's value.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    pub name: Option<String>,
    pub k: Option<usize>,
    pub population: Option<usize>,
    pub generations: Option<usize>,
    pub design_count: Option<usize>,
    /// `gates`, `short`, or a track file.
    pub track: Option<String>,
    pub seed: Option<u64>,
    /// Seed of the DoE and the clustering; `None` = the same as `seed`.
    pub design_seed: Option<u64>,
    pub mpc_period_s: Option<f64>,
    pub qp_backend: Option<QpBackend>,
    /// Plant jet and MPC prediction model.
    pub flight_options: Option<FlightOptions>,
    /// Exact pruning of offspring that cannot survive ([`crate::pruning`]); on by default.
    pub pruning: Option<bool>,
    /// Generational (default) or steady-state; steady-state turns pruning off unless it was
    /// asked for (then the configuration is refused).
    pub mode: Option<StudyMode>,
    /// Finish early once the hypervolume stalls ([`crate::stall`]); `None`: run every generation.
    pub stop_when_stalled: Option<StallRule>,
    /// Fly every evaluation on the same scenarios and optimise a statistic of them
    /// ([`crate::robust`]); `None`: one nominal flight per evaluation.
    pub robust: Option<RobustSettings>,
}

/// How the 9 genes map onto a candidate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SearchSettings {
    /// Gene 0, the representative's cluster index: `categorical` (uniform swap at crossover,
    /// random reassignment at mutation; cluster indices carry no order).
    pub representative_gene: String,
    /// Bounds of genes 1–8, log10 of each weight-group multiplier (0 = the lab's weights).
    pub log10_weight_bounds: [f64; 2],
}

impl Default for SearchSettings {
    fn default() -> Self {
        Self {
            representative_gene: "categorical".into(),
            log10_weight_bounds: [-1.0, 1.0],
        }
    }
}

/// Everything that defines a study; stored with it as JSON, so a study resumes with exactly
/// the settings it started with (the track is stored whole, not as a file name).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    pub name: String,
    pub preset: Preset,
    /// Seeds NSGA-II (`nsga2.seed`). The design seed, which seeds the DoE and the clustering,
    /// is `doe.seed` (= `clustering.seed`, see [`StudyConfig::design_seed`]); it equals `seed`
    /// unless the study was created with a design seed of its own.
    pub seed: u64,
    pub base_model: String,
    pub doe: DoeSettings,
    pub clustering: ClusterSettings,
    /// What the user asked for (`gates`, `short` or a file path).
    pub track_source: String,
    pub track: Track,
    pub mpc_period_s: f64,
    pub qp_backend: QpBackend,
    /// Plant jet and MPC prediction model every flight of the study (and its replays) uses;
    /// studies stored before the option existed read back as the defaults they were flown with.
    #[serde(default)]
    pub flight_options: FlightOptions,
    pub search: SearchSettings,
    pub nsga2: Nsga2Settings,
    /// See [`REFERENCE_SCALE`].
    pub reference_scale: f64,
    /// Stop offspring flights that cannot survive selection ([`crate::pruning`]). Absent from
    /// studies created before pruning existed (and written only when on), so those resume
    /// without it, to the rows they already have.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub pruning: bool,
    /// Set for a design survey ([`crate::survey`]): every design of the DoE flown once with
    /// these weights, no NSGA-II. Absent from (and never written for) co-design studies, so
    /// their stored configurations read back identical.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub survey: Option<SurveySettings>,
    /// Generational or steady-state; absent (generational) from every study created before
    /// the mode existed, and written only when steady-state, so those read back identical.
    #[serde(default, skip_serializing_if = "StudyMode::is_default")]
    pub mode: StudyMode,
    /// The stop rule ([`crate::stall`]): finish early once the hypervolume stalls. Absent
    /// (every generation runs) unless one was asked for, so other configurations read back
    /// identical; `study resume` and the dashboard's resume honour it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_when_stalled: Option<StallRule>,
    /// A robust study ([`crate::robust`]): every evaluation flies the same scenarios. Absent
    /// (one nominal flight per evaluation) unless asked for, so other configurations read back
    /// identical; `study resume` honours it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust: Option<RobustSettings>,
}

/// What makes a study a design survey: one generation holding every design of the DoE in id
/// order, each flown once with `weights` (preset, NSGA-II and search settings unused).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurveySettings {
    /// The 8 MPC weight-group multipliers every flight uses (all 1: the lab's weights).
    pub weights: [f64; 8],
}

/// Parses `--weights`: 8 comma-separated multipliers, each finite and > 0.
pub fn parse_survey_weights(text: &str) -> Result<[f64; 8], StudyError> {
    let items: Vec<&str> = text.split(',').map(str::trim).collect();
    if items.len() != 8 {
        return Err(setting(
            "weights",
            text,
            format!(
                "expected 8 comma-separated multipliers, got {}",
                items.len()
            ),
        ));
    }
    let mut weights = [0.0; 8];
    for (k, item) in items.iter().enumerate() {
        let value: f64 = item.parse().map_err(|_| {
            setting(
                "weights",
                text,
                format!("multiplier {} `{item}` is not a number", k + 1),
            )
        })?;
        weights[k] = value;
    }
    check_survey_weights(&weights)?;
    Ok(weights)
}

fn check_survey_weights(weights: &[f64; 8]) -> Result<(), StudyError> {
    if let Some(k) = weights.iter().position(|w| !(w.is_finite() && *w > 0.0)) {
        return Err(setting(
            "weights",
            format!("{weights:?}"),
            format!(
                "multiplier {} is {}; every multiplier must be finite and > 0",
                k + 1,
                weights[k]
            ),
        ));
    }
    Ok(())
}

fn setting(field: &'static str, value: impl ToString, reason: impl Into<String>) -> StudyError {
    StudyError::Setting {
        field,
        value: value.to_string(),
        reason: reason.into(),
    }
}

/// Loads `gates`, `short` or a track file.
pub fn load_track(source: &str) -> Result<Track, StudyError> {
    if BUILTIN_TRACKS.contains(&source) {
        return Ok(Track::builtin(source)?);
    }
    if !Path::new(source).is_file() {
        return Err(setting(
            "track",
            source,
            format!(
                "neither a built-in track ({}) nor an existing file",
                BUILTIN_TRACKS.join(", ")
            ),
        ));
    }
    Ok(Track::load(source)?)
}

impl StudyConfig {
    /// A preset with overrides applied, validated (the track file is read here).
    pub fn from_preset(preset: Preset, overrides: &Overrides) -> Result<Self, StudyError> {
        let seed = overrides.seed.unwrap_or(DEFAULT_SEED);
        let design_seed = overrides.design_seed.unwrap_or(seed);
        let track_source = overrides
            .track
            .clone()
            .unwrap_or_else(|| DEFAULT_TRACK.to_string());
        let population = overrides.population.unwrap_or_else(|| preset.population());
        let generations = overrides
            .generations
            .unwrap_or_else(|| preset.generations());
        let k = overrides.k.unwrap_or_else(|| preset.k());
        let design_count = overrides.design_count.unwrap_or(DEFAULT_DESIGN_COUNT);
        let mpc_period_s = overrides.mpc_period_s.unwrap_or(DEFAULT_MPC_PERIOD_S);
        // Cheap checks first, so bad input fails before any file is read.
        check_counts(population, generations, k, design_count)?;
        check_mpc_period(mpc_period_s)?;
        let track = load_track(&track_source)?;
        let name = overrides.name.clone().unwrap_or_else(|| {
            if design_seed == seed {
                format!("{preset} seed {seed} on {}", track.name())
            } else {
                format!(
                    "{preset} seed {seed} design seed {design_seed} on {}",
                    track.name()
                )
            }
        });
        let config = Self {
            name,
            preset,
            seed,
            base_model: BASE_MODEL.into(),
            doe: DoeSettings::new(design_count, design_seed),
            clustering: ClusterSettings::new(k, design_seed),
            track_source,
            track,
            mpc_period_s,
            qp_backend: overrides.qp_backend.unwrap_or_default(),
            flight_options: overrides.flight_options.clone().unwrap_or_default(),
            search: SearchSettings::default(),
            nsga2: Nsga2Settings {
                population_size: population,
                generations,
                seed,
                // The paper's 1/9: one of the nine genes mutates on average.
                mutation_probability: Some(1.0 / 9.0),
                ..Nsga2Settings::default()
            },
            reference_scale: REFERENCE_SCALE,
            mode: overrides.mode.unwrap_or_default(),
            pruning: overrides
                .pruning
                .unwrap_or(overrides.mode != Some(StudyMode::SteadyState)),
            survey: None,
            stop_when_stalled: overrides.stop_when_stalled,
            robust: overrides.robust.clone(),
        };
        config.validate()?;
        Ok(config)
    }

    /// A design survey: every one of `design_count` DoE designs (seed `seed`, clustered into
    /// `k`) flown once with `weights`. Uses `name`, `k` (default 100), `design_count`, `track`,
    /// `seed` (the DoE's and the clustering's), `mpc_period_s`, `qp_backend` and
    /// `flight_options` of `overrides`; never prunes.
    pub fn survey(overrides: &Overrides, weights: [f64; 8]) -> Result<Self, StudyError> {
        let seed = overrides.seed.unwrap_or(DEFAULT_SEED);
        let k = overrides.k.unwrap_or(DEFAULT_SURVEY_K);
        let design_count = overrides.design_count.unwrap_or(DEFAULT_DESIGN_COUNT);
        let mpc_period_s = overrides.mpc_period_s.unwrap_or(DEFAULT_MPC_PERIOD_S);
        check_design_counts(k, design_count)?;
        check_mpc_period(mpc_period_s)?;
        check_survey_weights(&weights)?;
        let track_source = overrides
            .track
            .clone()
            .unwrap_or_else(|| DEFAULT_TRACK.to_string());
        let track = load_track(&track_source)?;
        let name = overrides.name.clone().unwrap_or_else(|| {
            format!(
                "survey of {design_count} designs (seed {seed}, K {k}) on {}",
                track.name()
            )
        });
        let config = Self {
            name,
            // Unused by a survey; the clustering's K is what counts.
            preset: Preset::Paper100,
            seed,
            base_model: BASE_MODEL.into(),
            doe: DoeSettings::new(design_count, seed),
            clustering: ClusterSettings::new(k, seed),
            track_source,
            track,
            mpc_period_s,
            qp_backend: overrides.qp_backend.unwrap_or_default(),
            flight_options: overrides.flight_options.clone().unwrap_or_default(),
            search: SearchSettings::default(),
            // One "generation" of every design: the study's population is the design count.
            nsga2: Nsga2Settings {
                population_size: design_count,
                generations: 0,
                seed,
                ..Nsga2Settings::default()
            },
            reference_scale: REFERENCE_SCALE,
            mode: StudyMode::Generational,
            pruning: false,
            survey: Some(SurveySettings { weights }),
            stop_when_stalled: None,
            robust: None,
        };
        config.validate()?;
        Ok(config)
    }

    /// Whether this is a design survey ([`Self::survey`]).
    pub fn is_survey(&self) -> bool {
        self.survey.is_some()
    }

    /// Checks every setting (also run on configurations read back from a database).
    pub fn validate(&self) -> Result<(), StudyError> {
        match &self.survey {
            None => check_counts(
                self.nsga2.population_size,
                self.nsga2.generations,
                self.clustering.k,
                self.doe.count,
            )?,
            Some(survey) => {
                check_design_counts(self.clustering.k, self.doe.count)?;
                check_survey_weights(&survey.weights)?;
                if self.nsga2.population_size != self.doe.count || self.nsga2.generations != 0 {
                    return Err(setting(
                        "nsga2",
                        format!(
                            "population {}, generations {}",
                            self.nsga2.population_size, self.nsga2.generations
                        ),
                        "a survey is one generation of every design (population = design count, 0 generations)",
                    ));
                }
                if self.pruning {
                    return Err(setting("pruning", true, "a survey never prunes"));
                }
                if self.robust.is_some() {
                    return Err(setting(
                        "robust",
                        "set",
                        "a survey flies every design once, nominally",
                    ));
                }
                if let Some(rule) = &self.stop_when_stalled {
                    return Err(setting(
                        "stop_when_stalled",
                        rule,
                        "a survey flies every design once; it has no hypervolume to stall",
                    ));
                }
            }
        }
        check_mpc_period(self.mpc_period_s)?;
        self.flight_options
            .validate()
            .map_err(|e| setting("flight_options", self.flight_options.label(), e.to_string()))?;
        if self.base_model != BASE_MODEL && !self.base_model.starts_with(RECORDED_MODEL_PREFIX) {
            return Err(setting(
                "base_model",
                &self.base_model,
                format!("expected {BASE_MODEL} or {RECORDED_MODEL_PREFIX}<file> sha256:<hash>"),
            ));
        }
        if self.search.representative_gene != "categorical" {
            return Err(setting(
                "search.representative_gene",
                &self.search.representative_gene,
                "only `categorical` is supported",
            ));
        }
        let [lo, hi] = self.search.log10_weight_bounds;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(setting(
                "search.log10_weight_bounds",
                format!("[{lo}, {hi}]"),
                "must be finite with low < high",
            ));
        }
        if !(self.reference_scale.is_finite() && self.reference_scale > 1.0) {
            return Err(setting(
                "reference_scale",
                self.reference_scale,
                "must be finite and > 1",
            ));
        }
        if self.mode == StudyMode::SteadyState && self.pruning {
            // The pruning rule is fixed by the parents of a generation; in steady state the
            // population changes while a child flies, so the exactness argument does not hold.
            return Err(setting(
                "pruning",
                "true",
                "a steady-state study flies every child in full (turn pruning off)",
            ));
        }
        if let Some(robust) = &self.robust {
            robust.validate()?;
        }
        if self.survey.is_none() {
            self.nsga2.validate()?;
        }
        if let Some(rule) = &self.stop_when_stalled {
            rule.validate()?;
        }
        self.space().validate()?;
        Ok(())
    }

    /// Gene 0: the representative (categorical over K clusters); genes 1–8: log10 multipliers.
    pub fn space(&self) -> SearchSpace {
        let [low, high] = self.search.log10_weight_bounds;
        let mut genes = vec![Gene::Categorical {
            choices: self.clustering.k,
        }];
        genes.extend(std::iter::repeat_n(Gene::Real { low, high }, 8));
        SearchSpace::new(genes)
    }

    /// The design seed: seeds the DoE and the clustering (`doe.seed`, = `clustering.seed`).
    pub fn design_seed(&self) -> u64 {
        self.doe.seed
    }

    /// Evaluations of the complete study.
    pub fn total_evaluations(&self) -> usize {
        self.nsga2.population_size * (self.nsga2.generations + 1)
    }
}

fn check_counts(
    population: usize,
    generations: usize,
    k: usize,
    design_count: usize,
) -> Result<(), StudyError> {
    if population < 4 || !population.is_multiple_of(2) {
        return Err(setting(
            "population",
            population,
            "must be even and >= 4 (NSGA-II breeds pairs of parents)",
        ));
    }
    if generations < 1 {
        return Err(setting("generations", generations, "must be >= 1"));
    }
    check_design_counts(k, design_count)
}

fn check_design_counts(k: usize, design_count: usize) -> Result<(), StudyError> {
    if design_count < 1 {
        return Err(setting("design_count", design_count, "must be >= 1"));
    }
    if k < 1 || k > design_count {
        return Err(setting(
            "k",
            k,
            format!("must be between 1 and the number of designs ({design_count})"),
        ));
    }
    Ok(())
}

fn check_mpc_period(period_s: f64) -> Result<(), StudyError> {
    let ms = period_s * 1e3;
    Grid::new(period_s).map_err(|e| setting("mpc_period_ms", ms, e.to_string()))?;
    let steps = period_s / PHYSICS_DT_S;
    if (steps - steps.round()).abs() > 1e-9 {
        return Err(setting(
            "mpc_period_ms",
            ms,
            format!(
                "must be a whole number of {} ms physics steps",
                PHYSICS_DT_S * 1e3
            ),
        ));
    }
    Ok(())
}
