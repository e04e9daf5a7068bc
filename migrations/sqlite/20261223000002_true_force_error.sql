-- On a simulated robot the force before its sensor is known: the trial's
-- mean |f − fd| of it is kept beside the learner's and the measured figure
-- (none for real robots, and for trials stored before).
ALTER TABLE trials ADD COLUMN true_mean_abs_force_error_n REAL;
