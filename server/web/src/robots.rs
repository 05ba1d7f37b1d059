//! The robots this server co-designs, by name: `builtin` always, plus each `serve --model
//! NAME=URDF`. The API takes a robot's name, never a path (the server reads no path sent to it).

use std::collections::BTreeMap;
use std::sync::Arc;

use jc_design::Workbench;
use serde::Serialize;

/// Name of the built-in iRonCub-Mk3.
pub const BUILTIN: &str = "builtin";

/// Whether `name` may name a robot or a jet network: 1–64 letters, digits, `-`, `_`, `.`.
pub fn is_clean_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 64
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
}

/// Robots by name, built once at start-up.
#[derive(Debug, Clone)]
pub struct Robots(BTreeMap<String, Arc<Workbench>>);

/// A robot as `GET /api/robots` lists it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotItem {
    pub name: String,
    /// `builtin` or the URDF path (and the variation spec when not the built-in).
    pub source: String,
    pub sha256: String,
    /// Mesh files its visuals use (0 for the built-in's primitives).
    pub meshes: usize,
}

impl Default for Robots {
    fn default() -> Self {
        Self::new(Vec::new()).expect("the built-in alone is a valid set")
    }
}

impl Robots {
    /// The built-in robot plus `extra` (names: letters, digits, `-`, `_`, `.`; unique; not
    /// `builtin`).
    pub fn new(extra: Vec<(String, Workbench)>) -> Result<Self, String> {
        let mut map = BTreeMap::new();
        map.insert(BUILTIN.to_string(), Arc::new(Workbench::builtin()));
        for (name, bench) in extra {
            if !is_clean_name(&name) {
                return Err(format!(
                    "robot name '{name}' must be 1-64 letters, digits, '-', '_' or '.'"
                ));
            }
            if map.contains_key(&name) {
                return Err(format!(
                    "robot name '{name}' is given twice (or is the built-in's)"
                ));
            }
            map.insert(name, Arc::new(bench));
        }
        Ok(Self(map))
    }

    /// The robot of a name.
    pub fn get(&self, name: &str) -> Option<Arc<Workbench>> {
        self.0.get(name).cloned()
    }

    /// Every name, sorted.
    pub fn names(&self) -> Vec<&str> {
        self.0.keys().map(String::as_str).collect()
    }

    /// The list `GET /api/robots` returns.
    pub fn items(&self) -> Vec<RobotItem> {
        self.0
            .iter()
            .map(|(name, bench)| RobotItem {
                name: name.clone(),
                source: bench.source().describe(),
                sha256: bench.record().sha256.clone(),
                meshes: bench
                    .record()
                    .files
                    .iter()
                    .filter(|f| f.role == "mesh")
                    .count(),
            })
            .collect()
    }
}
