//! The lab jet networks this server flies with, by name: each `serve --jet-nn NAME=FILE`. The
//! API names a network (`jet_nn` of `POST /api/studies`), never a path, for the same reason
//! it names robots: the server reads no path sent to it. Every checkpoint is read once at
//! start-up, so a bad file stops `serve` instead of failing the first flight of a study.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use jc_flight::LabJetNet;
use serde::Serialize;

use crate::robots::is_clean_name;

/// Checkpoints by name (none by default: then only the polynomial plant is offered).
#[derive(Debug, Clone, Default)]
pub struct JetNetworks(BTreeMap<String, PathBuf>);

/// A network as `GET /api/flight-options` lists it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JetNetworkItem {
    pub name: String,
    /// The checkpoint on the server (absolute).
    pub path: PathBuf,
}

impl JetNetworks {
    /// The networks of `(name, checkpoint)` pairs, each checkpoint read (and so checked) now.
    pub fn load(entries: Vec<(String, PathBuf)>) -> Result<Self, String> {
        let mut map = BTreeMap::new();
        for (name, path) in entries {
            if !is_clean_name(&name) {
                return Err(format!(
                    "jet network name '{name}' must be 1-64 letters, digits, '-', '_' or '.'"
                ));
            }
            if map.contains_key(&name) {
                return Err(format!("jet network name '{name}' is given twice"));
            }
            let absolute = std::path::absolute(&path)
                .map_err(|e| format!("jet network {name}: {}: {e}", path.display()))?;
            LabJetNet::load(&absolute).map_err(|e| format!("jet network {name}: {e}"))?;
            map.insert(name, absolute);
        }
        Ok(Self(map))
    }

    /// The checkpoint of a name.
    pub fn get(&self, name: &str) -> Option<&Path> {
        self.0.get(name).map(PathBuf::as_path)
    }

    /// Every name, sorted.
    pub fn names(&self) -> Vec<&str> {
        self.0.keys().map(String::as_str).collect()
    }

    /// The only network, when there is exactly one (what `jet_nn` defaults to).
    pub fn only(&self) -> Option<&str> {
        match self.names().as_slice() {
            [one] => Some(one),
            _ => None,
        }
    }

    /// The name a stored checkpoint path goes by on this server, if any.
    pub fn name_of(&self, path: &Path) -> Option<&str> {
        self.0
            .iter()
            .find(|(_, p)| p.as_path() == path)
            .map(|(n, _)| n.as_str())
    }

    /// The list `GET /api/flight-options` returns.
    pub fn items(&self) -> Vec<JetNetworkItem> {
        self.0
            .iter()
            .map(|(name, path)| JetNetworkItem {
                name: name.clone(),
                path: path.clone(),
            })
            .collect()
    }
}
