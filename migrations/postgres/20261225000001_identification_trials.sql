-- Identification trials (the robot's reference makes the identification
-- motion for the tuner; nothing is learned) are trials of their own kind.
ALTER TABLE trials DROP CONSTRAINT trials_kind_check;
ALTER TABLE trials ADD CONSTRAINT trials_kind_check CHECK (kind IN ('learning', 'demonstration', 'identification'));
