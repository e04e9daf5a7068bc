-- A fleet of servers on one database (PostgreSQL; SQLite keeps the same
-- tables so that both engines answer alike).

-- Which server drives a robot: renewed while it lives, taken over once it
-- has expired. `holder` names the server (its cell, host and process).
CREATE TABLE robot_leases (
    robot_id     INTEGER PRIMARY KEY REFERENCES robots (id) ON DELETE CASCADE,
    holder       TEXT    NOT NULL,
    acquired_at  TEXT    NOT NULL,
    expires_at   TEXT    NOT NULL
);

-- A copied session's origin (`silc db copy`): the source database's id and
-- the session's id there; copied once.
ALTER TABLE sessions ADD COLUMN origin TEXT;
CREATE UNIQUE INDEX sessions_origin ON sessions (origin);

-- This database's identity, for `origin` when it is copied elsewhere.
CREATE TABLE database_identity (
    id  TEXT NOT NULL
);
