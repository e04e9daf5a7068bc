-- Stop from any station: a request to stop a running trial, made at a
-- server that does not drive the trial's robot (a person at another cell).
-- The server driving the robot looks for its robots' unsettled requests
-- while it runs a trial, stops the trial and settles the request (when,
-- and what came of it). Requests are not copied by `silc db copy`: they
-- matter only while their trial runs.
CREATE TABLE stop_requests (
    id            INTEGER PRIMARY KEY,
    trial_id      INTEGER NOT NULL REFERENCES trials (id) ON DELETE CASCADE,
    robot_id      INTEGER NOT NULL REFERENCES robots (id) ON DELETE CASCADE,
    by_whom       TEXT    NOT NULL,
    station       TEXT    NOT NULL,
    requested_at  TEXT    NOT NULL,
    settled_at    TEXT,
    outcome       TEXT
);
CREATE INDEX stop_requests_unsettled ON stop_requests (robot_id) WHERE settled_at IS NULL;
