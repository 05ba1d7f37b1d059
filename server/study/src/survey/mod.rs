//! Design surveys: every design of a study's DoE flown once with one weight setting (the
//! lab's by default), to ask whether the K representatives a co-design study searches are
//! representative of their clusters. A survey is a stored study whose configuration has a
//! `survey` section ([`crate::config::SurveySettings`]); the runner flies it as one
//! generation (`runner::survey`). This module turns its rows into the statistics
//! ([`stats`]): per objective the within-cluster fraction of the variance, per cluster the
//! members' spread against the representative's value, and the parameters' main effects.

pub mod stats;

use std::collections::BTreeMap;

use jc_design::Spread;
use jc_model::params::PARAMETERS;
use jc_optimize::space::GeneValue;
use serde::{Deserialize, Serialize};

use crate::config::StudyConfig;
use crate::designs::Representative;
use crate::error::StudyError;
use crate::persist::StudyStore;
use crate::records::{EvaluationRow, StudyState};
use crate::runner::{representatives, study_config};
use stats::{Src, mean_abs_deviation, standardised_regression, within_group_fraction};

/// The responses analysed: both objectives and their log10 (both are right-skewed).
pub const RESPONSES: [&str; 4] = [
    "mse_total_m2",
    "energy_j",
    "log10_mse_total_m2",
    "log10_energy_j",
];

/// The name of the main-effects method.
pub const MAIN_EFFECTS_METHOD: &str = "SRC: standardised regression coefficients of a least-squares fit on the 8 parameters (Saltelli)";

/// One flown design of a survey.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurveyFlight {
    pub evaluation_id: i64,
    pub design_id: u32,
    pub cluster: usize,
    /// Whether the design is its cluster's representative.
    pub representative: bool,
    /// The design's 8 parameters (`jc_model::params::PARAMETERS` order).
    pub params: [f64; 8],
    /// (MSE_total m², E J) of a feasible flight.
    pub objectives: Option<[f64; 2]>,
}

/// The within-cluster fraction of one response's variance over the feasible flights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VarianceSplit {
    pub response: String,
    /// Σ_c Σ_{i∈c} (y_i − ȳ_c)² / Σ_i (y_i − ȳ)²; `None` without variance.
    pub within_cluster_fraction: Option<f64>,
}

/// One objective over one cluster's feasible members, against its representative's value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectiveSpread {
    pub response: String,
    /// The representative's value (`None`: its flight failed or is not flown yet).
    pub representative: Option<f64>,
    /// Over the feasible members (the representative included).
    pub members: Option<Spread>,
    /// Mean |member − representative| over the feasible members.
    pub mean_abs_deviation_from_representative: Option<f64>,
}

/// One cluster of a survey.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClusterSurvey {
    pub cluster: usize,
    pub representative_id: u32,
    /// Designs in the cluster.
    pub size: usize,
    pub flown: usize,
    pub feasible: usize,
    /// MSE_total and E.
    pub objectives: Vec<ObjectiveSpread>,
}

/// One parameter's standardised regression coefficient.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParameterEffect {
    pub parameter: String,
    /// `None` for a parameter constant over the feasible flights.
    pub src: Option<f64>,
}

/// The main effects of the 8 parameters on one response.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MainEffects {
    pub response: String,
    /// Feasible flights fitted.
    pub n: usize,
    /// `None` when the fit is impossible (too few flights, constant response).
    pub r_squared: Option<f64>,
    pub parameters: Vec<ParameterEffect>,
}

/// The statistics of a survey's flights so far.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurveyStatistics {
    pub flown: usize,
    pub feasible: usize,
    pub failed: usize,
    /// Sum of the flights' wall times [s] (over all threads).
    pub flight_wall_s: f64,
    pub variance: Vec<VarianceSplit>,
    pub main_effects_method: String,
    pub main_effects: Vec<MainEffects>,
    pub clusters: Vec<ClusterSurvey>,
}

/// A survey: its settings, state, statistics and every flight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurveyReport {
    pub study_id: i64,
    pub name: String,
    pub state: StudyState,
    pub design_count: usize,
    pub k: usize,
    pub seed: u64,
    pub track: String,
    pub weights: [f64; 8],
    /// UTC, ISO 8601: creation, and the last stored flight.
    pub created_at: String,
    pub last_flight_at: Option<String>,
    pub statistics: SurveyStatistics,
    pub flights: Vec<SurveyFlight>,
}

/// The value of response `r` ([`RESPONSES`]) for feasible objectives; log10 needs > 0.
fn response(r: usize, o: [f64; 2]) -> Option<f64> {
    let v = match r {
        0 | 1 => o[r],
        _ => {
            let x = o[r - 2];
            if x <= 0.0 {
                return None;
            }
            x.log10()
        }
    };
    v.is_finite().then_some(v)
}

/// The 8 parameters a survey row stores as its genes.
fn params_of(row: &EvaluationRow) -> Result<[f64; 8], String> {
    let genes: Vec<GeneValue> = serde_json::from_str(&row.genes_json)
        .map_err(|e| format!("evaluation {} genes: {e}", row.id))?;
    let reals: Vec<f64> = genes
        .iter()
        .filter_map(|g| match g {
            GeneValue::Real(v) => Some(*v),
            GeneValue::Category(_) => None,
        })
        .collect();
    reals.try_into().map_err(|_| {
        format!(
            "evaluation {} genes {} are not 8 design parameters",
            row.id, row.genes_json
        )
    })
}

