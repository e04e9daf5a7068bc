//! The states of a session and its trials, as enums every layer shares
//! (storage keeps them as their names, the API answers them).

use serde::{Deserialize, Serialize};

/// Generates `as_str`, `Display` and `TryFrom<String>` for a unit enum
/// whose serde names are `$name`s.
macro_rules! named {
    ($ty:ident { $($variant:ident => $name:literal),+ $(,)? }) => {
        impl $ty {
            /// Every value.
            pub const ALL: &'static [$ty] = &[$($ty::$variant),+];

            /// The name as stored and answered.
            pub fn as_str(self) -> &'static str {
                match self {
                    $($ty::$variant => $name),+
                }
            }
        }

        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl std::str::FromStr for $ty {
            type Err = String;

            fn from_str(s: &str) -> Result<Self, String> {
                match s {
                    $($name => Ok($ty::$variant),)+
                    other => Err(format!(
                        "{other:?} is none of {}",
                        [$($name),+].join(", ")
                    )),
                }
            }
        }

        impl TryFrom<String> for $ty {
            type Error = String;

            fn try_from(s: String) -> Result<Self, String> {
                s.parse()
            }
        }
    };
}

/// What a trial is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum TrialKind {
    /// The robot learns (sILC).
    Learning,
    /// The robot follows the teacher; nothing is learned, the path is traced.
    Demonstration,
    /// The robot's reference makes the identification motion (a step and a
    /// chirp along the first normal) for the tuner to identify the robot
    /// from; nothing is learned.
    Identification,
}

named!(TrialKind {
    Learning => "learning",
    Demonstration => "demonstration",
    Identification => "identification",
});

impl TrialKind {
    /// Whether silc's controller commanded the robot in a trial of this
    /// kind, so that how the robot moved tells how it realises what it is
    /// told (the tuner identifies it from such a trial; a demonstration's
    /// motion is the person's).
    pub fn commanded(self) -> bool {
        self != Self::Demonstration
    }
}

/// Where a trial stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrialState {
    Running,
    /// It reached the end of the path.
    Completed,
    /// Cut short: a limit, the operator, a lost link (the reason is kept).
    Aborted,
    /// The process died while it ran; its samples are kept.
    Interrupted,
}

named!(TrialState {
    Running => "running",
    Completed => "completed",
    Aborted => "aborted",
    Interrupted => "interrupted",
});

/// Whether a session takes trials.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum SessionStatus {
    Active,
    /// Kept for the record; no more trials.
    Archived,
}

named!(SessionStatus { Active => "active", Archived => "archived" });

/// Whether a finished trial suggests accepting the learned path: a
/// completed learning trial whose mean |force error| (N) fell below the
/// session's threshold.
pub fn suggest_accept(
    kind: TrialKind,
    state: TrialState,
    mean_abs_force_error_n: Option<f64>,
    threshold_n: f64,
) -> bool {
    kind == TrialKind::Learning
        && state == TrialState::Completed
        && mean_abs_force_error_n.is_some_and(|f| f < threshold_n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_match_serde() {
        for s in TrialState::ALL {
            assert_eq!(s.as_str().parse::<TrialState>(), Ok(*s));
            assert_eq!(
                serde_json::to_value(s).unwrap(),
                serde_json::Value::from(s.as_str())
            );
        }
        for k in TrialKind::ALL {
            assert_eq!(TrialKind::try_from(k.as_str().to_owned()), Ok(*k));
        }
        assert!(
            "paused"
                .parse::<SessionStatus>()
                .unwrap_err()
                .contains("active, archived")
        );
    }
}
