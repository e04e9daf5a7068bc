//! The paper's set-ups as built-in scenarios (`silc simulate --scenario`,
//! the server's presets), and the methods the paper compares on each.

use silc_learner::{
    Impedance, PathSpec, PlannedSpeed, Robustness, SineTerm, SpatialFunction, Tuning,
};

use crate::environment::EnvironmentSpec;
use crate::error::SimError;
use crate::method::{Method, RbfnnSpec};
use crate::obstacle::{Obstacle, Pass, Shape};
use crate::realism::Realism;
use crate::scenario::{ScenarioConfig, defaults};
use crate::speed::SpeedProfile;
use crate::teacher::TeacherSpec;

/// The names of the built-in scenarios.
pub const BUILT_IN: [&str; 10] = {
    let mut all = [""; 10];
    let mut i = 0;
    while i < PAPER.len() {
        all[i] = PAPER[i];
        i += 1;
    }
    all[8] = "teach-realistic";
    all[9] = "surface-realistic";
    all
};

/// The paper's surface, `x0(s) = sin s + sin(s/2)`.
pub fn paper_surface() -> SpatialFunction {
    SpatialFunction::Sines {
        offset: 0.0,
        terms: vec![
            SineTerm {
                amplitude: 1.0,
                wavenumber: 1.0,
                phase: 0.0,
            },
            SineTerm {
                amplitude: 1.0,
                wavenumber: 0.5,
                phase: 0.0,
            },
        ],
    }
}

fn surface(
    name: &str,
    description: &str,
    stiffness: f64,
    fd: SpatialFunction,
    speed: SpeedProfile,
) -> ScenarioConfig {
    ScenarioConfig {
        name: name.to_owned(),
        description: description.to_owned(),
        path: PathSpec::line(&[0.0, 0.0], &[std::f64::consts::TAU, 0.0]),
        impedance: Impedance::PAPER_SURFACE,
        learning_rate_m_n: 0.35,
        min_speed_m_s: defaults::min_speed(),
        stop_speed_m_s: defaults::stop_speed(),
        reference_time_constant_s: defaults::reference_time_constant(),
        grid_cell_m: 1e-3,
        desired_force_n: vec![fd],
        initial_path_m: None,
        environment: EnvironmentSpec::Surface {
            stiffness_n_m: SpatialFunction::constant(stiffness),
            rest_position_m: vec![paper_surface()],
            damping_n_s_m: 0.0,
        },
        speed,
        iterations: 10,
        rate_hz: 1000.0,
        force_noise_n: 0.0,
        seed: 0,
        robot_impedance: None,
        rbfnn: RbfnnSpec::default(),
        safety: None,
        // The paper's figures: its law as it stands, untuned.
        robustness: Robustness::PLAIN,
        tuning: Tuning::Off,
        realism: Realism::default(),
        pushes: Vec::new(),
    }
}

fn teaching(name: &str, description: &str, obstacles: Vec<Obstacle>) -> ScenarioConfig {
    ScenarioConfig {
        name: name.to_owned(),
        description: description.to_owned(),
        path: PathSpec::line(&[0.5, 0.0], &[0.9, 0.0]),
        impedance: Impedance::PAPER_TEACHING,
        learning_rate_m_n: 0.08,
        min_speed_m_s: defaults::min_speed(),
        stop_speed_m_s: defaults::stop_speed(),
        reference_time_constant_s: defaults::reference_time_constant(),
        grid_cell_m: 1e-3,
        desired_force_n: vec![SpatialFunction::constant(0.0)],
        initial_path_m: None,
        environment: EnvironmentSpec::Teacher(TeacherSpec {
            obstacles,
            ..TeacherSpec::default()
        }),
        speed: SpeedProfile::Planned(PlannedSpeed::Linear {
            a_m_s: 0.1,
            b_m_s: 0.01,
        }),
        iterations: 5,
        rate_hz: 1000.0,
        force_noise_n: 0.0,
        seed: 0,
        robot_impedance: None,
        rbfnn: RbfnnSpec::default(),
        safety: None,
        robustness: Robustness::RECOMMENDED,
        // The paper's set-up: tuned by a person only.
        tuning: Tuning::Off,
        realism: Realism::default(),
        pushes: Vec::new(),
    }
}

