-- silc's schema: robots, teaching sessions and everything they produce.
-- Times are UTC, ISO 8601 with milliseconds.

CREATE TABLE robots (
    id          INTEGER PRIMARY KEY,
    name        TEXT    NOT NULL UNIQUE,
    -- sim, arm or bridge
    kind        TEXT    NOT NULL CHECK (kind IN ('sim', 'arm', 'bridge')),
    -- where a bridge robot's driver connects
    address     TEXT,
    created_at  TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

CREATE TABLE sessions (
    id                  INTEGER PRIMARY KEY,
    name                TEXT    NOT NULL,
    robot_id            INTEGER NOT NULL REFERENCES robots (id),
    status              TEXT    NOT NULL DEFAULT 'active' CHECK (status IN ('active', 'archived')),
    -- the scenario: path, learner parameters, desired force, the simulated
    -- environment and speed profile (JSON, as `silc simulate --print-config`)
    config              TEXT    NOT NULL,
    -- safety limits (JSON)
    safety              TEXT    NOT NULL,
    -- below this mean |force error| (N) a trial suggests accepting
    accept_threshold_n  REAL    NOT NULL,
    -- incremented by every reset: trials before it are history
    epoch               INTEGER NOT NULL DEFAULT 0,
    created_at          TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    updated_at          TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

CREATE TABLE obstacles (
    id          INTEGER PRIMARY KEY,
    session_id  INTEGER NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    -- {"shape": …, "pass": "above"|"below"} (JSON)
    obstacle    TEXT    NOT NULL,
    created_at  TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
CREATE INDEX obstacles_session ON obstacles (session_id);

CREATE TABLE trials (
    id                      INTEGER PRIMARY KEY,
    session_id              INTEGER NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    number                  INTEGER NOT NULL,
    -- learning, or a demonstration (passive, no learning)
    kind                    TEXT    NOT NULL CHECK (kind IN ('learning', 'demonstration')),
    epoch                   INTEGER NOT NULL,
    status                  TEXT    NOT NULL CHECK (status IN ('running', 'completed', 'aborted', 'interrupted')),
    abort_reason            TEXT,
    started_at              TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    ended_at                TEXT,
    samples                 INTEGER NOT NULL DEFAULT 0,
    speed_m_s               REAL,
    mean_abs_force_error_n  REAL,
    rms_force_error_n       REAL,
    max_abs_force_error_n   REAL,
    rms_path_error_m        REAL,
    UNIQUE (session_id, number)
);

-- Samples in batches as written while the trial runs: `count` samples of
-- 11 little-endian f64 each (t, s, speed, position[2], velocity[2],
-- force[2], reference[2]).
CREATE TABLE sample_batches (
    trial_id   INTEGER NOT NULL REFERENCES trials (id) ON DELETE CASCADE,
    first_seq  INTEGER NOT NULL,
    count      INTEGER NOT NULL,
    data       BLOB    NOT NULL,
    PRIMARY KEY (trial_id, first_seq)
) WITHOUT ROWID;

-- The learned profile after a trial (JSON: per axis, the grid and values).
CREATE TABLE profiles (
    trial_id  INTEGER PRIMARY KEY REFERENCES trials (id) ON DELETE CASCADE,
    profile   TEXT    NOT NULL
);

CREATE TABLE accepted_paths (
    id            INTEGER PRIMARY KEY,
    session_id    INTEGER NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    version       INTEGER NOT NULL,
    trial_number  INTEGER,
    -- the nominal path and the learned offsets (JSON)
    path          TEXT    NOT NULL,
    created_at    TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    UNIQUE (session_id, version)
);
-- Accepted paths are immutable.
CREATE TRIGGER accepted_paths_immutable BEFORE UPDATE ON accepted_paths
BEGIN
    SELECT RAISE(ABORT, 'accepted paths are immutable');
END;

CREATE TABLE session_events (
    id          INTEGER PRIMARY KEY,
    session_id  INTEGER NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    -- created, accept, reset, parameters, obstacle, archive, demonstration
    kind        TEXT    NOT NULL,
    detail      TEXT    NOT NULL,
    at          TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
CREATE INDEX session_events_session ON session_events (session_id);
