-- A trial the operator discarded: it stays in the history, and the learned
-- profile of before it is the session's again.
ALTER TABLE trials ADD COLUMN discarded_at TEXT;
