//! The spatial iterative learning controller (sILC) of Yang et al., as a pure
//! library: numbers in, numbers out. No async, no I/O, no clock: whoever
//! produces the samples (the simulator, a robot bridge, a replay) is not this
//! crate's business.
//!
//! - [`Learner`]: the learning law eq. (21), the force filter eq. (15) and the
//!   reference eq. (18), with the learned profile on a spatial [`Grid`].
//! - [`NominalPath`]: a 2-D or 3-D polyline and its normals; one normal axis
//!   is learned in 2-D, two in 3-D, each with its own desired force.
//! - [`SpatialFunction`]: `fd(s)`, `ke(s)`, `x0(s)`: constant, linear, a table
//!   or a sum of sines.
//! - The vocabulary every layer shares: [`TrialSample`] (one recorded tick),
//!   the [`Controller`] trait (sILC, the baselines, [`Demonstration`]), the
//!   safety [`limits`] as data.

// The crate by its own name, as the paths of its exported macros say it.
extern crate self as silc_learner;

mod axis;
pub mod config;
pub mod controller;
pub mod error;
pub mod filter;
pub mod function;
pub mod grid;
pub mod kinematics;
pub mod learner;
pub mod limits;
pub mod metrics;
pub mod pace;
pub mod path;
pub mod robust;
pub mod sample;
pub mod session;
pub mod trial;
pub mod tuning;

pub use config::{AxisConfig, Indexing, LearnerConfig};
pub use controller::{Controller, Demonstration, Identification};
pub use error::LearnerError;
pub use filter::{CachedCoefficients, Coefficients, Impedance, SecondOrder};
pub use function::{SineTerm, SpatialFunction};
pub use grid::{At, Grid, Profile};
pub use learner::{Learner, Sample};
pub use limits::{Action, Limit, LimitKind, RobotLimits, SafetyConfig, Violation, Workspace};
pub use metrics::{ErrorStats, TrialMetrics};
pub use pace::PlannedSpeed;
pub use path::{Frame, NominalPath, PathSpec};
pub use robust::{RateLimit, RateLimiter, Robustness};
pub use sample::{TrialSample, axes_array, copy_axes};
pub use session::{SESSION_FIELDS, TeachingSession};
pub use trial::{SessionStatus, TrialKind, TrialState, suggest_accept};
pub use tuning::Tuning;

/// How many times its plan a trial may take (see [`trial_time_limit_s`]).
pub const TRIAL_TIME_FACTOR: f64 = 2.0;
/// The time a trial may take beyond [`TRIAL_TIME_FACTOR`] times its plan (s).
pub const TRIAL_TIME_MARGIN_S: f64 = 10.0;

/// The longest a trial may take on the robot's clock (s) when its plan
/// takes `planned_s`: twice the plan and 10 s more, then it is cut short.
pub fn trial_time_limit_s(planned_s: f64) -> f64 {
    TRIAL_TIME_FACTOR * planned_s + TRIAL_TIME_MARGIN_S
}
