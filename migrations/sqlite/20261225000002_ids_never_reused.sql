-- no-transaction
-- An id the API gave out is never given to another row: a session, an
-- obstacle or an audit event deleted (a session's DELETE, an obstacle's,
-- their cascade) leaves its id retired. SQLite's `INTEGER PRIMARY KEY`
-- hands out the largest id + 1, so the id of the newest row deleted came
-- back for the next one (a tab still showing deleted session 5 then drove
-- a new session 5; a client's DELETE of obstacle 3 hit the one added after
-- it); `AUTOINCREMENT` never reuses one (PostgreSQL's identities never
-- did). SQLite cannot add it in place: each table is made again, with
-- foreign keys off so that every row pointing at it stays as it is
-- (SQLite's documented procedure for a schema change), in one transaction.
PRAGMA foreign_keys = OFF;
BEGIN;

CREATE TABLE sessions_new (
    id                  INTEGER PRIMARY KEY AUTOINCREMENT,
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
    updated_at          TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    world               TEXT,
    origin              TEXT
);
INSERT INTO sessions_new (id, name, robot_id, status, config, safety, accept_threshold_n, epoch,
        created_at, updated_at, world, origin)
    SELECT id, name, robot_id, status, config, safety, accept_threshold_n, epoch,
        created_at, updated_at, world, origin FROM sessions;
DROP TABLE sessions;
ALTER TABLE sessions_new RENAME TO sessions;
CREATE UNIQUE INDEX sessions_origin ON sessions (origin);

CREATE TABLE obstacles_new (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    session_id  INTEGER NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    -- {"shape": …, "pass": "above"|"below"} (JSON)
    obstacle    TEXT    NOT NULL,
    created_at  TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
INSERT INTO obstacles_new (id, session_id, obstacle, created_at)
    SELECT id, session_id, obstacle, created_at FROM obstacles;
DROP TABLE obstacles;
ALTER TABLE obstacles_new RENAME TO obstacles;
CREATE INDEX obstacles_session ON obstacles (session_id);

CREATE TABLE session_events_new (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    session_id  INTEGER NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    -- one of storage's EVENT_KINDS
    kind        TEXT    NOT NULL,
    detail      TEXT    NOT NULL,
    at          TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    by_whom     TEXT,
    person      TEXT
);
INSERT INTO session_events_new (id, session_id, kind, detail, at, by_whom, person)
    SELECT id, session_id, kind, detail, at, by_whom, person FROM session_events;
DROP TABLE session_events;
ALTER TABLE session_events_new RENAME TO session_events;
CREATE INDEX session_events_session ON session_events (session_id);
CREATE INDEX session_events_at ON session_events (at);

COMMIT;
PRAGMA foreign_keys = ON;
