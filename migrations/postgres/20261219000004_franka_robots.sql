-- Franka arms (`--robot franka:HOST`) are robots of their own kind.
ALTER TABLE robots DROP CONSTRAINT robots_kind_check;
ALTER TABLE robots ADD CONSTRAINT robots_kind_check CHECK (kind IN ('sim', 'arm', 'bridge', 'franka'));