/// The obstacle of the paper's first teaching experiment: a block in the
/// middle of the path, to be cleared from above.
/// What a real cell adds to the ideal loop: 20 ms from the controller to
/// the robot, a position controller of 8 Hz, a force sensor with 0.3 N of
/// noise through a 30 Hz low-pass.
fn real_cell(bias_n: f64) -> Realism {
    Realism {
        latency_s: 0.02,
        controller_bandwidth_hz: Some(8.0),
        force_bias_n: bias_n,
        force_lowpass_hz: Some(30.0),
    }
}

/// Teaching around one obstacle on a real cell: latency, a slow position
/// controller, a noisy and biased force sensor (0.3 N, 0.5 N). The
/// session tares the sensor at each trial's start (nobody touches the
/// robot there) and ignores what is left within 0.2 N.
fn teach_realistic() -> ScenarioConfig {
    let mut c = teaching(
        "teach-realistic",
        "Teaching around one obstacle on a real cell: 20 ms latency, 8 Hz controller, 0.3 N noise, 0.5 N bias",
        one_obstacle(),
    );
    c.realism = real_cell(0.5);
    c.force_noise_n = 0.3;
    c.iterations = 20;
    c.tuning = Tuning::Advise;
    c.speed = SpeedProfile::Planned(PlannedSpeed::Constant { speed_m_s: 0.1 });
    // A real cell's hand guiding is damped: the paper's 6 N·s/m (times v)
    // leaves the 1 Hz mode of the soft impedance ringing through the
    // latency; 300 (30 N·s/m at 0.1 m/s, 3 N to guide the tool at that
    // speed) settles it (see docs/src/robustness.md, on a real cell).
    c.impedance.damping_n_s_m = 300.0;
    c.robustness = Robustness {
        force_deadband_n: Some(0.2),
        force_tare_s: Some(0.2),
        learning_lead_s: Some(0.05),
        gain_decay_after_trials: Some(5.0),
        ..Robustness::RECOMMENDED
    };
    c
}

/// A stiff, damped surface under a 40 cm path, pressed with 5 N on a real
/// cell (latency, 8 Hz controller, 0.3 N of sensor noise): a physics
/// engine's soft contact rather than the paper's 1 N/m spring.
fn surface_realistic() -> ScenarioConfig {
    ScenarioConfig {
        name: "surface-realistic".into(),
        description: "Pressing 5 N on a stiff damped surface (2 kN/m, 30 N·s/m) on a real cell"
            .into(),
        path: PathSpec::line(&[0.5, 0.0], &[0.9, 0.0]),
        impedance: Impedance {
            mass_kg: 1.5,
            damping_n_s_m: 300.0,
            stiffness_n_m: 300.0,
        },
        // With the robot's own impedance taking the contact (no in-trial
        // feedback), the force per metre of reference is the series
        // stiffness of the impedance and the surface, about 260 N/m:
        // λ = 4 mm/N learns about 0.9 of the error per trial.
        learning_rate_m_n: 4e-3,
        min_speed_m_s: defaults::min_speed(),
        stop_speed_m_s: defaults::stop_speed(),
        reference_time_constant_s: 0.02,
        grid_cell_m: 1e-3,
        desired_force_n: vec![SpatialFunction::constant(5.0)],
        initial_path_m: None,
        environment: EnvironmentSpec::Surface {
            stiffness_n_m: SpatialFunction::constant(2000.0),
            rest_position_m: vec![SpatialFunction::Sines {
                offset: -0.002,
                terms: vec![SineTerm {
                    amplitude: 0.004,
                    wavenumber: std::f64::consts::TAU / 0.4,
                    phase: 0.0,
                }],
            }],
            damping_n_s_m: 30.0,
        },
        speed: SpeedProfile::Planned(PlannedSpeed::Constant { speed_m_s: 0.1 }),
        iterations: 20,
        rate_hz: 1000.0,
        force_noise_n: 0.3,
        seed: 0,
        robot_impedance: None,
        rbfnn: RbfnnSpec::default(),
        safety: None,
        robustness: Robustness {
            force_deadband_n: Some(0.15),
            in_trial_feedback: Some(0.0),
            learning_lead_s: Some(0.02),
            gain_decay_after_trials: Some(5.0),
            ..Robustness::RECOMMENDED
        },
        tuning: Tuning::Advise,
        realism: real_cell(0.0),
        pushes: Vec::new(),
    }
}

pub fn one_obstacle() -> Vec<Obstacle> {
    vec![Obstacle {
        shape: Shape::Rectangle {
            center_m: [0.7, 0.0],
            size_m: [0.08, 0.12],
        },
        pass: Pass::Above,
    }]
}

