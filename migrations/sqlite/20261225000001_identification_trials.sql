-- no-transaction
-- Identification trials (the robot's reference makes the identification
-- motion for the tuner; nothing is learned) are trials of their own kind.
-- SQLite cannot change a CHECK constraint in place: the table is made
-- again, with foreign keys off so that the samples, profiles and stop
-- requests that point at it stay as they are (SQLite's documented
-- procedure for a schema change), all in one transaction.
PRAGMA foreign_keys = OFF;
BEGIN;
CREATE TABLE trials_new (
    id                      INTEGER PRIMARY KEY,
    session_id              INTEGER NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    number                  INTEGER NOT NULL,
    -- learning, a demonstration (passive, no learning) or an
    -- identification (the identification motion, no learning)
    kind                    TEXT    NOT NULL CHECK (kind IN ('learning', 'demonstration', 'identification')),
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
    deadline_misses         INTEGER,
    live_dropped            INTEGER,
    discarded_at            TEXT,
    measured_mean_abs_force_error_n REAL,
    true_mean_abs_force_error_n     REAL,
    UNIQUE (session_id, number)
);
INSERT INTO trials_new (id, session_id, number, kind, epoch, status, abort_reason, started_at,
        ended_at, samples, speed_m_s, mean_abs_force_error_n, rms_force_error_n,
        max_abs_force_error_n, rms_path_error_m, deadline_misses, live_dropped, discarded_at,
        measured_mean_abs_force_error_n, true_mean_abs_force_error_n)
    SELECT id, session_id, number, kind, epoch, status, abort_reason, started_at,
        ended_at, samples, speed_m_s, mean_abs_force_error_n, rms_force_error_n,
        max_abs_force_error_n, rms_path_error_m, deadline_misses, live_dropped, discarded_at,
        measured_mean_abs_force_error_n, true_mean_abs_force_error_n FROM trials;
DROP TABLE trials;
ALTER TABLE trials_new RENAME TO trials;
COMMIT;
PRAGMA foreign_keys = ON;
