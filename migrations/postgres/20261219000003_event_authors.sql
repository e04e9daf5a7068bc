-- Who did it: the server (its cell, host and process) that recorded each
-- event, for the audit of a cell or the fleet. Events from before name no
-- one.
ALTER TABLE session_events ADD COLUMN by_whom TEXT;
CREATE INDEX session_events_at ON session_events (at);
