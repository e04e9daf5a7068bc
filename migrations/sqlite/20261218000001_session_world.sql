-- A session is its teaching model (path, impedance, λ, fd(s), grid,
-- initial path, limits, robustness, planned pace); a session on a
-- simulated robot adds a world (environment, a person's pace, noise, the
-- simulated robot's model). Until now both lived in `config`: split them.
ALTER TABLE sessions ADD COLUMN world TEXT;

UPDATE sessions SET world = json_remove(config,
        '$.path', '$.impedance', '$.learning_rate_m_n', '$.min_speed_m_s',
        '$.stop_speed_m_s', '$.reference_time_constant_s', '$.grid_cell_m',
        '$.desired_force_n', '$.initial_path_m', '$.rate_hz', '$.safety',
        '$.robustness')
    WHERE robot_id IN (SELECT id FROM robots WHERE kind IN ('sim', 'arm'));

-- A planned pace is the session's, a person's pace the world's.
UPDATE sessions SET world = json_remove(world, '$.speed')
    WHERE world IS NOT NULL
      AND coalesce(json_extract(world, '$.speed.kind'), '') <> 'human_like';
UPDATE sessions SET config = json_remove(config, '$.speed')
    WHERE coalesce(json_extract(config, '$.speed.kind'), '') = 'human_like';

UPDATE sessions SET config = json_remove(config,
        '$.name', '$.description', '$.environment', '$.iterations',
        '$.force_noise_n', '$.seed', '$.robot_impedance', '$.rbfnn',
        '$.realism', '$.pushes');
