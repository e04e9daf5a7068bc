//! The impedance a robot realises, as a trial showed it: how far the
//! measured force moved the robot off what its reference made of it.
//!
//! In a trial the position is what the reference made of it (the loop's
//! delay and lag, [`Response`]) plus the impedance's give `e` under the
//! force, `m·ë + v·c·ė + k·e = −(f − fd)` (eq. 10). A robot that realises
//! the impedance it is commanded gives way as the session's `m, c, k` say;
//! one whose controller realises another (a stiffer joint loop, a softer
//! mount, a mass the model does not know) gives way by its own. With the
//! response fixed, the give's stiffness is fitted by a golden-section
//! search (its scale, with the commanded mass and damping), then the mass
//! and the damping on a grid around the commanded ones, each with the
//! stiffness that fits it best: the shape is taken where it explains the
//! motion markedly better, else the commanded mass and damping stand.
//! Data that cannot tell — a force that hardly moved the robot beside
//! what its reference did — says so and leaves the impedance as commanded.

use serde::Serialize;
use silc_learner::{Impedance, TeachingSession, TrialSample};
use silc_sim::robot::ClosedLoopRobot;

use crate::identify::golden_log;

/// The stiffness scales looked for: `1/8` to `8` times the commanded.
pub const STIFFNESS_RANGE: (f64, f64) = (0.125, 8.0);
/// The mass and damping scales looked for (against the commanded): a
/// scale found at an edge is not told.
pub const SHAPE_RANGE: (f64, f64) = (1.0 / 16.0, 16.0);
/// The turns of the search over damping, mass and stiffness.
const SHAPE_ROUNDS: usize = 2;
/// The give must explain this share of the motion the response leaves.
pub const MIN_EXPLAINED: f64 = 0.5;
/// Another mass and damping are taken where they leave at most this share
/// of the commanded ones' squared error.
pub const SHAPE_GAIN: f64 = 0.8;
/// An impedance within this share of the commanded (each of `m, c, k`) is
/// taken as the commanded one: the fit's own spread, and the tuner's
/// models of ±30 % cover it.
pub const MATERIAL: f64 = 0.2;

/// The impedance identified, against the one commanded.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Realised {
    /// The effective `m, c, k`.
    pub impedance: Impedance,
    /// The stiffness over the commanded one.
    pub stiffness_scale: f64,
    /// The damping over the commanded one.
    pub damping_scale: f64,
    /// The mass over the commanded one.
    pub mass_scale: f64,
    /// Whether the mass and the damping were told from the data (else the
    /// commanded ones stand and only the stiffness is fitted).
    pub shape_told: bool,
    /// The share of the motion the response leaves that the give explains.
    pub explained: f64,
    /// The root mean square of what is left (m).
    pub residual_m: f64,
    /// Whether it differs from the commanded impedance by more than 20 %
    /// in any of `m, c, k`: the tuner then models the robot with it (and
    /// with the commanded one).
    pub material: bool,
}

/// What the identification of the impedance found.
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum Told {
    Identified(Realised),
    /// It cannot be told from the trial: why.
    NotIdentified {
        reason: String,
    },
}

impl std::fmt::Display for Told {
    /// In words, as `silc teach` prints it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = match self {
            Self::NotIdentified { reason } => {
                return write!(f, "its impedance cannot be told: {reason}");
            }
            Self::Identified(r) => r,
        };
        let z = &r.impedance;
        write!(
            f,
            "it realises a stiffness of {:.3} N/m ({:.2}× the session's)",
            z.stiffness_n_m, r.stiffness_scale
        )?;
        if r.shape_told {
            write!(
                f,
                ", a damping of {:.3} N·s/m ({:.2}×) and a mass of {:.3} kg ({:.2}×)",
                z.damping_n_s_m, r.damping_scale, z.mass_kg, r.mass_scale
            )?;
        } else {
            write!(
                f,
                "; its damping and mass cannot be told: {:.3} N·s/m and {:.3} kg are assumed",
                z.damping_n_s_m, z.mass_kg
            )?;
        }
        if r.material {
            write!(f, "; modelled with it, and with the session's")
        } else {
            write!(f, "; within 20 % of the session's, which is kept")
        }
    }
}

/// What the impedance gives way to: eq. (10)'s force error, or the
/// measured force (a bridge driver, which is not told `fd`).
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Law {
    ForceError,
    Force,
}

/// What the impedance gives way to at each sample, by `law`: the force
/// less `fd` (eq. 10), or the force. `Err` with the index of a sample
/// whose force is not finite.
pub(crate) fn pushed(
    session: &TeachingSession,
    samples: &[TrialSample],
    law: Law,
) -> Result<Vec<f64>, usize> {
    let fd = session
        .desired_force_n
        .first()
        .filter(|_| law == Law::ForceError);
    samples
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let e = s.force_n[0] - fd.map_or(0.0, |f| f.eval(s.s_m));
            if e.is_finite() { Ok(e) } else { Err(k) }
        })
        .collect()
}

