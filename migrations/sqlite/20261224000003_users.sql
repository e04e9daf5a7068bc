-- People: accounts with a role (viewer < operator < engineer < admin), the
-- browser's logins and the scripts' tokens. A password is stored as its
-- Argon2id hash (a PHC string); a login's cookie and a token only as the
-- SHA-256 of their random secret (256 bits: no dictionary to guess from).
-- Every server of a fleet checks them here at every request, so that a
-- disabled account stops working at once everywhere.
CREATE TABLE users (
    id             INTEGER PRIMARY KEY,
    name           TEXT    NOT NULL UNIQUE,
    role           TEXT    NOT NULL CHECK (role IN ('viewer', 'operator', 'engineer', 'admin')),
    password_hash  TEXT    NOT NULL,
    created_at     TEXT    NOT NULL,
    disabled_at    TEXT
);

CREATE TABLE user_logins (
    id           INTEGER PRIMARY KEY,
    user_id      INTEGER NOT NULL REFERENCES users (id) ON DELETE CASCADE,
    secret_hash  TEXT    NOT NULL UNIQUE,
    created_at   TEXT    NOT NULL,
    expires_at   TEXT    NOT NULL,
    ended_at     TEXT
);

CREATE TABLE user_tokens (
    id           INTEGER PRIMARY KEY,
    user_id      INTEGER NOT NULL REFERENCES users (id) ON DELETE CASCADE,
    secret_hash  TEXT    NOT NULL UNIQUE,
    label        TEXT    NOT NULL,
    created_at   TEXT    NOT NULL,
    revoked_at   TEXT
);

-- The person on whose behalf an event was recorded (`by_whom` stays the
-- server): null where nobody logged in (an open station, the server's own
-- token, the server itself).
ALTER TABLE session_events ADD COLUMN person TEXT;
