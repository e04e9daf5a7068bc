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

pub mod config;
pub mod error;
pub mod filter;
pub mod function;
pub mod grid;
pub mod learner;
pub mod metrics;
pub mod path;

pub use config::{AxisConfig, Indexing, LearnerConfig};
pub use error::LearnerError;
pub use filter::{Impedance, SecondOrder};
pub use function::{SineTerm, SpatialFunction};
pub use grid::{Grid, Profile};
pub use learner::{Learner, Sample};
pub use metrics::{ErrorStats, TrialMetrics};
pub use path::{Frame, NominalPath, PathSpec};