/// The obstacles of the second experiment: one cleared from above, one from
/// below.
pub fn two_obstacles() -> Vec<Obstacle> {
    vec![
        Obstacle {
            shape: Shape::Rectangle {
                center_m: [0.61, -0.01],
                size_m: [0.06, 0.1],
            },
            pass: Pass::Above,
        },
        Obstacle {
            shape: Shape::Circle {
                center_m: [0.79, 0.04],
                radius_m: 0.04,
            },
            pass: Pass::Below,
        },
    ]
}

/// A built-in scenario by name (see [`BUILT_IN`]).
///
/// # Errors
/// An unknown name.
pub fn built_in(name: &str) -> Result<ScenarioConfig, SimError> {
    let paper_speed = SpeedProfile::Planned(PlannedSpeed::Linear {
        a_m_s: 0.1,
        b_m_s: 0.01,
    });
    let zero = SpatialFunction::constant(0.0);
    Ok(match name {
        "surface-fd0" => surface(
            name,
            "Surface exploration, fd = 0 (paper Figs. 2-3)",
            1.0,
            zero,
            paper_speed,
        ),
        "surface-fd1" => surface(
            name,
            "Surface exploration, fd = 1 N: the path ends parallel to the surface (Fig. 4)",
            1.0,
            SpatialFunction::constant(1.0),
            paper_speed,
        ),
        "surface-fd-ramp" => surface(
            name,
            "Surface exploration, fd = 1 - s/(2 pi) N (Fig. 5)",
            1.0,
            SpatialFunction::Linear {
                intercept: 1.0,
                slope: -1.0 / std::f64::consts::TAU,
            },
            paper_speed,
        ),
        "speed-up" => surface(
            name,
            "Speed rising from trial to trial, v = 1 + j/50 (Fig. 6)",
            1.0,
            zero,
            SpeedProfile::Planned(PlannedSpeed::Linear {
                a_m_s: 1.0,
                b_m_s: 0.02,
            }),
        ),
        "speed-down" => surface(
            name,
            "Speed falling from trial to trial, v = 1 - j/50 (Fig. 7)",
            1.0,
            zero,
            SpeedProfile::Planned(PlannedSpeed::Linear {
                a_m_s: 1.0,
                b_m_s: -0.02,
            }),
        ),
        "impedance-ke5" => surface(
            name,
            "A stiffer surface, ke = 5 N/m (Fig. 8)",
            5.0,
            zero,
            paper_speed,
        ),
        "teach-one-obstacle" => teaching(
            name,
            "Teaching by demonstration around one obstacle (experiment 1, Fig. 11)",
            one_obstacle(),
        ),
        "teach-two-obstacles" => teaching(
            name,
            "Teaching by demonstration, one obstacle above and one below (experiment 2, Fig. 12)",
            two_obstacles(),
        ),
        "teach-realistic" => teach_realistic(),
        "surface-realistic" => surface_realistic(),
        _ => {
            return Err(SimError::UnknownScenario {
                name: name.to_owned(),
                known: BUILT_IN.join(", "),
            });
        }
    })
}

/// The scenarios of the paper's figures (the first of [`BUILT_IN`]).
pub const PAPER: [&str; 8] = [
    "surface-fd0",
    "surface-fd1",
    "surface-fd-ramp",
    "speed-up",
    "speed-down",
    "impedance-ke5",
    "teach-one-obstacle",
    "teach-two-obstacles",
];

/// A scenario of the paper as the paper ran it: the plain law, every
/// robustness tool off (the teaching presets have them on).
///
/// # Errors
/// Not one of [`PAPER`].
pub fn paper(name: &str) -> Result<ScenarioConfig, SimError> {
    if !PAPER.contains(&name) {
        return Err(SimError::UnknownScenario {
            name: name.to_owned(),
            known: PAPER.join(", "),
        });
    }
    let mut c = built_in(name)?;
    c.robustness = Robustness::PLAIN;
    Ok(c)
}

/// The methods the paper compares on each built-in scenario (sILC first).
pub fn paper_methods(name: &str) -> &'static [Method] {
    match name {
        "speed-up" | "speed-down" => &[Method::Silc, Method::TimeIlc],
        "impedance-ke5" => &[Method::Silc, Method::Impedance],
        "teach-one-obstacle" | "teach-two-obstacles" => &[Method::Silc, Method::Rbfnn],
        _ => &[Method::Silc],
    }
}
