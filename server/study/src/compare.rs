//! Comparing studies (`jetcodesign study compare`, `GET /api/compare`): every study's
//! hypervolume against one common reference point, so the numbers of different studies can
//! be compared at all (each study's own hypervolumes use its own point).
//!
//! - **Common reference point**: the pointwise maximum of the feasible (MSE_total, E) over
//!   every evaluation of every compared study (all generations), times
//!   [`REFERENCE_SCALE`] (1.1, the factor each study applies to its own point). Pruned
//!   evaluations have no objectives and never count (nor do they on any front).
//! - **Final hypervolume** (`hypervolume`): of the study's front, the feasible non-dominated set
//!   of all its evaluations (the `front` of `study show`); `hypervolume_fraction` is the same
//!   divided by the area of the box between the origin and the reference point.
//! - **After each generation** (`generations`): of the feasible non-dominated members of the
//!   surviving population when the generation closed, the set `study show`'s per-generation
//!   hypervolume uses, against the common point.
//! - **At equal evaluation counts** (`evaluation_counts`, each study's `at_evaluations`): of the
//!   feasible non-dominated set of the study's first n evaluations (in generation, index
//!   order), for n = every multiple of the smallest population of the compared studies up to
//!   the fewest evaluations any of them has stored, and that count itself.
//! - **Configurations**: studies whose stored configurations agree on everything except the
//!   NSGA-II seed (`seed`, `nsga2.seed`) and the name: several search seeds of one set-up. Per
//!   configuration the median, min and max of the final hypervolumes and of the curves; between
//!   every pair of configurations, a two-sided Mann–Whitney U test of the final hypervolumes
//!   ([`crate::stats`]).

use serde::Serialize;
use serde_json::Value;

use jc_design::Spread;
use jc_optimize::hypervolume::hypervolume_2d;
use jc_optimize::pareto::non_dominated;

use crate::config::{REFERENCE_SCALE, StudyConfig};
use crate::error::StudyError;
use crate::persist::StudyStore;
use crate::records::{EvaluationRow, StudyState};
use crate::report::front;
use crate::runner::study_config;
use crate::stats::{MannWhitney, mann_whitney};
use crate::summary::ReferencePoint;

/// Most studies one comparison takes.
pub const MAX_COMPARED: usize = 200;

/// A comparison of studies (see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// The common reference point.
    pub reference_point: ReferencePoint,
    /// The factor applied to the worst feasible objectives.
    pub reference_scale: f64,
    /// The evaluation counts of every study's `at_evaluations`.
    pub evaluation_counts: Vec<usize>,
    pub studies: Vec<StudyComparison>,
    pub configurations: Vec<ConfigurationSummary>,
    /// One per pair of configurations with at least one study each.
    pub rank_tests: Vec<RankTest>,
}

/// One study of a comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyComparison {
    pub id: i64,
    pub name: String,
    pub preset: String,
    pub state: StudyState,
    /// The NSGA-II seed.
    pub seed: u64,
    /// The DoE and clustering seed.
    pub design_seed: u64,
    /// Index into `configurations`.
    pub configuration: usize,
    /// Evaluations stored, and planned.
    pub evaluations: usize,
    pub evaluations_total: usize,
    /// Points on the final feasible front.
    pub front_size: usize,
    /// Of the final feasible front, against the common reference point.
    pub hypervolume: f64,
    /// `hypervolume` / (reference MSE_total × reference E).
    pub hypervolume_fraction: f64,
    /// After each closed generation.
    pub generations: Vec<GenerationPoint>,
    /// At each of the comparison's `evaluation_counts`.
    pub at_evaluations: Vec<f64>,
}

/// The hypervolume after a closed generation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GenerationPoint {
    /// 0 = the initial population.
    pub generation: u64,
    /// Evaluations up to and including this generation: population × (generation + 1).
    pub evaluations: usize,
    pub hypervolume: f64,
}

/// Studies of one configuration (differing only in the NSGA-II seed and name).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConfigurationSummary {
    /// Preset, K, population, generations, designs, design seed and track.
    pub label: String,
    pub study_ids: Vec<i64>,
    /// Studies (seeds).
    pub n: usize,
    /// Of the final hypervolumes.
    pub hypervolume: Spread,
    /// Per generation closed by every study of the configuration.
    pub generations: Vec<GenerationBand>,
    /// At each of the comparison's `evaluation_counts`.
    pub at_evaluations: Vec<Spread>,
}

/// The spread (median, range, mean, std) of the configuration's hypervolumes after one
/// generation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GenerationBand {
    pub generation: u64,
    pub evaluations: usize,
    #[serde(flatten)]
    pub hypervolume: Spread,
}

