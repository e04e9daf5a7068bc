-- The tuning lab: a sweep of a session's variants, its report (heat map,
-- recommendation, the environment estimate) and a row per variant as CSV.
CREATE TABLE sweeps (
    id            INTEGER PRIMARY KEY,
    session_id    INTEGER NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    status        TEXT    NOT NULL CHECK (status IN ('running', 'completed', 'failed', 'interrupted')),
    -- What was asked (JSON): the sweep's fields and the backend.
    request       TEXT    NOT NULL,
    -- What ran it: gpu or cpu, and the adapter or threads.
    backend       TEXT,
    device        TEXT,
    error         TEXT,
    -- The report (JSON).
    report        TEXT,
    variants_csv  TEXT,
    seconds       REAL,
    created_at    TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    finished_at   TEXT
);
CREATE INDEX sweeps_session ON sweeps (session_id, id);
