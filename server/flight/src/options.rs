//! Model-fidelity options of a flight: which jet the plant integrates and which prediction
//! model the MPC uses. Plain, serialisable data so studies and batch requests can store what a
//! flight was flown with; the defaults are the project's original choices (polynomial plant jet
//! with exact thrust feedback, MPC with the attitude terms), under which flights are unchanged.

use std::path::PathBuf;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::lab_jet::checkpoint::CheckpointError;
use crate::lab_jet::net::LabJetNet;
pub use crate::mpc::model::MpcModel;

jc_model::named_enum! {
    /// The jet model the plant integrates.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub enum JetPlantKind("jet plant") {
        /// The MPC's own second-order polynomial, its state fed back exactly.
        #[default]
        Polynomial = "polynomial",
        /// The lab's neural network fed its own thrust, with the EKF whose estimate is applied and
        /// measured (needs [`FlightOptions::jet_nn`]).
        LabNn = "lab-nn",
    }
}

/// Options that are not valid together, or a network that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum OptionsError {
    #[error("jet plant lab-nn needs the network checkpoint (--jet-nn FILE / \"jet_nn\")")]
    MissingNetwork,
    #[error("a jet network checkpoint ({0}) is only used with jet plant lab-nn")]
    UnusedNetwork(PathBuf),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
}

/// Plant and controller model choices of a flight.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FlightOptions {
    pub jet_plant: JetPlantKind,
    /// The lab's checkpoint (`model_7.pth`) for `lab-nn`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub jet_nn: Option<PathBuf>,
    pub mpc_model: MpcModel,
}

impl FlightOptions {
    /// Checks the combination without reading any file.
    pub fn validate(&self) -> Result<(), OptionsError> {
        match (self.jet_plant, &self.jet_nn) {
            (JetPlantKind::LabNn, None) => Err(OptionsError::MissingNetwork),
            (JetPlantKind::Polynomial, Some(p)) => Err(OptionsError::UnusedNetwork(p.clone())),
            _ => Ok(()),
        }
    }

    /// The network the plant needs (`None` for the polynomial plant), read from its checkpoint.
    pub fn load_network(&self) -> Result<Option<Arc<LabJetNet>>, OptionsError> {
        self.validate()?;
        match &self.jet_nn {
            Some(path) if self.jet_plant == JetPlantKind::LabNn => {
                Ok(Some(Arc::new(LabJetNet::load(path)?)))
            }
            _ => Ok(None),
        }
    }

    /// `plant × controller`, e.g. `lab-nn × attitude`.
    pub fn label(&self) -> String {
        format!("{} × {}", self.jet_plant, self.mpc_model)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serde_names_defaults_and_validation() {
        let d: FlightOptions = serde_json::from_str("{}").unwrap();
        assert_eq!(d, FlightOptions::default());
        assert_eq!(
            serde_json::to_string(&d).unwrap(),
            r#"{"jet_plant":"polynomial","mpc_model":"attitude"}"#
        );
        let o: FlightOptions = serde_json::from_str(
            r#"{"jet_plant": "lab-nn", "jet_nn": "m.pth", "mpc_model": "lab"}"#,
        )
        .unwrap();
        assert_eq!(o.jet_plant, JetPlantKind::LabNn);
        assert_eq!(o.mpc_model, MpcModel::Lab);
        assert!(o.validate().is_ok());
        assert_eq!(o.label(), "lab-nn × lab");
        assert!(serde_json::from_str::<FlightOptions>(r#"{"jet_plant": "nn"}"#).is_err());
        assert!(serde_json::from_str::<FlightOptions>(r#"{"jetplant": "lab-nn"}"#).is_err());
        let no_file = FlightOptions {
            jet_plant: JetPlantKind::LabNn,
            ..Default::default()
        };
        assert!(matches!(
            no_file.validate(),
            Err(OptionsError::MissingNetwork)
        ));
        let stray = FlightOptions {
            jet_nn: Some("m.pth".into()),
            ..Default::default()
        };
        assert!(matches!(
            stray.validate(),
            Err(OptionsError::UnusedNetwork(_))
        ));
        assert_eq!("lab-nn".parse::<JetPlantKind>(), Ok(JetPlantKind::LabNn));
        assert!("lab".parse::<JetPlantKind>().is_err());
        assert_eq!("lab".parse::<MpcModel>(), Ok(MpcModel::Lab));
    }
}