/// A two-sided Mann–Whitney U test of the final hypervolumes of two configurations.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RankTest {
    /// Indices into `configurations`: (a, b), a < b; `u` is the statistic of a.
    pub configurations: [usize; 2],
    pub n: [usize; 2],
    #[serde(flatten)]
    pub test: MannWhitney,
}

fn setting(value: impl ToString, reason: impl Into<String>) -> StudyError {
    StudyError::Setting {
        field: "ids",
        value: value.to_string(),
        reason: reason.into(),
    }
}

/// The feasible objectives of a row (never a pruned or failed one's).
fn objectives(row: &EvaluationRow) -> Option<[f64; 2]> {
    if row.feasible && row.pruned.is_none() {
        row.objectives
    } else {
        None
    }
}

/// Hypervolume of the feasible non-dominated subset of `points` against `reference`.
pub fn front_hypervolume(points: &[[f64; 2]], reference: [f64; 2]) -> Result<f64, StudyError> {
    let points: Vec<Vec<f64>> = points.iter().map(|p| p.to_vec()).collect();
    let front: Vec<Vec<f64>> = non_dominated(&points)
        .into_iter()
        .map(|i| points[i].clone())
        .collect();
    Ok(hypervolume_2d(&front, reference)?)
}

/// The configuration key of a study: its stored configuration without name and NSGA-II seed.
fn configuration_key(config: &StudyConfig) -> Result<String, StudyError> {
    let mut value = serde_json::to_value(config).map_err(StudyError::json("study config"))?;
    if let Value::Object(map) = &mut value {
        map.remove("name");
        map.remove("seed");
        if let Some(Value::Object(nsga2)) = map.get_mut("nsga2") {
            nsga2.remove("seed");
        }
    }
    Ok(value.to_string())
}

fn configuration_label(config: &StudyConfig) -> String {
    format!(
        "{} K {} population {} generations {} designs {} design seed {} on {}",
        config.preset,
        config.clustering.k,
        config.nsga2.population_size,
        config.nsga2.generations,
        config.doe.count,
        config.design_seed(),
        config.track_source
    )
}

struct Loaded {
    id: i64,
    name: String,
    preset: String,
    state: StudyState,
    config: StudyConfig,
    rows: Vec<EvaluationRow>,
    /// Closed generations: (generation, feasible objectives of the surviving population).
    populations: Vec<(u64, Vec<[f64; 2]>)>,
    evaluations_total: usize,
}

