-- Schema version 1 of the jetcodesign study database.

-- A design set: the DoE settings it was sampled with and a hash of its designs (the designs
-- themselves are regenerated from the settings; the hash proves a regeneration is the same set).
CREATE TABLE design_sets (
    id INTEGER PRIMARY KEY,
    settings_json TEXT NOT NULL,
    design_count INTEGER NOT NULL,
    content_hash TEXT NOT NULL,
    created_at TEXT NOT NULL,
    UNIQUE (settings_json, content_hash)
);

-- A clustering of a design set: its settings, a hash of the assignment, and the representatives
-- a study searches over (JSON array indexed by cluster).
CREATE TABLE clusterings (
    id INTEGER PRIMARY KEY,
    design_set_id INTEGER NOT NULL REFERENCES design_sets (id),
    settings_json TEXT NOT NULL,
    cluster_count INTEGER NOT NULL,
    content_hash TEXT NOT NULL,
    representatives_json TEXT NOT NULL,
    created_at TEXT NOT NULL,
    UNIQUE (design_set_id, settings_json, content_hash)
);

CREATE TABLE studies (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL,
    preset TEXT NOT NULL,
    config_json TEXT NOT NULL,
    seed INTEGER NOT NULL,
    state TEXT NOT NULL
        CHECK (state IN ('queued', 'running', 'stopped', 'finished', 'failed')),
    stop_requested INTEGER NOT NULL DEFAULT 0,
    clustering_id INTEGER NOT NULL REFERENCES clusterings (id),
    population_size INTEGER NOT NULL,
    generations INTEGER NOT NULL,
    -- Hypervolume reference point (MSE_total m², E J); NULL until fixed.
    reference_mse_total_m2 REAL,
    reference_energy_j REAL,
    runner_pid INTEGER,
    error TEXT,
    created_at TEXT NOT NULL,
    updated_at TEXT NOT NULL
);

-- Every finished evaluation, written as soon as it finishes.
CREATE TABLE evaluations (
    id INTEGER PRIMARY KEY,
    study_id INTEGER NOT NULL REFERENCES studies (id) ON DELETE CASCADE,
    generation INTEGER NOT NULL,
    idx INTEGER NOT NULL,
    genes_json TEXT NOT NULL,
    design_id INTEGER NOT NULL,
    cluster INTEGER NOT NULL,
    weights_json TEXT NOT NULL,
    -- NULL for infeasible evaluations: a failed flight has no objective values.
    mse_total_m2 REAL,
    energy_j REAL,
    feasible INTEGER NOT NULL CHECK (feasible IN (0, 1)),
    violation REAL NOT NULL,
    diagnostics_json TEXT NOT NULL,
    wall_s REAL NOT NULL,
    finished_at TEXT NOT NULL,
    UNIQUE (study_id, generation, idx),
    CHECK (feasible = 0 OR (mse_total_m2 IS NOT NULL AND energy_j IS NOT NULL AND violation = 0)),
    CHECK (feasible = 1 OR (mse_total_m2 IS NULL AND energy_j IS NULL AND violation > 0))
);

-- A generation, written when it closes: the surviving population (best first) and its hypervolume.
CREATE TABLE generations (
    study_id INTEGER NOT NULL REFERENCES studies (id) ON DELETE CASCADE,
    generation INTEGER NOT NULL,
    population_json TEXT NOT NULL,
    rng_json TEXT NOT NULL,
    hypervolume REAL NOT NULL,
    front_size INTEGER NOT NULL,
    closed_at TEXT NOT NULL,
    PRIMARY KEY (study_id, generation)
);

-- Replay logs, recorded on demand.
CREATE TABLE flight_logs (
    evaluation_id INTEGER PRIMARY KEY REFERENCES evaluations (id) ON DELETE CASCADE,
    format TEXT NOT NULL,
    data BLOB NOT NULL,
    created_at TEXT NOT NULL
);
