-- The tuner's work on a session: after a trial (the one it identified the
-- robot from), the identified response, the measured and modelled
-- position, the current and recommended parameters with their simulated
-- errors (`report`, JSON), or why it could not tell (`reason`). A
-- tuning runs on one server (`holder`); one left running past its
-- time (its server died) reads as interrupted. Applying one is a change
-- of the session, in its history; `applied_at`, `applied_by` say when
-- and by whom (a person, or the tuner). Not copied by `silc db copy`:
-- the changes it made are, in the history.
CREATE TABLE tunings (
    id           INTEGER PRIMARY KEY,
    session_id   INTEGER NOT NULL REFERENCES sessions (id) ON DELETE CASCADE,
    trial        INTEGER NOT NULL,
    status       TEXT    NOT NULL,
    holder       TEXT    NOT NULL,
    report       TEXT,
    reason       TEXT,
    created_at   TEXT    NOT NULL,
    finished_at  TEXT,
    applied_at   TEXT,
    applied_by   TEXT
);
CREATE INDEX tunings_session ON tunings (session_id, id);
