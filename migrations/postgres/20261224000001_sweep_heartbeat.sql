-- A sweep's heartbeat: the server running it (its holder) renews
-- `expires_at` while it runs; any server marks a running sweep whose
-- heartbeat lapsed interrupted (its server died). Sweeps from before have
-- none: their servers are gone.
ALTER TABLE sweeps ADD COLUMN holder TEXT;
ALTER TABLE sweeps ADD COLUMN expires_at TEXT;
