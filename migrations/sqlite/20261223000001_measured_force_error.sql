-- A trial's headline force figure is the learner's: the force error as it
-- acted on it (after the tare and the dead band). The measured one is kept
-- beside it. Trials stored before had only the measured one, as their
-- headline: it is copied over.
ALTER TABLE trials ADD COLUMN measured_mean_abs_force_error_n REAL;
UPDATE trials SET measured_mean_abs_force_error_n = mean_abs_force_error_n;