/// The flights of a survey's rows (feasible objectives only).
pub fn survey_flights(
    rows: &[EvaluationRow],
    reps: &[Representative],
) -> Result<Vec<SurveyFlight>, String> {
    let rep_ids: BTreeMap<usize, u32> = reps.iter().map(|r| (r.cluster, r.design_id)).collect();
    rows.iter()
        .map(|row| {
            Ok(SurveyFlight {
                evaluation_id: row.id,
                design_id: row.design_id,
                cluster: row.cluster,
                representative: rep_ids.get(&row.cluster) == Some(&row.design_id),
                params: params_of(row)?,
                objectives: row.objectives.filter(|_| row.feasible),
            })
        })
        .collect()
}

/// The statistics of `flights` (see the module documentation); pure.
pub fn statistics(flights: &[SurveyFlight], reps: &[Representative]) -> SurveyStatistics {
    let feasible: Vec<&SurveyFlight> = flights.iter().filter(|f| f.objectives.is_some()).collect();
    let variance = (0..RESPONSES.len())
        .map(|r| {
            let (values, groups): (Vec<f64>, Vec<usize>) = feasible
                .iter()
                .filter_map(|f| Some((response(r, f.objectives?)?, f.cluster)))
                .unzip();
            VarianceSplit {
                response: RESPONSES[r].into(),
                within_cluster_fraction: within_group_fraction(&values, &groups),
            }
        })
        .collect();
    let main_effects = (0..RESPONSES.len())
        .map(|r| {
            let (x, y): (Vec<Vec<f64>>, Vec<f64>) = feasible
                .iter()
                .filter_map(|f| Some((f.params.to_vec(), response(r, f.objectives?)?)))
                .unzip();
            let fit: Option<Src> = standardised_regression(&x, &y);
            MainEffects {
                response: RESPONSES[r].into(),
                n: y.len(),
                r_squared: fit.as_ref().map(|f| f.r_squared),
                parameters: PARAMETERS
                    .iter()
                    .enumerate()
                    .map(|(j, p)| ParameterEffect {
                        parameter: p.name.into(),
                        src: fit.as_ref().and_then(|f| f.coefficients[j]),
                    })
                    .collect(),
            }
        })
        .collect();
    let clusters = reps
        .iter()
        .map(|rep| {
            let members: Vec<&SurveyFlight> = flights
                .iter()
                .filter(|f| f.cluster == rep.cluster)
                .collect();
            let rep_objectives = members
                .iter()
                .find(|f| f.design_id == rep.design_id)
                .and_then(|f| f.objectives);
            let feasible: Vec<[f64; 2]> = members.iter().filter_map(|f| f.objectives).collect();
            ClusterSurvey {
                cluster: rep.cluster,
                representative_id: rep.design_id,
                size: rep.cluster_size,
                flown: members.len(),
                feasible: feasible.len(),
                objectives: (0..2)
                    .map(|k| {
                        let values: Vec<f64> = feasible.iter().map(|o| o[k]).collect();
                        let representative = rep_objectives.map(|o| o[k]);
                        ObjectiveSpread {
                            response: RESPONSES[k].into(),
                            representative,
                            members: Spread::of(&values),
                            mean_abs_deviation_from_representative: representative
                                .and_then(|r| mean_abs_deviation(&values, r)),
                        }
                    })
                    .collect(),
            }
        })
        .collect();
    SurveyStatistics {
        flown: flights.len(),
        feasible: feasible.len(),
        failed: flights.len() - feasible.len(),
        flight_wall_s: 0.0,
        variance,
        main_effects_method: MAIN_EFFECTS_METHOD.into(),
        main_effects,
        clusters,
    }
}

/// The report of survey `id`; [`StudyError::NotASurvey`] for a co-design study.
pub fn survey_report(store: &dyn StudyStore, id: i64) -> Result<SurveyReport, StudyError> {
    let study = store.study(id)?;
    let config: StudyConfig = study_config(&study)?;
    let Some(survey) = &config.survey else {
        return Err(StudyError::NotASurvey(id));
    };
    let reps = representatives(store, &study)?;
    let rows = store.evaluations(id)?;
    let flights = survey_flights(&rows, &reps)
        .map_err(|reason| StudyError::Inconsistent { study: id, reason })?;
    let mut statistics = statistics(&flights, &reps);
    statistics.flight_wall_s = rows.iter().map(|r| r.wall_s).sum();
    Ok(SurveyReport {
        study_id: id,
        name: study.name.clone(),
        state: study.state,
        design_count: config.doe.count,
        k: config.clustering.k,
        seed: config.seed,
        track: config.track_source.clone(),
        weights: survey.weights,
        created_at: study.created_at.clone(),
        last_flight_at: rows.iter().map(|r| r.finished_at.clone()).max(),
        statistics,
        flights,
    })
}
