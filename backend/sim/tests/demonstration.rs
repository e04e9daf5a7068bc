//! A demonstration records the path the person guides, well damped: on the
//! two-obstacle preset the robot follows the simulated person's wanted path
//! closely, does not swing, and passes both obstacles on the side they are
//! passed on.

use silc_sim::{Method, Obstacle, RunOptions, Shape, built_in};

#[test]
fn a_demonstration_follows_the_guided_path_well_damped_and_clear_of_the_obstacles() {
    let config = built_in("teach-two-obstacles").unwrap();
    let r = silc_sim::run(
        &config,
        Method::Passive,
        RunOptions {
            iterations: Some(1),
            record_every: Some(1),
            ..RunOptions::default()
        },
    )
    .unwrap();
    let it = &r.iterations[0];
    assert_eq!(it.status, "completed");
    // The robot starts on the nominal, 9 mm below where the person wants
    // it on a path rising as steeply as it advances; from the first 3 cm
    // on it stays within 1 cm of the path the person guides it along (who
    // leads, aiming a reaction time ahead), and within 5 mm rms.
    let errors: Vec<(f64, f64)> = it
        .samples
        .iter()
        .zip(&it.targets_m)
        .map(|(s, t)| (s.s_m, s.position_m[0] - t[0]))
        .collect();
    let worst = errors
        .iter()
        .filter(|(s, _)| *s >= 0.03)
        .map(|(_, e)| e.abs())
        .fold(0.0, f64::max);
    assert!(worst < 0.01, "{worst} m off the wanted path");
    assert!(it.rms_path_error_m < 0.005, "{} m rms", it.rms_path_error_m);
    // Well damped: past where the wanted path levels off over the first
    // obstacle, the robot overshoots it by under 5 mm and settles.
    let over = errors
        .iter()
        .filter(|(s, _)| (0.08..0.16).contains(s))
        .map(|(_, e)| *e)
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(over < 0.005, "overshoots by {over} m");
    // Clear of both obstacles, on the side each is passed.
    let obstacles: Vec<Obstacle> = match &config.environment {
        silc_sim::EnvironmentSpec::Teacher(t) => t.obstacles.clone(),
        other => panic!("a teacher, not {other:?}"),
    };
    assert_eq!(obstacles.len(), 2);
    for s in &it.samples {
        let at = [0.5 + s.s_m, s.position_m[0]];
        for o in &obstacles {
            let inside = match o.shape {
                Shape::Rectangle { center_m, size_m } => {
                    (at[0] - center_m[0]).abs() <= size_m[0] / 2.0
                        && (at[1] - center_m[1]).abs() <= size_m[1] / 2.0
                }
                Shape::Circle { center_m, radius_m } => {
                    (at[0] - center_m[0]).hypot(at[1] - center_m[1]) <= radius_m
                }
            };
            assert!(!inside, "through {o:?} at s = {}", s.s_m);
        }
    }
}
