-- Steady-state studies (jc_study::runner::steady): every child is recorded with its genome
-- when it is submitted (child k of the study is evaluation generation 1 + k / population,
-- index k % population), so that a resumed run re-submits exactly the children that were in
-- flight. Generational studies write nothing here.
CREATE TABLE steady_submissions (
    study_id INTEGER NOT NULL REFERENCES studies (id) ON DELETE CASCADE,
    child INTEGER NOT NULL,
    genes_json TEXT NOT NULL,
    submitted_at TEXT NOT NULL,
    PRIMARY KEY (study_id, child)
);
