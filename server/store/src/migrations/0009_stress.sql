-- Stress tests of stored evaluations (`jetcodesign stress --study`, the dashboard's stress
-- test; docs/scenarios.md), one row per (evaluation, set, count, seed, alpha, jet flown). The
-- set's TOML text is kept so a hand-off bundle can carry it; jet_* is what the scenarios flew
-- (jc_study::scenarios::stress::JetResolution, the lab-nn network by path and SHA-256);
-- result_json is the result as the API returns it (statistics and per-scenario outcomes).
CREATE TABLE stress_results (
    id INTEGER PRIMARY KEY,
    study_id INTEGER NOT NULL REFERENCES studies (id) ON DELETE CASCADE,
    evaluation_id INTEGER NOT NULL REFERENCES evaluations (id) ON DELETE CASCADE,
    set_name TEXT NOT NULL,
    set_sha256 TEXT NOT NULL,
    set_toml TEXT NOT NULL,
    scenario_count INTEGER NOT NULL CHECK (scenario_count >= 1),
    scenario_seed INTEGER NOT NULL,
    alpha REAL NOT NULL CHECK (alpha > 0 AND alpha <= 1),
    jet_asked TEXT NOT NULL,
    jet_flown TEXT NOT NULL,
    jet_network_path TEXT,
    jet_network_sha256 TEXT,
    jet_note TEXT,
    result_json TEXT NOT NULL,
    created_at TEXT NOT NULL,
    CHECK ((jet_network_path IS NULL) = (jet_network_sha256 IS NULL))
);
-- The lookup key; a second result under it is not written (the flights are deterministic).
CREATE UNIQUE INDEX stress_results_key ON stress_results (
    evaluation_id, set_sha256, scenario_count, scenario_seed, alpha, jet_flown,
    coalesce(jet_network_sha256, '')
);
