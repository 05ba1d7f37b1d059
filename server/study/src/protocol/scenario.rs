//! One scenario of a robust evaluation as a batch request flies it (`"scenario"` of a request,
//! docs/optimization.md "Robust objectives"): the worker draws the study's N scenarios of the
//! set with its seed on the realised design, exactly as the in-process evaluator does, and
//! flies scenario `index` alone with the set's plant jet.

use jc_flight::{FlightOptions, Perturbation};
use jc_model::Robot;
use serde::{Deserialize, Serialize};

use crate::scenarios::stress::scenario_options;
use crate::scenarios::{MAX_SCENARIOS, ScenarioSet};

/// `"scenario"` of a request: which scenario of which draw to fly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioRequest {
    /// The scenario set, whole (its JSON form, as a study stores it).
    pub set: ScenarioSet,
    /// The set's content hash ([`ScenarioSet::hash`]): a worker whose reading of `set` hashes
    /// otherwise refuses the request, so it never flies other scenarios than the study's.
    pub set_sha256: String,
    /// N, the number of scenarios drawn.
    pub count: usize,
    /// The draw's seed.
    pub seed: u64,
    /// Which scenario of the draw this request flies (0 to N − 1).
    pub index: usize,
}

/// What a result says about the scenario it flew (`"scenario"` of a result).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioEcho {
    pub index: usize,
    pub set_sha256: String,
    /// Whether the scenario was drawn. When false (the design did not realise, or the set
    /// could not be drawn on it) `error` is the whole evaluation's, the same for every scenario.
    pub drawn: bool,
}

impl ScenarioRequest {
    /// Checks the hash, the count and the index; on error, the field at fault and why.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        let hash = self.set.hash();
        if hash != self.set_sha256 {
            return Err((
                "scenario.set_sha256",
                format!(
                    "the scenario set '{}' hashes to {hash} here, not {}: the worker would fly other scenarios than the study (is it another version of jetcodesign?)",
                    self.set.name, self.set_sha256
                ),
            ));
        }
        if self.count == 0 || self.count > MAX_SCENARIOS {
            return Err((
                "scenario.count",
                format!("{} must be 1 to {MAX_SCENARIOS}", self.count),
            ));
        }
        if self.index >= self.count {
            return Err((
                "scenario.index",
                format!(
                    "{} is not a scenario of a draw of {} (0 to {})",
                    self.index,
                    self.count,
                    self.count - 1
                ),
            ));
        }
        Ok(())
    }

    /// The flight options of the set's scenarios over the request's `base` options
    /// ([`scenario_options`], the network of `base` for a `lab-nn` set).
    pub fn options(&self, base: &FlightOptions) -> FlightOptions {
        scenario_options(&self.set, base, base.jet_nn.as_deref()).0
    }

    /// Scenario `index` of the draw on `robot`; the error is the evaluation's (`scenarios: …`,
    /// as the in-process evaluator words it).
    pub fn perturbation(&self, robot: &Robot) -> Result<Perturbation, String> {
        let mut drawn = crate::scenarios::draw(&self.set, self.count, self.seed, robot)
            .map_err(|e| format!("scenarios: {e}"))?;
        Ok(drawn.swap_remove(self.index))
    }

    /// The echo of this request's scenario in its result.
    pub fn echo(&self, drawn: bool) -> ScenarioEcho {
        ScenarioEcho {
            index: self.index,
            set_sha256: self.set_sha256.clone(),
            drawn,
        }
    }
}
