//! Picking a design on a study's front: the decision rules of [`jc_optimize::decision`] (knees,
//! compromise programming, pseudo-weights; docs/optimization.md, "Picking a design on the
//! front") applied to the front `study show` prints, over (MSE_total, E) as stored. `study pick`
//! prints this report and `GET /api/studies/{id}/pick` serves it, so both give the same answer.

use std::fmt;
use std::str::FromStr;

use jc_optimize::decision::{
    compromise, compromise_asf, high_tradeoffs, normalise_weights, pseudo_weight_pick,
    pseudo_weights,
};
use serde::Serialize;

use crate::StudyError;
use crate::persist::StudyStore;
use crate::report::{EvaluationView, evaluation_views, front};

/// The objectives a study's front is picked on, in order.
pub const OBJECTIVES: [&str; 2] = ["mse_total_m2", "energy_j"];

/// A decision rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum PickMethod {
    /// The high trade-off points (knees); takes no weights.
    #[serde(rename = "knee")]
    Knee,
    /// The smallest achievement scalarising function on the normalised front, with weights.
    #[serde(rename = "compromise")]
    Compromise,
    /// The point whose pseudo-weights are nearest the weights.
    #[serde(rename = "pseudo-weights")]
    PseudoWeights,
}

impl PickMethod {
    /// Every method.
    pub const ALL: [PickMethod; 3] = [Self::Knee, Self::Compromise, Self::PseudoWeights];

    /// Its name (`knee`, `compromise`, `pseudo-weights`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Knee => "knee",
            Self::Compromise => "compromise",
            Self::PseudoWeights => "pseudo-weights",
        }
    }

    /// Whether the method weighs the objectives.
    pub fn takes_weights(self) -> bool {
        self != Self::Knee
    }
}

impl fmt::Display for PickMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for PickMethod {
    type Err = StudyError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| StudyError::Setting {
                field: "method",
                value: s.to_string(),
                reason: "unknown method (expected knee, compromise or pseudo-weights)".into(),
            })
    }
}

/// Parses weights written `0.7,0.3` (the CLI's `--weights` and the API's `weights`); whether
/// they fit the objectives is [`pick`]'s check.
pub fn parse_weights(text: &str) -> Result<Vec<f64>, StudyError> {
    text.split(',')
        .map(|part| {
            part.trim().parse::<f64>().map_err(|_| StudyError::Setting {
                field: "weights",
                value: text.to_string(),
                reason: format!("'{}' is not a number", part.trim()),
            })
        })
        .collect()
}

/// One point of the front with what the rules say about it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrontPoint {
    pub evaluation_id: i64,
    pub design_id: u32,
    pub cluster: usize,
    pub mse_total_m2: f64,
    pub energy_j: f64,
    /// Per objective (MSE_total, E), summing to 1.
    pub pseudo_weights: Vec<f64>,
    /// Least sacrifice per unit gain towards a neighbour; null when not finite.
    pub tradeoff: Option<f64>,
    /// A high trade-off point (knee) of the front.
    pub knee: bool,
    /// The achievement scalarising function (compromise only; smallest is picked).
    pub asf: Option<f64>,
    /// Picked by the method asked for.
    pub picked: bool,
}

/// The answer of one decision rule on a study's front.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PickReport {
    pub study_id: i64,
    pub method: PickMethod,
    /// The weights used, per objective, scaled to sum 1 (null for `knee`).
    pub weights: Option<Vec<f64>>,
    /// The objectives' names, the order of `weights` and `pseudo_weights`.
    pub objectives: [&'static str; 2],
    /// The study's front (feasible, non-dominated, over all its evaluations), by increasing MSE.
    pub front: Vec<FrontPoint>,
    /// The picked evaluations, in the front's order; empty when the rule finds none.
    pub picked: Vec<EvaluationView>,
    /// Why nothing was picked, in a sentence (null when something was).
    pub message: Option<String>,
}

/// Applies `method` to study `id`'s front. `weights` (one per objective, finite, ≥ 0, not all
/// 0; default equal) are for `compromise` and `pseudo-weights` only. Finding nothing is a
/// report with an empty `picked` and a `message`, not an error.
pub fn pick(
    store: &dyn StudyStore,
    id: i64,
    method: PickMethod,
    weights: Option<&[f64]>,
) -> Result<PickReport, StudyError> {
    let weights = match (method.takes_weights(), weights) {
        (false, Some(w)) => return Err(weights_error(w, "knee takes no weights".into())),
        (false, None) => None,
        (true, w) => {
            let w = w.map_or_else(|| vec![1.0; OBJECTIVES.len()], <[f64]>::to_vec);
            Some(
                normalise_weights(&w, OBJECTIVES.len()).map_err(|e| match e {
                    jc_optimize::OptimizeError::Weights { reason } => weights_error(&w, reason),
                    other => other.into(),
                })?,
            )
        }
    };
    store.study(id)?;
    let rows = store.evaluations(id)?;
    let views = evaluation_views(&rows);
    let on_front: Vec<&EvaluationView> = front(&rows).into_iter().map(|i| &views[i]).collect();
    let points: Vec<Vec<f64>> = on_front
        .iter()
        .map(|v| {
            vec![
                v.mse_total_m2.unwrap_or_default(),
                v.energy_j.unwrap_or_default(),
            ]
        })
        .collect();
    let knees = high_tradeoffs(&points)?;
    let pseudo = pseudo_weights(&points)?;
    let asf = match (&weights, method) {
        (Some(w), PickMethod::Compromise) => Some(compromise_asf(&points, w)?),
        _ => None,
    };
    let picked: Vec<usize> = match (&weights, method) {
        (Some(w), PickMethod::Compromise) => compromise(&points, w)?.into_iter().collect(),
        (Some(w), PickMethod::PseudoWeights) => {
            pseudo_weight_pick(&points, w)?.into_iter().collect()
        }
        _ => knees.knees.clone(),
    };
    let n = points.len();
    let message = picked.is_empty().then(|| {
        let plural = if n == 1 { "" } else { "s" };
        if n == 0 {
            format!("study {id} has no feasible evaluation yet: there is no front to pick from")
        } else if knees.tradeoffs.iter().all(Option::is_none) {
            format!(
                "no knee on this front of {n} point{plural}: no point has a finite trade-off with a neighbour"
            )
        } else {
            format!(
                "no knee on this front of {n} point{plural}: no point's trade-off stands out from the \
                 others' (2 standard deviations above their mean, or the largest above 1)"
            )
        }
    });
    Ok(PickReport {
        study_id: id,
        method,
        weights,
        objectives: OBJECTIVES,
        front: on_front
            .iter()
            .enumerate()
            .map(|(i, v)| FrontPoint {
                evaluation_id: v.evaluation_id,
                design_id: v.design_id,
                cluster: v.cluster,
                mse_total_m2: points[i][0],
                energy_j: points[i][1],
                pseudo_weights: pseudo[i].clone(),
                tradeoff: knees.tradeoffs[i],
                knee: knees.knees.contains(&i),
                asf: asf.as_ref().map(|a| a[i]),
                picked: picked.contains(&i),
            })
            .collect(),
        picked: picked.iter().map(|&i| on_front[i].clone()).collect(),
        message,
    })
}

fn weights_error(weights: &[f64], reason: String) -> StudyError {
    StudyError::Setting {
        field: "weights",
        value: weights
            .iter()
            .map(f64::to_string)
            .collect::<Vec<_>>()
            .join(","),
        reason,
    }
}
