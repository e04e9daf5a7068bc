-- no-transaction
-- Franka arms (`--robot franka:HOST`) are robots of their own kind. SQLite
-- cannot change a CHECK constraint in place: the table is made again, with
-- foreign keys off so that the sessions and leases that point at it stay
-- as they are (SQLite's documented procedure for a schema change), all in
-- one transaction.
PRAGMA foreign_keys = OFF;
BEGIN;
CREATE TABLE robots_new (
    id          INTEGER PRIMARY KEY,
    name        TEXT    NOT NULL UNIQUE,
    -- sim, arm, bridge or franka
    kind        TEXT    NOT NULL CHECK (kind IN ('sim', 'arm', 'bridge', 'franka')),
    -- where a bridge robot's driver connects, or a Franka arm's FCI address
    address     TEXT,
    created_at  TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
INSERT INTO robots_new (id, name, kind, address, created_at)
    SELECT id, name, kind, address, created_at FROM robots;
DROP TABLE robots;
ALTER TABLE robots_new RENAME TO robots;
COMMIT;
PRAGMA foreign_keys = ON;
