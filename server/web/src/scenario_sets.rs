//! The scenario sets this server stress-tests with, by name: the built-in `lab` and each
//! `serve --scenarios NAME=FILE` (`docs/scenarios.md`). The API names a set, never a path, as it
//! names robots and jet networks; every file is read and checked once at start-up, so a bad set
//! stops `serve` instead of failing the first stress test.

use std::collections::BTreeMap;

use jc_study::scenarios::{BUILTIN_SETS, ScenarioSet};
use serde::Serialize;

use crate::robots::is_clean_name;

/// Sets by name, the built-in ones always among them: each with its hash and its TOML text
/// (a stored stress result keeps the text).
#[derive(Debug, Clone)]
pub struct ScenarioSets(BTreeMap<String, (ScenarioSet, String, String)>);

/// A set as `GET /api/flight-options` lists it (`scenario_sets`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScenarioSetItem {
    pub name: String,
    /// SHA-256 of the set's canonical form.
    pub hash: String,
    pub description: String,
    /// The plant jet the set asks for (`polynomial` or `lab-nn`).
    pub jet_plant: &'static str,
    /// Whether its scenarios fly the server's `--jet-nn` network (a `lab-nn` set on a server
    /// that has one); otherwise a `lab-nn` set flies the polynomial jet.
    pub uses_jet_nn: bool,
}

impl Default for ScenarioSets {
    fn default() -> Self {
        Self::load(Vec::new()).expect("the built-in scenario sets parse")
    }
}

impl ScenarioSets {
    /// The built-in sets plus the files of `(name, file)` pairs, each read and checked now.
    pub fn load(entries: Vec<(String, String)>) -> Result<Self, String> {
        let mut map = BTreeMap::new();
        for name in BUILTIN_SETS {
            let (set, text) = ScenarioSet::load_with_text(name).map_err(|e| e.to_string())?;
            let hash = set.hash();
            map.insert(name.to_string(), (set, hash, text));
        }
        for (name, file) in entries {
            if !is_clean_name(&name) {
                return Err(format!(
                    "scenario set name '{name}' must be 1-64 letters, digits, '-', '_' or '.'"
                ));
            }
            if map.contains_key(&name) {
                return Err(format!(
                    "scenario set name '{name}' is given twice (or is a built-in set)"
                ));
            }
            if !std::path::Path::new(&file).is_file() {
                return Err(format!("scenario set {name}: no such file {file}"));
            }
            let (set, text) = ScenarioSet::load_with_text(&file)
                .map_err(|e| format!("scenario set {name}: {e}"))?;
            let hash = set.hash();
            map.insert(name, (set, hash, text));
        }
        Ok(Self(map))
    }

    /// A set and its hash by name.
    pub fn get(&self, name: &str) -> Option<(&ScenarioSet, &str)> {
        self.0.get(name).map(|(s, h, _)| (s, h.as_str()))
    }

    /// A set's TOML text by name, as read at start-up.
    pub fn text(&self, name: &str) -> Option<&str> {
        self.0.get(name).map(|(_, _, t)| t.as_str())
    }

    /// Every name, sorted.
    pub fn names(&self) -> Vec<&str> {
        self.0.keys().map(String::as_str).collect()
    }

    /// The list `GET /api/flight-options` returns, on a server with (or without) a network.
    pub fn items(&self, has_network: bool) -> Vec<ScenarioSetItem> {
        self.0
            .iter()
            .map(|(name, (set, hash, _))| {
                let kind = set.jet_plant.kind;
                ScenarioSetItem {
                    name: name.clone(),
                    hash: hash.clone(),
                    description: set.description.clone(),
                    jet_plant: kind.name(),
                    uses_jet_nn: has_network && kind == jc_flight::JetPlantKind::LabNn,
                }
            })
            .collect()
    }
}
