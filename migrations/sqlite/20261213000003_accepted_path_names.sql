-- The operator names an accepted path and may say why it was accepted.
ALTER TABLE accepted_paths ADD COLUMN name TEXT;
ALTER TABLE accepted_paths ADD COLUMN comment TEXT;
