//! `silc simulate`: one scenario, one method, a row per trial.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use silc_learner::Robustness;
use silc_sim::{Method, RunOptions, RunReport, ScenarioConfig};

/// Which scenario: a built-in one or a file (`simulate`, `teach`, `sweep`,
/// `tune`).
#[derive(Debug, clap::Args)]
pub struct ScenarioSource {
    /// A built-in scenario: surface-fd0, surface-fd1, surface-fd-ramp,
    /// speed-up, speed-down, impedance-ke5, teach-one-obstacle,
    /// teach-two-obstacles (the paper's), teach-realistic, surface-realistic
    /// (a real cell: latency, a slow controller, a noisy sensor).
    #[arg(long, required_unless_present = "config", conflicts_with = "config")]
    pub scenario: Option<String>,
    /// A scenario file in JSON (.json) or TOML (.toml); see docs/src/scenarios.md.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

impl ScenarioSource {
    /// The scenario named or read.
    ///
    /// # Errors
    /// An unknown name, an unreadable or invalid file.
    pub fn load(&self) -> anyhow::Result<ScenarioConfig> {
        load_scenario(self.scenario.as_deref(), self.config.as_deref())
    }
}

/// Which scenario, and how much of it: shared by `simulate` and `teach`.
#[derive(Debug, clap::Args)]
pub struct ScenarioArgs {
    #[command(flatten)]
    pub source: ScenarioSource,
    /// silc, time-ilc, impedance, rbfnn, or passive (a demonstration: the
    /// robot follows the push, nothing is learned).
    #[arg(long, default_value = "silc")]
    pub method: String,
    /// Number of trials (default: the scenario's; 10, or 5 for teaching).
    #[arg(long)]
    pub iterations: Option<usize>,
    #[command(flatten)]
    pub robustness: RobustnessArgs,
}

/// The learner's robustness tools from the command line (`simulate`,
/// `teach`, `sweep`).
#[derive(Debug, clap::Args)]
pub struct RobustnessArgs {
    /// The tools as a whole: `plain` (the paper's law, every tool off) or
    /// `recommended`; the flags below change one tool.
    #[arg(long, value_parser = ["plain", "recommended"])]
    pub robustness: Option<String>,
    /// The Q-filter's cut-off wavelength (m), or `off`.
    #[arg(long, value_parser = length_or_off)]
    pub q_filter_m: Option<Off>,
    /// The most a trial may change the learned path (m), or `off`.
    #[arg(long, value_parser = length_or_off)]
    pub max_change_m: Option<Off>,
    /// The force deadband (N), or `off`.
    #[arg(long, value_parser = length_or_off)]
    pub deadband_n: Option<Off>,
    /// The soft start's length (m), or `off`.
    #[arg(long, value_parser = length_or_off)]
    pub soft_start_m: Option<Off>,
    /// The force sensor's tare at the start of each trial (s), or `off`.
    #[arg(long, value_parser = length_or_off)]
    pub tare_s: Option<Off>,
    /// The share (0 to 1) of eq. (18)'s force filter in the reference
    /// within a trial (0: learn between trials only), or `off` (1, the
    /// paper's law).
    #[arg(long, value_parser = share_or_off)]
    pub in_trial_feedback: Option<Off>,
    /// The learning's phase lead (s), or `off`.
    #[arg(long, value_parser = length_or_off)]
    pub lead_s: Option<Off>,
    /// After this many trials the learning rate decays as n/j, or `off`.
    #[arg(long, value_parser = length_or_off)]
    pub gain_decay_after: Option<Off>,
}

impl RobustnessArgs {
    /// The flags given, applied to `r`.
    pub fn apply(&self, r: &mut Robustness) {
        match self.robustness.as_deref() {
            Some("plain") => *r = Robustness::PLAIN,
            Some(_) => *r = Robustness::RECOMMENDED,
            None => {}
        }
        for (flag, field) in [
            (self.q_filter_m, &mut r.q_filter_m),
            (self.max_change_m, &mut r.max_change_per_trial_m),
            (self.deadband_n, &mut r.force_deadband_n),
            (self.soft_start_m, &mut r.soft_start_m),
            (self.tare_s, &mut r.force_tare_s),
            (self.in_trial_feedback, &mut r.in_trial_feedback),
            (self.lead_s, &mut r.learning_lead_s),
            (self.gain_decay_after, &mut r.gain_decay_after_trials),
        ] {
            if let Some(Off(v)) = flag {
                *field = v;
            }
        }
    }
}

/// A positive number, or `off` (`None`).
#[derive(Debug, Clone, Copy)]
pub struct Off(pub Option<f64>);

fn length_or_off(text: &str) -> Result<Off, String> {
    if text == "off" {
        return Ok(Off(None));
    }
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(Off(Some(v))),
        _ => Err(format!("a number > 0 or `off`, got {text:?}")),
    }
}

