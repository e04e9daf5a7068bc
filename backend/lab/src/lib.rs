//! The tuning lab: thousands of variants of a session simulated at once —
//! on the GPU in WGSL compute shaders (wgpu), or on every CPU core (rayon) —
//! to show where learning converges fast and where it oscillates or goes
//! unstable, and to recommend λ.
//!
//! - [`model`]: the session and its variants;
//! - [`estimate`]: the environment `ke(s)`, `x0(s)` from a session's trials;
//! - [`identify`]: how a robot realises its reference (delay, lag) and its
//!   force sensor at rest (bias, noise, drift); [`observe`], [`realised`]:
//!   the same from a trial as it ran, with the impedance the robot
//!   realises; [`tune`]: the learner's parameters for the robot so
//!   identified;
//! - [`cpu`], [`gpu`]: the two paths, which compute the same thing;
//! - [`sweep`]: a sweep's variants, its heat map and its recommendation.

pub mod cpu;
pub mod estimate;
pub mod gpu;
pub mod identify;
pub mod lanes;
pub mod model;
pub mod motion;
pub mod observe;
pub mod outcome;
pub mod realised;
pub mod rng;
pub mod sweep;
mod trial;
pub mod tune;

use std::sync::atomic::{AtomicU64, Ordering};

use serde::{Deserialize, Serialize};

pub use estimate::{Estimate, EstimateSummary};
pub use model::{SessionModel, Variant};
pub use outcome::{Outcome, Status, Trace};
pub use sweep::{Sweep, SweepReport, SweepSpec};

/// Why a sweep cannot be run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LabError {
    #[error("{field}: {message}")]
    Invalid { field: String, message: String },
    #[error(transparent)]
    Sim(#[from] silc_sim::SimError),
    #[error(transparent)]
    Learner(#[from] silc_learner::LearnerError),
    /// The GPU was asked for and none can run the shaders.
    #[error("no GPU adapter: {0}")]
    NoAdapter(String),
    #[error("GPU: {0}")]
    Gpu(String),
}

impl LabError {
    pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }

    /// The field the error is about, where there is one.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Invalid { field, .. } => Some(field),
            Self::Sim(e) => e.field(),
            Self::Learner(e) => Some(e.field()),
            Self::NoAdapter(_) | Self::Gpu(_) => Some("backend"),
        }
    }
}

/// Which path simulates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// A hardware GPU where there is one, else the CPU (on a machine
    /// without a GPU the CPU path beats a software rasteriser).
    #[default]
    Auto,
    Gpu,
    Cpu,
}

impl Backend {
    /// Parses `auto`, `gpu` or `cpu`.
    ///
    /// # Errors
    /// Any other name.
    pub fn parse(name: &str) -> Result<Self, LabError> {
        match name {
            "auto" => Ok(Self::Auto),
            "gpu" => Ok(Self::Gpu),
            "cpu" => Ok(Self::Cpu),
            other => Err(LabError::invalid(
                "backend",
                format!("unknown backend {other:?}; known: auto, gpu, cpu"),
            )),
        }
    }
}

/// What ran a batch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ran {
    /// `gpu` or `cpu`.
    pub backend: String,
    /// The adapter (GPU) or the CPU's threads.
    pub device: String,
}

/// How far a batch is: control ticks simulated of all there are to do.
#[derive(Debug, Default)]
pub struct Progress {
    total: AtomicU64,
    done: AtomicU64,
}

impl Progress {
    /// The share done (0–1).
    pub fn fraction(&self) -> f64 {
        let total = self.total.load(Ordering::Relaxed);
        if total == 0 {
            0.0
        } else {
            (self.done.load(Ordering::Relaxed) as f64 / total as f64).min(1.0)
        }
    }

    /// Starts counting towards `ticks` in all.
    pub fn start(&self, ticks: f64) {
        self.total.store(ticks as u64, Ordering::Relaxed);
        self.done.store(0, Ordering::Relaxed);
    }

    pub(crate) fn add(&self, ticks: f64) {
        self.done.fetch_add(ticks as u64, Ordering::Relaxed);
    }
}

/// Simulates `variants` of `model` on `backend`, counting the ticks done
/// into `progress`.
///
/// # Errors
/// An invalid model or variant; `gpu` asked for and no adapter; a GPU
/// failure.
pub fn simulate(
    model: &SessionModel,
    variants: &[Variant],
    backend: Backend,
    progress: &Progress,
) -> Result<(Vec<Trace>, Ran), LabError> {
    model.validate()?;
    for (i, v) in variants.iter().enumerate() {
        v.validate(&format!("variants[{i}]"))?;
    }
    progress.start(variants.iter().map(|v| model.ticks(v)).sum());
    // The shader runs the plain law; the robustness tools run on the CPU
    // path, which is the learner itself.
    let plain = model.robustness.is_plain();
    let gpu = match backend {
        Backend::Cpu => None,
        Backend::Gpu if !plain => {
            return Err(LabError::invalid(
                "backend",
                "the GPU path runs the plain law: a session with robustness tools sweeps on the CPU (backend auto or cpu)",
            ));
        }
        Backend::Gpu => Some(gpu::Gpu::new()?),
        Backend::Auto if !plain => None,
        Backend::Auto => gpu::Gpu::hardware().ok(),
    };
    match gpu {
        Some(g) => {
            let traces = g.run(model, variants, progress)?;
            Ok((
                traces,
                Ran {
                    backend: "gpu".into(),
                    device: g.adapter_name(),
                },
            ))
        }
        None => Ok((
            cpu::run(model, variants, progress),
            Ran {
                backend: "cpu".into(),
                device: match rayon::current_num_threads() {
                    1 => "1 thread (rayon)".to_owned(),
                    n => format!("{n} threads (rayon)"),
                },
            },
        )),
    }
}
