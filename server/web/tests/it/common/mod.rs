//! The dashboard as every web test starts it: one set-up of the server on a directory (its
//! database `studies.db`, its static root `static/` with an `app/` folder), with the options a
//! test changes; requests go through jc-testkit's in-process helpers, re-exported here.
//!
//! The set-up lives here rather than in jc-testkit because it needs jc-web itself: a kit
//! feature depending on jc-web would make jc-web's tests depend on jc-web through the kit.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use axum::Router;
use jc_web::jet_networks::JetNetworks;
use jc_web::robots::Robots;
use jc_web::{AppState, Manager, Security};

pub use jc_testkit::web::{Reply, call, request, send, serve_on_loopback, wait_for};

/// A server in process: its state (the study manager, the database path) and its router.
pub struct TestServer {
    pub state: Arc<AppState>,
    pub app: Router,
}

/// The options of a [`TestServer`] before it starts ([`server`]).
pub struct Setup {
    dir: PathBuf,
    security: Security,
    max_running: usize,
    robots: Option<Robots>,
    jet_networks: Option<JetNetworks>,
    scenario_sets: Option<jc_web::scenario_sets::ScenarioSets>,
}

/// A server on `dir`: loopback, one study at a time, the built-in robot, no jet networks
/// (as `jetcodesign serve` starts by default).
pub fn server(dir: &Path) -> Setup {
    Setup {
        dir: dir.to_path_buf(),
        security: Security::loopback(),
        max_running: 1,
        robots: None,
        jet_networks: None,
        scenario_sets: None,
    }
}

impl Setup {
    pub fn security(mut self, security: Security) -> Self {
        self.security = security;
        self
    }

    pub fn max_running(mut self, max_running: usize) -> Self {
        self.max_running = max_running;
        self
    }

    pub fn robots(mut self, robots: Robots) -> Self {
        self.robots = Some(robots);
        self
    }

    pub fn jet_networks(mut self, jet_networks: JetNetworks) -> Self {
        self.jet_networks = Some(jet_networks);
        self
    }

    /// The sets `serve --scenarios` would offer (with the built-in ones).
    pub fn scenario_sets(mut self, sets: jc_web::scenario_sets::ScenarioSets) -> Self {
        self.scenario_sets = Some(sets);
        self
    }

    /// Starts the study manager on the database (re-queuing what it left running or queued)
    /// and builds the router.
    pub fn start(self) -> TestServer {
        let db = self.dir.join("studies.db");
        let root = self.dir.join("static");
        std::fs::create_dir_all(root.join("app")).expect("the static root");
        let manager = Manager::start(&db, self.max_running).expect("the study manager starts");
        let mut state = AppState::new(db, root, manager, self.security);
        if let Some(robots) = self.robots {
            state = state.with_robots(robots);
        }
        if let Some(networks) = self.jet_networks {
            state = state.with_jet_networks(networks);
        }
        if let Some(sets) = self.scenario_sets {
            state = state.with_scenario_sets(sets);
        }
        let state = Arc::new(state);
        let app = jc_web::app(Arc::clone(&state));
        TestServer { state, app }
    }
}
