//! The tuner on a robot outside every preset (40 ms of delay, a 30 ms
//! first-order lag, a sensor with 0.5 N of bias and 0.3 N of noise): the
//! teaching preset unmodified against what the tuner recommends for it.

use silc_lab::identify::{Lag, Sensor};
use silc_lab::tune::{RobotModel, tune};

#[test]
fn the_tuner_finds_parameters_that_learn_on_a_robot_no_preset_was_tuned_for() {
    let config = silc_sim::built_in("teach-one-obstacle").unwrap();
    let model = RobotModel {
        delay_s: 0.04,
        lag: Lag::First { tau_s: 0.03 },
        sensor: Some(Sensor {
            bias_n: 0.5,
            noise_n: 0.3,
            drift_n: 0.0,
            lowpass_hz: None,
        }),
        impedance: None,
    };
    let report = tune(&config, &model, 1, 8).unwrap();
    let fall = |e: &[f64]| 1.0 - e[4] / e[0];
    let current = &report.current;
    let best = report.recommended.expect("a safe candidate");
    eprintln!(
        "{} candidates; the preset: {:.0} % by trial 5 ({}); tuned {:?}: {:.0} % by trial 5, errors {:?}",
        report.candidates,
        fall(&current.true_error_n) * 100.0,
        current.why_not.as_deref().unwrap_or("safe"),
        best.candidate,
        fall(&best.true_error_n) * 100.0,
        best.true_error_n
    );
    assert!(best.safe);
    // The preset as it is barely learns on this robot (its bias learned
    // from, its soft impedance ringing through the delay); tuned, the true
    // force error falls by four fifths within five trials, on the model.
    assert!(
        fall(&current.true_error_n) < 0.6,
        "{:?}",
        current.true_error_n
    );
    assert!(fall(&best.true_error_n) >= 0.8, "{:?}", best.true_error_n);
    assert!(best.candidate.force_tare_s.is_some(), "the bias is tared");
}