/// Compares studies `ids` (distinct, at least one) of `store`.
pub fn compare(store: &dyn StudyStore, ids: &[i64]) -> Result<Comparison, StudyError> {
    if ids.is_empty() {
        return Err(setting("", "name at least one study"));
    }
    if ids.len() > MAX_COMPARED {
        return Err(setting(
            ids.len(),
            format!("at most {MAX_COMPARED} studies"),
        ));
    }
    for (i, id) in ids.iter().enumerate() {
        if ids[..i].contains(id) {
            return Err(setting(id, "study named twice"));
        }
    }
    let mut loaded = Vec::with_capacity(ids.len());
    for &id in ids {
        let study = store.study(id)?;
        let config = study_config(&study)?;
        let rows = store.evaluations(id)?;
        let by_id: std::collections::HashMap<i64, &EvaluationRow> =
            rows.iter().map(|r| (r.id, r)).collect();
        let mut populations = Vec::new();
        for g in store.generations(id)? {
            let mut points = Vec::new();
            for m in &g.population {
                let row = by_id
                    .get(&m.evaluation_id)
                    .ok_or_else(|| StudyError::Inconsistent {
                        study: id,
                        reason: format!(
                            "generation {} names evaluation {} it does not have",
                            g.generation, m.evaluation_id
                        ),
                    })?;
                points.extend(objectives(row));
            }
            populations.push((g.generation, points));
        }
        loaded.push(Loaded {
            id,
            name: study.name.clone(),
            preset: study.preset.clone(),
            state: study.state,
            evaluations_total: study.total_evaluations(),
            config,
            rows,
            populations,
        });
    }
    // The common reference point.
    let mut worst = [f64::NEG_INFINITY; 2];
    for s in &loaded {
        for o in s.rows.iter().filter_map(objectives) {
            worst = [worst[0].max(o[0]), worst[1].max(o[1])];
        }
    }
    if !worst.iter().all(|w| w.is_finite()) {
        return Err(setting(
            ids.iter()
                .map(|i| i.to_string())
                .collect::<Vec<_>>()
                .join(","),
            "no feasible evaluation in these studies yet: nothing to compare",
        ));
    }
    let reference = [worst[0] * REFERENCE_SCALE, worst[1] * REFERENCE_SCALE];
    let area = reference[0] * reference[1];
    // The equal evaluation counts.
    let step = loaded
        .iter()
        .map(|s| s.config.nsga2.population_size)
        .min()
        .unwrap_or(1)
        .max(1);
    let fewest = loaded.iter().map(|s| s.rows.len()).min().unwrap_or(0);
    let mut counts: Vec<usize> = (1..=fewest / step).map(|k| k * step).collect();
    if fewest > 0 && counts.last() != Some(&fewest) {
        counts.push(fewest);
    }
    // Configurations, in order of first appearance.
    let mut keys: Vec<String> = Vec::new();
    let mut labels: Vec<String> = Vec::new();
    let mut studies = Vec::with_capacity(loaded.len());
    for s in &loaded {
        let key = configuration_key(&s.config)?;
        let configuration = match keys.iter().position(|k| *k == key) {
            Some(i) => i,
            None => {
                keys.push(key);
                labels.push(configuration_label(&s.config));
                keys.len() - 1
            }
        };
        let all: Vec<[f64; 2]> = s.rows.iter().filter_map(objectives).collect();
        let hypervolume = front_hypervolume(&all, reference)?;
        let generations = s
            .populations
            .iter()
            .map(|(g, points)| {
                Ok(GenerationPoint {
                    generation: *g,
                    evaluations: s.config.nsga2.population_size * (*g as usize + 1),
                    hypervolume: front_hypervolume(points, reference)?,
                })
            })
            .collect::<Result<Vec<_>, StudyError>>()?;
        let at_evaluations = counts
            .iter()
            .map(|&n| {
                let points: Vec<[f64; 2]> = s.rows[..n].iter().filter_map(objectives).collect();
                front_hypervolume(&points, reference)
            })
            .collect::<Result<Vec<_>, StudyError>>()?;
        studies.push(StudyComparison {
            id: s.id,
            name: s.name.clone(),
            preset: s.preset.clone(),
            state: s.state,
            seed: s.config.seed,
            design_seed: s.config.design_seed(),
            configuration,
            evaluations: s.rows.len(),
            evaluations_total: s.evaluations_total,
            front_size: front(&s.rows).len(),
            hypervolume,
            hypervolume_fraction: hypervolume / area,
            generations,
            at_evaluations,
        });
    }
    let mut configurations = Vec::with_capacity(keys.len());
    for (c, label) in labels.into_iter().enumerate() {
        let members: Vec<&StudyComparison> =
            studies.iter().filter(|s| s.configuration == c).collect();
        let finals: Vec<f64> = members.iter().map(|s| s.hypervolume).collect();
        let closed = members
            .iter()
            .map(|s| s.generations.len())
            .min()
            .unwrap_or(0);
        let mut generations = Vec::with_capacity(closed);
        for k in 0..closed {
            let values: Vec<f64> = members
                .iter()
                .map(|s| s.generations[k].hypervolume)
                .collect();
            let first = members[0].generations[k];
            if let Some(spread) = Spread::of(&values) {
                generations.push(GenerationBand {
                    generation: first.generation,
                    evaluations: first.evaluations,
                    hypervolume: spread,
                });
            }
        }
        let at_evaluations = (0..counts.len())
            .filter_map(|k| {
                Spread::of(
                    &members
                        .iter()
                        .map(|s| s.at_evaluations[k])
                        .collect::<Vec<_>>(),
                )
            })
            .collect();
        configurations.push(ConfigurationSummary {
            label,
            study_ids: members.iter().map(|s| s.id).collect(),
            n: members.len(),
            hypervolume: Spread::of(&finals)
                .ok_or_else(|| setting(c, "a configuration without a usable hypervolume (NaN)"))?,
            generations,
            at_evaluations,
        });
    }
    let mut rank_tests = Vec::new();
    for a in 0..configurations.len() {
        for b in a + 1..configurations.len() {
            let sample = |c: usize| -> Vec<f64> {
                studies
                    .iter()
                    .filter(|s| s.configuration == c)
                    .map(|s| s.hypervolume)
                    .collect()
            };
            let (x, y) = (sample(a), sample(b));
            if let Some(test) = mann_whitney(&x, &y) {
                rank_tests.push(RankTest {
                    configurations: [a, b],
                    n: [x.len(), y.len()],
                    test,
                });
            }
        }
    }
    Ok(Comparison {
        reference_point: ReferencePoint {
            mse_total_m2: reference[0],
            energy_j: reference[1],
        },
        reference_scale: REFERENCE_SCALE,
        evaluation_counts: counts,
        studies,
        configurations,
        rank_tests,
    })
}
