-- How well the control loop kept time in each trial.
ALTER TABLE trials ADD COLUMN deadline_misses INTEGER;
ALTER TABLE trials ADD COLUMN live_dropped INTEGER;
