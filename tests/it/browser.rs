//! The dashboard in a real browser: runs `tests/browser/dashboard.mjs` (the study pages),
//! `tests/browser/linked-views.mjs` (one filter for every view), `tests/browser/note.mjs` (notes
//! and the stop rule), `tests/browser/forms.mjs` (the survey and campaign forms) and
//! `tests/browser/stress.mjs` (a selected point's stress test) and `tests/browser/robust.mjs`
//! (a robust study from the form, its whiskers and scenario table) with Node +
//! playwright-core driving Debian's Chromium against this build's `jetcodesign serve`. They need
//! the assets of `scripts/setup-assets.sh` and `/usr/bin/chromium`; without them the tests fail
//! under CI (`CI=true`) and say they are skipped elsewhere. Screenshots land under `artifacts/`
//! (`browser/`, `linked-views/`, `browser-note/`, `browser-forms/`, `browser-stress/`,
//! `browser-robust/`).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

/// One browser script at a time: each flies studies, and two at once would share the cores.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn chromium() -> PathBuf {
    std::env::var_os("CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"))
}

/// What the browser test needs that is not there, each with how to get it.
fn missing_prerequisites() -> Vec<String> {
    let mut missing = Vec::new();
    let node = Command::new("node").arg("--version").output();
    if !node.is_ok_and(|o| o.status.success()) {
        missing.push("node (apt-get install nodejs npm)".to_string());
    }
    if !chromium().is_file() {
        missing.push(format!(
            "{} (apt-get install chromium)",
            chromium().display()
        ));
    }
    let root = repo();
    for (file, how) in [
        (
            "web/node_modules/playwright-core/package.json",
            "scripts/setup-assets.sh",
        ),
        ("static/vendor/plotly.min.js", "scripts/setup-assets.sh"),
        ("static/vendor/meshcat.min.js", "scripts/setup-assets.sh"),
    ] {
        if !root.join(file).is_file() {
            missing.push(format!("{file} ({how})"));
        }
    }
    missing
}

/// Page scripts in `static/app/` that differ from their source in `web/src/`: a stale copy
/// would test old code.
fn stale_assets(root: &Path) -> Vec<String> {
    let src = root.join("web/src");
    let Ok(entries) = std::fs::read_dir(&src) else {
        return vec!["web/src is unreadable".into()];
    };
    entries
        .flatten()
        .filter(|e| e.path().is_file())
        .filter(|e| {
            let copy = root.join("static/app").join(e.file_name());
            std::fs::read(e.path()).ok() != std::fs::read(copy).ok()
        })
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect()
}

/// Runs `tests/browser/SCRIPT` against this build (skipped, or failed under CI, when a
/// prerequisite is missing).
fn run_script(test: &str, script: &str) {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let ci = std::env::var("CI").is_ok_and(|v| v == "true" || v == "1");
    let missing = missing_prerequisites();
    if !missing.is_empty() {
        let message = format!("browser test needs: {}", missing.join(", "));
        if ci {
            panic!("{message}");
        }
        eprintln!("SKIPPED (not under CI) {test}: {message}");
        return;
    }
    let root = repo();
    let stale = stale_assets(&root);
    assert!(
        stale.is_empty(),
        "static/app is out of date with web/src ({}): run scripts/setup-assets.sh",
        stale.join(", ")
    );
    let status = Command::new("node")
        .arg(root.join("tests/browser").join(script))
        .arg(env!("CARGO_BIN_EXE_jetcodesign"))
        .current_dir(&root)
        .env("CHROMIUM", chromium())
        .env("JC_REFERENCE_ROOT", jc_testkit::reference_root())
        .status()
        .expect("node runs");
    assert!(
        status.success(),
        "the browser test {script} failed ({status}); see its output above and artifacts/"
    );
}

#[test]
fn dashboard_in_chromium() {
    run_script("dashboard_in_chromium", "dashboard.mjs");
}

#[test]
fn survey_and_campaign_forms_in_chromium() {
    run_script("survey_and_campaign_forms_in_chromium", "forms.mjs");
}

/// The study page's linked views: one filter for every plot and table, in the URL, kept by
/// redraws (`tests/browser/linked-views.mjs`).
#[test]
fn linked_views_in_chromium() {
    run_script("linked_views_in_chromium", "linked-views.mjs");
}

/// A study's note and stop rule on the dashboard (`tests/browser/note.mjs`): the note's markup
/// shows as text everywhere, the early finish is shown with its reason.
#[test]
fn note_and_stop_rule_in_chromium() {
    run_script("note_and_stop_rule_in_chromium", "note.mjs");
}

/// The stress test of a selected point (`tests/browser/stress.mjs`): its scenario cloud on the
/// Pareto view, the histograms, and the worst scenario replayed beside the nominal flight.
#[test]
fn stress_test_in_chromium() {
    run_script("stress_test_in_chromium", "stress.mjs");
}

/// A robust study from the new-study form (`tests/browser/robust.mjs`): N = 0 refused under its
/// field, the whiskers of its points at the API's scenario min–max, a point's scenario table and
/// one of its scenarios replayed.
#[test]
fn robust_study_in_chromium() {
    run_script("robust_study_in_chromium", "robust.mjs");
}