/// The give `e` of `impedance` under `pushed` (one value a sample) at
/// each sample. It starts where the robot was: at rest, settled under the
/// first tick's force (a robot that settled in contact before the trial,
/// as a bridge robot does) or on its reference (as the simulator puts
/// it), whichever the first tick's position is nearer.
pub(crate) fn give(
    session: &TeachingSession,
    impedance: Impedance,
    samples: &[TrialSample],
    pushed: &[f64],
    dt: f64,
) -> Vec<f64> {
    let mut robot = ClosedLoopRobot::new(impedance, true, 1);
    robot.reset([0.0]);
    if let (Some(first), Some(&p)) = (samples.first(), pushed.first()) {
        let shown = first.position_m[0] - first.reference_m[0];
        let settled = -p / impedance.stiffness_n_m;
        if (shown - settled).abs() < shown.abs() {
            robot.settle_at(0, settled);
        }
    }
    let mut gave = Vec::with_capacity(samples.len());
    for (s, &p) in samples.iter().zip(pushed) {
        gave.push(robot.position(0));
        robot.step(&[0.0], &[p], s.speed_m_s, session.min_speed_m_s, dt);
    }
    gave
}

/// The squared error of `left − give − offset` (the offset that fits best).
fn sse(left: &[f64], gave: &[f64]) -> f64 {
    let n = left.len().max(1) as f64;
    let offset = left.iter().zip(gave).map(|(l, g)| l - g).sum::<f64>() / n;
    left.iter()
        .zip(gave)
        .map(|(l, g)| (l - g - offset).powi(2))
        .sum()
}

/// The impedance of the robot that ran `samples`, its position less what
/// its reference made of it (`left`, by the response identified), giving
/// way to `pushed` (by the law the robot showed).
pub fn identify_impedance(
    session: &TeachingSession,
    samples: &[TrialSample],
    pushed: &[f64],
    dt: f64,
    left: &[f64],
) -> Told {
    identify_impedance_about(session, session.impedance, samples, pushed, dt, left)
}

/// [`identify_impedance`], searched about `about` (the session's
/// impedance, or the one the robot was last found to realise); the scales
/// reported are against the session's.
pub fn identify_impedance_about(
    session: &TeachingSession,
    about: Impedance,
    samples: &[TrialSample],
    pushed: &[f64],
    dt: f64,
    left: &[f64],
) -> Told {
    let commanded = session.impedance;
    let scaled = |[sm, sc, sk]: [f64; 3]| Impedance {
        mass_kg: about.mass_kg * sm,
        damping_n_s_m: about.damping_n_s_m * sc,
        stiffness_n_m: about.stiffness_n_m * sk,
    };
    let error_of =
        |scales: [f64; 3]| sse(left, &give(session, scaled(scales), samples, pushed, dt));
    let none = sse(left, &vec![0.0; left.len()]);
    // The stiffness first, with the commanded mass and damping; then, in
    // turn, the damping, the mass and the stiffness again, each searched
    // about the last (the best of the others held).
    let (sk, plain) = golden_log(STIFFNESS_RANGE, 18, |sk| error_of([1.0, 1.0, sk]));
    let mut best = ([1.0, 1.0, sk], plain);
    for _ in 0..SHAPE_ROUNDS {
        for axis in [1, 0, 2] {
            let around = best.0[axis];
            let (lo, hi) = if axis == 2 {
                (around / 2.0, around * 2.0)
            } else {
                SHAPE_RANGE
            };
            let (v, e) = golden_log((lo, hi), 14, |v| {
                let mut scales = best.0;
                scales[axis] = v;
                error_of(scales)
            });
            if e < best.1 {
                best.0[axis] = v;
                best.1 = e;
            }
        }
    }
    let edge = |s: f64, (lo, hi): (f64, f64)| s <= lo * 1.01 || s >= hi / 1.01;
    let shape_told = best.1 <= SHAPE_GAIN * plain
        && !edge(best.0[0], SHAPE_RANGE)
        && !edge(best.0[1], SHAPE_RANGE);
    let ([sm, sc, sk], e) = if shape_told {
        best
    } else {
        ([1.0, 1.0, sk], plain)
    };
    let explained = if none > 0.0 { 1.0 - e / none } else { 0.0 };
    let mm = |m: f64| m * 1e3;
    if explained.is_nan() || explained < MIN_EXPLAINED {
        return Told::NotIdentified {
            reason: format!(
                "the force moved the robot too little to tell its impedance: its give explains {:.0} % of the {:.2} mm (rms) its reference does not (at least {:.0} % needed); the commanded impedance is assumed",
                100.0 * explained.max(0.0),
                mm((none / left.len().max(1) as f64).sqrt()),
                100.0 * MIN_EXPLAINED
            ),
        };
    }
    if edge(sk, STIFFNESS_RANGE) {
        let what = if about == commanded {
            "the session's"
        } else {
            "the one last found"
        };
        return Told::NotIdentified {
            reason: format!(
                "the stiffness fits at {sk:.2} times {what}, at the edge of what is looked for ({} to {} times): the session's impedance is assumed",
                STIFFNESS_RANGE.0, STIFFNESS_RANGE.1
            ),
        };
    }
    let impedance = scaled([sm, sc, sk]);
    let [sm, sc, sk] = [
        impedance.mass_kg / commanded.mass_kg,
        impedance.damping_n_s_m / commanded.damping_n_s_m,
        impedance.stiffness_n_m / commanded.stiffness_n_m,
    ];
    Told::Identified(Realised {
        material: [sm, sc, sk].iter().any(|s| (s - 1.0).abs() > MATERIAL),
        impedance,
        stiffness_scale: sk,
        damping_scale: sc,
        mass_scale: sm,
        shape_told,
        explained,
        residual_m: (e / left.len().max(1) as f64).sqrt(),
    })
}