fn share_or_off(text: &str) -> Result<Off, String> {
    if text == "off" {
        return Ok(Off(None));
    }
    match text.parse::<f64>() {
        Ok(v) if (0.0..=1.0).contains(&v) => Ok(Off(Some(v))),
        _ => Err(format!("a number from 0 to 1 or `off`, got {text:?}")),
    }
}

impl ScenarioArgs {
    /// The scenario, the method and the trial count, checked.
    ///
    /// # Errors
    /// An unknown scenario or method, an unreadable file, zero trials.
    pub fn load(&self) -> anyhow::Result<(ScenarioConfig, Method)> {
        let mut scenario = self.source.load()?;
        let method = Method::parse(&self.method)?;
        if let Some(0) = self.iterations {
            bail!("--iterations must be at least 1");
        }
        self.robustness.apply(&mut scenario.robustness);
        Ok((scenario, method))
    }
}

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Control rate in Hz (default: the scenario's, 1000).
    #[arg(long)]
    rate_hz: Option<f64>,
    /// Seed for the random parts (sensor noise, human-like speed).
    #[arg(long)]
    seed: Option<u64>,
    /// Print one JSON object on stdout instead of a table.
    #[arg(long)]
    json: bool,
    /// Print the scenario itself as JSON (a starting point for --config) and exit.
    #[arg(long)]
    print_config: bool,
}

/// Loads a scenario from `--scenario` or `--config`.
pub fn load_scenario(name: Option<&str>, config: Option<&Path>) -> anyhow::Result<ScenarioConfig> {
    match (name, config) {
        (Some(name), None) => Ok(silc_sim::built_in(name)?),
        (None, Some(path)) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            let scenario: ScenarioConfig = match path.extension().and_then(|e| e.to_str()) {
                Some("json") => serde_json::from_str(&text)
                    .with_context(|| format!("parsing {}", path.display()))?,
                Some("toml") => {
                    toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?
                }
                _ => bail!("--config: {} must end in .json or .toml", path.display()),
            };
            Ok(scenario)
        }
        _ => bail!("give either --scenario NAME or --config FILE"),
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let (scenario, method) = args.scenario.load()?;
    if args.print_config {
        println!("{}", serde_json::to_string_pretty(&scenario)?);
        return Ok(());
    }
    let options = RunOptions {
        iterations: args.scenario.iterations,
        rate_hz: args.rate_hz,
        seed: args.seed,
        record_every: None,
    };
    let report = silc_sim::run(&scenario, method, options)?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print!("{}", table(&report));
    }
    Ok(())
}

/// The human-readable table of a run.
pub fn table(report: &RunReport) -> String {
    let mut out = format!(
        "scenario {}  method {}  rate {} Hz\n",
        report.scenario, report.method, report.rate_hz
    );
    // The learner's figure first; where its tare or dead band changed it,
    // the measured one beside it; where the sensor lies (noise, bias,
    // lag), the true error too.
    let differs = |a: f64, b: f64| (a - b).abs() > 1e-12;
    let conditioned = report.iterations.iter().any(|it| {
        differs(
            it.measured_mean_abs_force_error_n,
            it.mean_abs_force_error_n,
        )
    });
    let sensed = report.iterations.iter().any(|it| {
        differs(
            it.true_mean_abs_force_error_n,
            it.measured_mean_abs_force_error_n,
        )
    });
    out.push_str(&format!(
        "trial  speed m/s  mean|ef| N{}{}  rms ef N  max|ef| N  rms path err m  status\n",
        if conditioned {
            "  measured mean|f-fd| N"
        } else {
            ""
        },
        if sensed { "  true mean|ef| N" } else { "" }
    ));
    for it in &report.iterations {
        let mut true_error = String::new();
        if conditioned {
            true_error.push_str(&format!("  {:>21.4}", it.measured_mean_abs_force_error_n));
        }
        if sensed {
            true_error.push_str(&format!("  {:>15.4}", it.true_mean_abs_force_error_n));
        }
        out.push_str(&format!(
            "{:>5}  {:>9.3}  {:>10.4}{true_error}  {:>8.4}  {:>9.4}  {:>14.5}  {}{}\n",
            it.iteration,
            it.speed_m_s,
            it.mean_abs_force_error_n,
            it.rms_force_error_n,
            it.max_abs_force_error_n,
            it.rms_path_error_m,
            it.status,
            it.abort_reason
                .as_ref()
                .map(|a| format!(": {a}"))
                .unwrap_or_default()
        ));
    }
    if let Some(it) = report.iterations.last()
        && let Some(tick) = it.diverged_at_tick
    {
        out.push_str(&format!(
            "verdict: diverged in trial {} at tick {tick} ({}); the run stops there\n",
            it.iteration,
            it.abort_reason
                .as_deref()
                .unwrap_or("the state stopped being finite"),
        ));
    }
    out
}
