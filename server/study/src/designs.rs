//! The designs a study searches: the DoE sample and its K-means clustering, regenerated
//! deterministically from (count, seed) and identified by SHA-256 content hashes; only the K
//! representatives, with their cluster's size and parameter spread, are stored with the study
//! (that is all an evaluation and the sensitivity reading need).

use jc_design::digest::sha256_hex;
use jc_design::{Clustering, Design, ParamSpread, Workbench, cluster, generate};
use jc_model::DesignParams;
use serde::{Deserialize, Serialize};

use crate::config::StudyConfig;
use crate::error::StudyError;
use crate::records::{NewClustering, NewDesignSet};

/// One representative design: what gene 0 = `cluster` stands for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Representative {
    /// Cluster index (clusters are ordered by representative id).
    pub cluster: usize,
    /// Id of the design in the DoE sample.
    pub design_id: u32,
    pub params: DesignParams,
    /// Number of designs in the cluster.
    pub cluster_size: usize,
    /// Its cluster's per-parameter spread, as `jetcodesign designs cluster --json` has it;
    /// `None` for the representatives stored before the spread was (they have no such key).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spread: Option<Vec<ParamSpread>>,
}

/// The records a new study stores about its designs, and its representatives.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignBasis {
    pub design_set: NewDesignSet,
    pub clustering: NewClustering,
    pub representatives: Vec<Representative>,
}

/// Hash of a design sample (ids and parameters, in order).
pub fn design_set_hash(designs: &[Design]) -> Result<String, StudyError> {
    let json = serde_json::to_vec(designs).map_err(StudyError::json("designs"))?;
    Ok(sha256_hex(&json))
}

/// Hash of a clustering's outcome: every cluster's representative and members.
pub fn clustering_hash(clustering: &Clustering) -> Result<String, StudyError> {
    let assignment: Vec<(usize, u32, &[u32])> = clustering
        .clusters
        .iter()
        .map(|c| (c.index, c.representative_id, c.members.as_slice()))
        .collect();
    let json = serde_json::to_vec(&assignment).map_err(StudyError::json("clustering"))?;
    Ok(sha256_hex(&json))
}

/// The DoE sample of the study's robot, screened as `jetcodesign designs generate` screens it
/// (so that command with the same robot, count and seed gives the same designs and hash).
pub fn sample(config: &StudyConfig, robot: &Workbench) -> Result<Vec<Design>, StudyError> {
    let screener = robot.screener();
    let feasible = |p: &DesignParams| screener.feasibility(p);
    let (designs, _report) = generate(&config.doe, &feasible, None)?;
    Ok(designs)
}

/// Samples and clusters the designs of a new study.
pub fn prepare(config: &StudyConfig, robot: &Workbench) -> Result<DesignBasis, StudyError> {
    let designs = sample(config, robot)?;
    let clustering = cluster(&designs, &config.clustering)?;
    let representatives: Vec<Representative> = clustering
        .clusters
        .iter()
        .map(|c| Representative {
            cluster: c.index,
            design_id: c.representative_id,
            params: c.representative,
            cluster_size: c.size,
            spread: Some(c.spread.clone()),
        })
        .collect();
    let design_settings = serde_json::json!({
        "base_model": config.base_model,
        "doe": config.doe,
    });
    Ok(DesignBasis {
        design_set: NewDesignSet {
            settings_json: design_settings.to_string(),
            design_count: designs.len(),
            content_hash: design_set_hash(&designs)?,
        },
        clustering: NewClustering {
            settings_json: serde_json::to_string(&config.clustering)
                .map_err(StudyError::json("clustering settings"))?,
            cluster_count: representatives.len(),
            content_hash: clustering_hash(&clustering)?,
            representatives_json: serde_json::to_string(&representatives)
                .map_err(StudyError::json("representatives"))?,
        },
        representatives,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use jc_model::PARAMETERS;

    /// A stored representatives row as the runner and `GET /api/studies/{id}` read it, from a
    /// build whose spreads had no median: `{"name", "mean", "std", "min", "max"}`.
    fn old_row() -> serde_json::Value {
        let spread: Vec<serde_json::Value> = PARAMETERS
            .iter()
            .enumerate()
            .map(|(p, spec)| {
                let mean = p as f64;
                serde_json::json!({
                    "name": spec.name, "mean": mean, "std": 0.5, "min": mean - 1.0, "max": mean + 1.0,
                })
            })
            .collect();
        serde_json::json!([{
            "cluster": 0,
            "design_id": 7,
            "params": DesignParams::nominal(),
            "cluster_size": 4,
            "spread": spread,
        }])
    }

    #[test]
    fn representatives_stored_before_spreads_carried_a_median_read_as_stored() {
        let row = old_row().to_string();
        let reps: Vec<Representative> = serde_json::from_str(&row).unwrap();
        let spread = reps[0].spread.as_ref().expect("the old row has its spread");
        assert_eq!(spread.len(), 8);
        assert_eq!(spread[3].name, "forearm_mm");
        let s = spread[3].spread;
        assert_eq!(
            (s.mean, s.std, s.median, s.min, s.max),
            (3.0, 0.5, None, 2.0, 4.0)
        );
        // Written back (as the API serves it) exactly as stored: no median appears.
        assert_eq!(serde_json::to_value(&reps).unwrap(), old_row());
        // The sensitivity reading needs no median: every parameter has std 0.5 in a range 2.
        let sens = jc_design::sensitivity(&[(reps[0].cluster_size, spread.as_slice())]).unwrap();
        assert!(
            sens.iter()
                .all(|p| p.within_cluster_std == 0.5 && p.range == 2.0),
            "{sens:?}"
        );
    }
}
