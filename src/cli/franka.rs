//! The flags of `serve` and `teach` for Franka arms (`--robot franka:HOST`).

use silc_franka::{FrankaOptions, Placement};

#[derive(Debug, Clone, clap::Args)]
#[group(id = "franka")]
pub struct FrankaArgs {
    /// Where session paths lie in a Franka arm's base frame:
    /// X,Y,Z,ROLL,PITCH,YAW (m, rad), the path's point p at R·p + (X,Y,Z)
    /// as `export`'s frame parameters have it. Default: each path centred
    /// 45 cm in front of the arm at 35 cm height, across its front, its
    /// normal up.
    #[arg(
        long,
        env = "SILC_FRANKA_PLACEMENT",
        value_name = "X,Y,Z,ROLL,PITCH,YAW",
        allow_hyphen_values = true
    )]
    franka_placement: Option<String>,
    /// Forces from a Franka arm's estimate within this of zero count as
    /// none (N, 0 to 20): its estimate is noisy, and the arm sways under a
    /// soft teaching impedance. Keep it for a simulator too (see
    /// docs/src/franka.md).
    #[arg(
        long,
        env = "SILC_FRANKA_DEADBAND_N",
        default_value = "0.3",
        allow_hyphen_values = true
    )]
    franka_deadband_n: f64,
    /// Require a real-time kernel for a Franka arm's control loop, as
    /// libfranka does (SCHED_FIFO; see docs/src/franka.md). Without it the loop
    /// runs under the normal scheduler.
    #[arg(long, env = "SILC_FRANKA_REALTIME")]
    franka_realtime: bool,
}

impl FrankaArgs {
    /// # Errors
    /// A flag out of range, named.
    pub fn options(&self) -> anyhow::Result<FrankaOptions> {
        let placement = match &self.franka_placement {
            None => None,
            Some(text) => {
                let v = text
                    .split(',')
                    .map(|x| x.trim().parse::<f64>())
                    .collect::<Result<Vec<_>, _>>()
                    .ok()
                    .filter(|v| v.len() == 6)
                    .ok_or_else(|| {
                        anyhow::anyhow!(
                            "--franka-placement: six numbers X,Y,Z,ROLL,PITCH,YAW (m, rad), got {text:?}"
                        )
                    })?;
                Some(Placement {
                    translation_m: [v[0], v[1], v[2]],
                    rotation_rpy_rad: [v[3], v[4], v[5]],
                })
            }
        };
        let options = FrankaOptions {
            placement,
            force_deadband_n: self.franka_deadband_n,
            realtime: self.franka_realtime,
            ..FrankaOptions::default()
        };
        options.validate().map_err(|e| match e {
            silc_robot::RobotError::Invalid { field, message } => {
                let flag = if field.starts_with("placement") {
                    "--franka-placement"
                } else {
                    "--franka-deadband-n"
                };
                anyhow::anyhow!("{flag}: {field}: {message}")
            }
            other => anyhow::anyhow!("{other}"),
        })?;
        Ok(options)
    }
}
