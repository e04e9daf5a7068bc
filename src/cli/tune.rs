//! `silc tune`: the learner's parameters for a robot as it responds (its
//! delay, its position controller's lag, its force sensor), tried on the
//! simulator's model of it and on models 30 % off; what is recommended,
//! beside the scenario's own, and the scenario with it applied.

use anyhow::bail;
use silc_lab::identify::{Lag, Sensor};
use silc_lab::tune::{RobotModel, Scored, tune};

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    scenario: super::simulate::ScenarioSource,
    /// The robot's loop delay (ms, 0 to 50).
    #[arg(long, default_value = "0")]
    delay_ms: f64,
    /// Its position controller's lag as a first-order time constant (ms).
    #[arg(long, default_value = "0", conflicts_with = "bandwidth_hz")]
    lag_ms: f64,
    /// Or as a critically damped controller's bandwidth (Hz).
    #[arg(long)]
    bandwidth_hz: Option<f64>,
    /// The force sensor's bias at rest (N; negative too: `--bias-n -0.5`).
    #[arg(long, default_value = "0", allow_negative_numbers = true)]
    bias_n: f64,
    /// The force sensor's noise at rest (N, a standard deviation).
    #[arg(long, default_value = "0")]
    noise_n: f64,
    /// The impedance the robot realises where it is not the scenario's,
    /// as `silc teach` or a session's tuner identified it: `M,C,K` (kg,
    /// N·s/m, N/m). The candidates are then judged on models that realise
    /// it and on models that realise the scenario's.
    #[arg(long, value_name = "M,C,K")]
    robot_impedance: Option<String>,
    /// Trials to judge each candidate over (2 to 30).
    #[arg(long, default_value = "8")]
    trials: usize,
    /// The first of them: each is judged at the pace the scenario plans
    /// for it (1 to 10 000; a session tuned again judges from its next).
    #[arg(long, default_value = "1")]
    from_trial: usize,
    /// Print the report as JSON (the trials judged under `judged`, the
    /// scenario, tuned, under `scenario`).
    #[arg(long)]
    json: bool,
}

/// `M,C,K` as an impedance: three positive, finite numbers.
fn impedance_of(text: &str) -> anyhow::Result<silc_learner::Impedance> {
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow::anyhow!("--robot-impedance: `M,C,K` (kg, N·s/m, N/m): {e}"))?;
    let &[mass_kg, damping_n_s_m, stiffness_n_m] = values.as_slice() else {
        bail!(
            "--robot-impedance: `M,C,K` (kg, N·s/m, N/m): three numbers, got {}",
            values.len()
        );
    };
    let z = silc_learner::Impedance {
        mass_kg,
        damping_n_s_m,
        stiffness_n_m,
    };
    z.validate("robot-impedance")
        .map_err(|e| anyhow::anyhow!("--{e}"))?;
    Ok(z)
}

fn finite_in(name: &str, v: f64, lo: f64, hi: f64) -> anyhow::Result<f64> {
    if !(v.is_finite() && (lo..=hi).contains(&v)) {
        bail!("--{name}: must be within {lo} to {hi}, got {v}");
    }
    Ok(v)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let config = args.scenario.load()?;
    let delay_s = finite_in("delay-ms", args.delay_ms, 0.0, 50.0)? / 1e3;
    let lag = match args.bandwidth_hz {
        Some(f) => {
            let tau = 1.0 / (std::f64::consts::TAU * finite_in("bandwidth-hz", f, 0.1, 1000.0)?);
            Lag::Second {
                tau1_s: tau,
                tau2_s: tau,
            }
        }
        None => match finite_in("lag-ms", args.lag_ms, 0.0, 1000.0)? {
            0.0 => Lag::None,
            ms => Lag::First { tau_s: ms / 1e3 },
        },
    };
    let bias = finite_in("bias-n", args.bias_n, -100.0, 100.0)?;
    let noise = finite_in("noise-n", args.noise_n, 0.0, 100.0)?;
    if !(2..=30).contains(&args.trials) {
        bail!("--trials: 2 to 30, got {}", args.trials);
    }
    if !(1..=10_000).contains(&args.from_trial) {
        bail!("--from-trial: 1 to 10000, got {}", args.from_trial);
    }
    let model = RobotModel {
        delay_s,
        lag,
        sensor: (bias != 0.0 || noise != 0.0).then_some(Sensor {
            bias_n: bias,
            noise_n: noise,
            drift_n: 0.0,
            lowpass_hz: None,
        }),
        impedance: args
            .robot_impedance
            .as_deref()
            .map(impedance_of)
            .transpose()?,
    };
    eprintln!(
        "tuning on the robot's model: 30 to 60 candidates, each on {} models, trials {} to {} each…",
        if model.impedance.is_some() {
            "ten"
        } else {
            "five"
        },
        args.from_trial,
        args.from_trial + args.trials - 1
    );
    let report = tune(&config, &model, args.from_trial, args.trials)?;
    if args.json {
        let tuned = report
            .recommended
            .as_ref()
            .map(|r| r.candidate.apply(&config));
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "report": report,
                "judged": {"from_trial": args.from_trial, "trials": args.trials},
                "scenario": tuned,
            }))?
        );
        return Ok(());
    }
    match model.impedance {
        None => println!(
            "{} candidates on the model and four models 30 % off (delay, lag)",
            report.candidates
        ),
        Some(_) => println!(
            "{} candidates on the model, four models 30 % off (delay, lag), and the five again with the scenario's impedance",
            report.candidates
        ),
    }
    let line = |what: &str, s: &Scored| line(what, s, args.from_trial);
    line("the scenario's own", &report.current);
    match &report.recommended {
        Some(r) => {
            line("recommended", r);
            let c = &r.candidate;
            let opt = |v: Option<f64>, what: &dyn Fn(f64) -> String| {
                v.map_or_else(|| "off".to_owned(), what)
            };
            println!(
                "  λ {:.3} m/N, damping {:.1} N·s/m, lead {}, in-trial share {}, dead band {}, gain decay {}, tare {}",
                c.learning_rate_m_n,
                c.damping_n_s_m,
                opt(c.learning_lead_s, &|v| format!("{v:.3} s")),
                c.in_trial_feedback
                    .map_or_else(|| "1 (the paper's)".to_owned(), |v| format!("{v:.2}")),
                opt(c.force_deadband_n, &|v| format!("{v:.3} N")),
                opt(c.gain_decay_after_trials, &|v| format!("after {v} trials")),
                opt(c.force_tare_s, &|v| format!("{v:.3} s"))
            );
        }
        None => println!(
            "no candidate learned on every model without ringing or a limit: nothing recommended"
        ),
    }
    Ok(())
}

/// How `s` did over the trials judged, from trial `from`.
fn line(what: &str, s: &Scored, from: usize) {
    let e = &s.true_error_n;
    // The fall by the fifth trial judged (or the last, of fewer).
    let k = e.len().clamp(1, 5) - 1;
    let fall = 100.0 * (1.0 - e[k] / e[0]);
    // What it is ranked by: the worst of the models.
    let worst = s.worst_ratio.get(k).map_or(f64::NAN, |r| 100.0 * (1.0 - r));
    println!(
        "{what:<20} true |f − fd| {:.3} N (trial {from}) → {:.3} N (trial {}), {fall:.0} % by trial {} ({worst:.0} % on the worst model); {}",
        e[0],
        e[e.len() - 1],
        from + e.len() - 1,
        from + k,
        s.why_not.as_deref().unwrap_or("safe on every model")
    );
}
