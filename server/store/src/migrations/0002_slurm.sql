-- Schema version 2: how a study's evaluations are executed, and its Slurm array tasks.
-- Nothing here takes part in a study's results: the evaluations table is the same whichever
-- executor filled it.

-- The executor a study runs on (no row: the local thread pool), so that a resume from the CLI
-- or the dashboard uses the same one. settings_json holds the executor's options.
CREATE TABLE study_executors (
    study_id INTEGER PRIMARY KEY REFERENCES studies (id) ON DELETE CASCADE,
    kind TEXT NOT NULL CHECK (kind IN ('local', 'slurm')),
    settings_json TEXT NOT NULL,
    updated_at TEXT NOT NULL
);

-- One chunk of a generation's evaluations, run as one Slurm array task whose array index is
-- the chunk number (a re-submission is a new job array holding only that index).
CREATE TABLE slurm_tasks (
    study_id INTEGER NOT NULL REFERENCES studies (id) ON DELETE CASCADE,
    generation INTEGER NOT NULL,
    chunk INTEGER NOT NULL,
    -- JSON array of the evaluation indices (within the generation) the chunk evaluates.
    indices_json TEXT NOT NULL,
    -- The job array of the latest submission; NULL before the first one.
    job_id TEXT,
    state TEXT NOT NULL
        CHECK (state IN ('new', 'pending', 'running', 'ingested', 'failed', 'cancelled', 'lost')),
    -- The last state Slurm reported for the task (PENDING, RUNNING, COMPLETED, FAILED, ...).
    slurm_state TEXT,
    submissions INTEGER NOT NULL DEFAULT 0,
    failures INTEGER NOT NULL DEFAULT 0,
    updated_at TEXT NOT NULL,
    PRIMARY KEY (study_id, generation, chunk)
);
