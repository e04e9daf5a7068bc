//! What the arm's thread and the trial on it share: the arm's status, the
//! command channel into the thread, the state channel out of it.

use std::sync::atomic::AtomicU32;
use std::sync::mpsc::{Receiver, Sender};
use std::sync::{Arc, Mutex};

use crate::kinematics::{Joints, Kinematics};
use crate::motion::{Msg, Setup, Shared};
use crate::options::FrankaOptions;

/// What the arm's thread knows of it.
#[derive(Debug, Clone, Default)]
pub(crate) struct Status {
    pub(crate) connected: bool,
    /// Why it is not connected, or what last went wrong.
    pub(crate) last_error: Option<String>,
    pub(crate) kinematics: Option<Kinematics>,
    pub(crate) q: Option<Joints>,
    pub(crate) mode: Option<String>,
}

/// What the arm's thread is asked to do.
pub(crate) enum Command {
    /// Run this trial's motion.
    Start(Box<Setup>),
}

/// What may change between trials without reconnecting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Driving {
    /// The path frame in the arm's base frame; `None`: centred.
    pub placement: Option<crate::Placement>,
    /// Forces within this of zero count as none (N).
    pub force_deadband_n: f64,
}

/// The arm, as its handles ([`crate::FrankaArm`], a trial's
/// [`crate::FrankaRobot`]) and its thread see it.
pub(crate) struct Inner {
    pub(crate) address: String,
    pub(crate) options: FrankaOptions,
    /// Where paths lie and how forces are read, as the next trial takes
    /// them (changed while the arm stays connected).
    pub(crate) driving: Mutex<Driving>,
    pub(crate) status: Mutex<Status>,
    pub(crate) commands: Mutex<Sender<Command>>,
    pub(crate) messages: Mutex<Option<Receiver<Msg>>>,
    pub(crate) shared: Arc<Shared>,
    pub(crate) motions: AtomicU32,
}
