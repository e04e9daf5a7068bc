//! `silc teach`: trials on a robot through the adapter interface — the
//! simulated robot, the two-link arm, or a real robot over the bridge — with
//! safety limits, on the real-time runner thread.

use std::path::PathBuf;
use std::sync::mpsc;

use anyhow::{Context, bail};
use serde::Serialize;
use silc_learner::{Profile, SafetyConfig, SpatialFunction, TrialSample, Tuning};
use silc_robot::{
    ChannelSink, Event, Guarded, Lending, OpenEnv, Pace, Robot, RobotHandle, Runner, TrialReport,
    TrialStatus,
};
use silc_sim::{Method, Prepared, RunOptions};

use super::simulate::ScenarioArgs;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// sim (the ideal closed loop), arm (the two-link arm with full
    /// dynamics), bridge:ADDR (listen at ADDR for a robot's driver) or
    /// franka:HOST[:PORT] (a Franka arm's FCI).
    #[arg(long, default_value = "sim")]
    robot: String,
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Control rate of a simulated robot in Hz (default: the scenario's); a
    /// bridge robot declares its own.
    #[arg(long)]
    rate_hz: Option<f64>,
    /// Seed for the random parts of the simulation.
    #[arg(long)]
    seed: Option<u64>,
    /// How fast a simulated robot runs: a factor of real time, or max.
    #[arg(long, default_value = "max")]
    time_scale: String,
    /// Safety limits: collaborative, simulation, or a JSON or TOML file with
    /// every limit (docs/src/teach.md). Default: collaborative, or simulation
    /// for the ideal simulated robot.
    #[arg(long)]
    safety: Option<String>,
    /// Write the path the robot traced in the last trial as a scenario's
    /// `initial_path_m` (JSON) — with --method passive, a demonstration.
    #[arg(long)]
    save_path: Option<PathBuf>,
    /// With bridge:ADDR, the key a driver must give (also `SILC_TOKEN`);
    /// needed for an address off loopback.
    #[arg(long, env = "SILC_TOKEN", hide_env_values = true)]
    key: Option<String>,
    /// Print one JSON object on stdout instead of a table.
    #[arg(long)]
    json: bool,
    /// advise: after the first trial the robot is identified from it and
    /// the learner's parameters tuned for it, the recommendation printed;
    /// auto: the same, applied from the next trial on (and re-checked
    /// every 3 trials); off: the scenario's parameters throughout. Default:
    /// the scenario's `tuning` (off for the paper's presets).
    #[arg(long, value_parser = ["off", "advise", "auto"])]
    tuning: Option<String>,
    /// Before trial 1, an identification trial (with --tuning advise or
    /// auto): the robot goes along the path at trial 1's pace while its
    /// reference makes a step and a chirp of a few millimetres along the
    /// first normal, within the limits; nothing is learned, and the tuner
    /// identifies the robot from it.
    #[arg(long)]
    identify: bool,
    #[command(flatten)]
    franka: super::franka::FrankaArgs,
}

/// One trial as `--json` prints it: `silc simulate`'s fields, and how the
/// trial ended.
#[derive(Debug, Serialize)]
struct Row {
    iteration: u32,
    speed_m_s: f64,
    mean_abs_force_error_n: f64,
    rms_force_error_n: f64,
    max_abs_force_error_n: f64,
    /// Unknown (null) for a real robot.
    rms_path_error_m: Option<f64>,
    status: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    abort_reason: Option<String>,
    samples: u64,
    deadline_misses: u64,
}

#[derive(Debug, Serialize)]
struct Output {
    scenario: String,
    method: Method,
    robot: String,
    rate_hz: f64,
    iterations: Vec<Row>,
}

/// Parses `--time-scale`.
pub fn parse_pace(text: &str) -> anyhow::Result<Pace> {
    if text == "max" {
        return Ok(Pace::AsFastAsPossible);
    }
    match text.parse::<f64>() {
        Ok(k) if k.is_finite() && k > 0.0 => Ok(Pace::Scaled(k)),
        _ => bail!("--time-scale: {text:?} is neither a positive number nor max"),
    }
}

fn load_safety(arg: Option<&str>) -> anyhow::Result<Option<SafetyConfig>> {
    let path = match arg {
        None => return Ok(None),
        Some("collaborative") => return Ok(Some(SafetyConfig::collaborative())),
        Some("simulation") => return Ok(Some(SafetyConfig::simulation())),
        Some(file) => std::path::Path::new(file),
    };
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let config: SafetyConfig = if path.extension().is_some_and(|e| e == "toml") {
        toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?
    } else {
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?
    };
    Ok(Some(config))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let (scenario, method) = args.scenario.load()?;
    let pace = parse_pace(&args.time_scale)?;
    let safety = load_safety(args.safety.as_deref())?;
    let options = RunOptions {
        iterations: args.scenario.iterations,
        rate_hz: args.rate_hz,
        seed: args.seed,
        ..RunOptions::default()
    };
    let kinds = silc_server::kinds::registry(args.franka.options()?);
    let request = kinds
        .parse_cli(&args.robot)
        .map_err(|e| anyhow::anyhow!("--robot: {e}"))?;
    let kind = kinds
        .kind(&request.kind, "robot")
        .map_err(|e| anyhow::anyhow!("--robot: {e}"))?;
    if !kind.simulated() && args.rate_hz.is_some() {
        bail!("--rate-hz: a {} robot runs at its own rate", kind.name());
    }
    let robot_options = kind
        .check_options(&request.options)
        .map_err(|e| anyhow::anyhow!("--robot: {e}"))?;
    let env = OpenEnv {
        key: args.key.clone(),
    };
    let handle = kind
        .open(&args.robot, &robot_options, &env)
        .map_err(|e| anyhow::anyhow!("--robot: {e}"))?;
    // A real robot: once it answers (its driver connected, the arm
    // reached), the learner runs at its rate.
    let rate_hz = wait_ready(&*handle, kind.connect_timeout())?;
    let prepared = scenario.prepare(
        method,
        RunOptions {
            rate_hz: rate_hz.or(options.rate_hz),
            ..options
        },
    )?;
    let mode = match args.tuning.as_deref() {
        Some("auto") => Tuning::Auto,
        Some("advise") => Tuning::Advise,
        Some(_) => Tuning::Off,
        None => scenario.tuning,
    };
    let limits = |prepared: &Prepared| safety.unwrap_or_else(|| prepared.safety(kind.safety()));
    let lend = |prepared: &Prepared| -> anyhow::Result<Lent> {
        let document = serde_json::to_value(&prepared.config)?;
        let robot = handle
            .lend(&Lending {
                axes: prepared.axes,
                scenario: Some(&document),
                method: method.name(),
                hand: None,
            })
            .map_err(|e| anyhow::anyhow!("--robot: {e}"))?;
        Ok(Guarded::new(robot, limits(prepared))?)
    };
    if args.identify && mode == Tuning::Off {
        bail!("--identify: the identification trial is the tuner's; give --tuning advise or auto");
    }
    let reports = if mode == Tuning::Off {
        play(
            lend(&prepared)?,
            &prepared,
            pace,
            1..=prepared.plans.len(),
            None,
        )?
        .reports
    } else {
        tuned_play(&prepared, method, pace, mode, args.identify, &lend, &limits)?
    };
    if let Some(path) = &args.save_path {
        save_traced(path, &reports)?;
    }
    let output = Output {
        scenario: prepared.config.name.clone(),
        method,
        robot: args.robot.clone(),
        rate_hz: prepared.config.rate_hz,
        iterations: reports.iter().map(row).collect(),
    };
    if args.json {
        println!("{}", serde_json::to_string(&output)?);
    } else {
        print!("{}", table(&output));
    }
    Ok(())
}

/// Waits until `robot` can run a trial (within `timeout` where its kind
/// has one), saying where it is reached; its control rate, if it has one.
fn wait_ready(
    robot: &dyn RobotHandle,
    timeout: Option<std::time::Duration>,
) -> anyhow::Result<Option<f64>> {
    let started = std::time::Instant::now();
    let mut said = false;
    loop {
        match robot.ready() {
            Ok(rate) => return Ok(rate),
            Err(e) => {
                if !said {
                    if let Some(what) = robot.waiting() {
                        eprintln!("{what}");
                    }
                    said = true;
                }
                if timeout.is_some_and(|t| started.elapsed() > t) {
                    bail!("--robot: {e}");
                }
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// A robot lent for a run of trials, its limits around it.
type Lent = Guarded<Box<dyn Robot + Send>>;

/// What [`play`] ran: each trial's report, and the last trial's samples.
struct Played {
    reports: Vec<TrialReport>,
    last: Vec<TrialSample>,
}

/// Runs trials `trials` on the real-time thread, the controller resumed
/// from `resume` (profiles, trials learned) where given; this thread keeps
/// the samples.
fn play<R: Robot + 'static>(
    robot: Guarded<R>,
    prepared: &Prepared,
    pace: Pace,
    trials: std::ops::RangeInclusive<usize>,
    resume: Option<(Vec<Profile>, u32)>,
) -> anyhow::Result<Played> {
    let (tx, rx) = mpsc::sync_channel::<Event>(1024);
    let prepared = prepared.clone();
    let mut controller = prepared.controller.clone();
    if let Some((profiles, learned)) = resume {
        controller.resume(profiles, learned)?;
    }
    let mut runner = Runner::new(robot, controller, pace);
    let worker = std::thread::Builder::new()
        .name("silc-rt".into())
        .spawn(move || {
            // Real-time priority where the system grants it.
            if let Err(e) = silc_robot::realtime::promote_current_thread(70) {
                tracing::debug!("the control thread keeps normal priority: {e}");
            }
            let mut out = ChannelSink::new(tx, None);
            for j in trials {
                let start = runner.controller().start_offsets(prepared.axes);
                let report = runner.run_trial(&prepared.trial_spec(j, &start), &mut out);
                if report.status != TrialStatus::Completed {
                    break;
                }
            }
        })?;
    let mut reports = Vec::new();
    let mut last = Vec::new();
    let mut kept = Vec::new();
    for event in rx {
        match event {
            Event::Samples { samples, .. } => kept.extend_from_slice(&samples),
            Event::Ended(report) => {
                if report.samples != kept.len() as u64 {
                    bail!(
                        "trial {}: {} samples ran, {} reached storage",
                        report.trial,
                        report.samples,
                        kept.len()
                    );
                }
                last = std::mem::take(&mut kept);
                reports.push(*report);
            }
            Event::Started { .. } => {}
        }
    }
    worker
        .join()
        .map_err(|_| anyhow::anyhow!("the real-time thread panicked"))?;
    Ok(Played { reports, last })
}

/// The trials with the tuner: the first (and the next while it cannot
/// tell) with the scenario's parameters — in `auto`, learning between
/// trials only while the robot is unknown ([`Robustness::cautious`]); the
/// robot identified from it and the parameters tuned on the lab's model
/// of it under the limits it runs with, said on stderr; in `auto` applied
/// from the next trial on, what was learned kept, and tuned again every
/// few trials. With `identify`, an identification trial before trial 1
/// is tuned from first.
///
/// [`Robustness::cautious`]: silc_learner::Robustness::cautious
fn tuned_play(
    prepared: &Prepared,
    method: Method,
    pace: Pace,
    mode: Tuning,
    identify: bool,
    lend: &dyn Fn(&Prepared) -> anyhow::Result<Lent>,
    limits: &dyn Fn(&Prepared) -> SafetyConfig,
) -> anyhow::Result<Vec<TrialReport>> {
    let total = prepared.plans.len();
    let recheck = silc_lab::tune::RECHECK_EVERY;
    let cautious = |p: &Prepared| cautious(p, method);
    // The scenario the tuner tunes: the parameters as they are, under the
    // limits the robot runs with.
    let tuned_config = |p: &Prepared| silc_sim::ScenarioConfig {
        safety: Some(limits(p)),
        ..p.config.clone()
    };
    // The parameters the tuner tunes, and the ones the trials run with.
    let mut current = prepared.clone();
    let mut running = if mode == Tuning::Auto {
        cautious(prepared)?
    } else {
        prepared.clone()
    };
    let mut reports: Vec<TrialReport> = Vec::new();
    let mut resume = None;
    let mut before = None;
    // What a tuning after trial `until` makes of the trials after it: the
    // trial the next check follows.
    let settle = |tuned: Tuned,
                  until: usize,
                  current: &mut Prepared,
                  running: &mut Prepared|
     -> anyhow::Result<usize> {
        Ok(match (tuned, mode) {
            (Tuned::CannotTell, _) => until + 1,
            (Tuned::Changed(mut tuned), Tuning::Auto) => {
                eprintln!("tuner: applied from trial {} on", until + 1);
                tuned.safety = current.config.safety;
                *current = tuned.prepare(method, RunOptions::default())?;
                *running = current.clone();
                until + recheck
            }
            (Tuned::Stays, Tuning::Auto) => {
                *running = current.clone();
                until + recheck
            }
            // Nothing learned safely on the model: between trials only.
            (Tuned::NothingSafe, Tuning::Auto) => {
                *running = cautious(current)?;
                until + recheck
            }
            // The robot as before: the trials stay as they run.
            (Tuned::AsBefore, Tuning::Auto) => until + recheck,
            // Advised once.
            _ => total,
        })
    };
    let (mut from, mut check) = (1, 1);
    if identify && let Some((ran, samples)) = identification_trial(lend, &running, method, pace)? {
        let name = "the identification trial";
        let tuned = tune_from(
            &tuned_config(&current),
            &ran,
            0,
            name,
            &samples,
            &mut before,
        );
        check = settle(tuned, 0, &mut current, &mut running)?.max(1);
    }
    while from <= total {
        let until = check.clamp(from, total);
        let played = play(lend(&running)?, &running, pace, from..=until, resume.take())?;
        let ran = played.reports.len();
        let completed = played
            .reports
            .last()
            .is_some_and(|r| r.status == TrialStatus::Completed);
        reports.extend(played.reports);
        if ran < until - from + 1 || !completed || until == total {
            break;
        }
        let learned = u32::try_from(until).unwrap_or(u32::MAX);
        resume = reports
            .last()
            .and_then(|r| r.profile.clone())
            .map(|p| (p, learned));
        from = until + 1;
        let name = format!("trial {until}");
        let config = tuned_config(&current);
        let ran = config.session();
        let tuned = tune_from(&config, &ran, until, &name, &played.last, &mut before);
        check = settle(tuned, until, &mut current, &mut running)?;
    }
    Ok(reports)
}

/// `prepared` learning between trials only while the robot is unknown
/// ([`Robustness::cautious`](silc_learner::Robustness::cautious)), said on
/// stderr where that changes it.
fn cautious(p: &Prepared, method: Method) -> anyhow::Result<Prepared> {
    let mut config = p.config.clone();
    config.robustness = config.robustness.cautious(config.session().teaches());
    if config == p.config {
        return Ok(p.clone());
    }
    eprintln!(
        "tuner: until the robot is identified, its trials learn between trials only{}",
        if config.robustness.force_tare_s != p.config.robustness.force_tare_s {
            ", the sensor tared at each trial's start"
        } else {
            ""
        }
    );
    Ok(config.prepare(method, RunOptions::default())?)
}

/// An identification trial before trial 1 of `running`, at its pace and
/// from its start, under its impedance damped
/// ([`identification_impedance`](silc_lab::motion::identification_impedance)):
/// the motion sized to the limits the robot runs under, said on stderr
/// first. The session as it ran and its samples, where it completed.
fn identification_trial(
    lend: &dyn Fn(&Prepared) -> anyhow::Result<Lent>,
    running: &Prepared,
    method: Method,
    pace: Pace,
) -> anyhow::Result<Option<(silc_learner::TeachingSession, Vec<TrialSample>)>> {
    let mut config = running.config.clone();
    config.impedance = silc_lab::motion::identification_impedance(&config.session(), 1);
    let ran = config.session();
    let mut identifying = config.prepare(method, RunOptions::default())?;
    let lent = lend(&identifying)?;
    let start = identifying.controller.start_offsets(identifying.axes);
    let spec = identifying.trial_spec(1, &start);
    let motion = silc_lab::motion::IdentificationMotion::for_trial(
        &ran,
        1,
        spec.grid.length,
        spec.plan.speed_m_s,
        lent.config(),
        silc_robot::Robot::info(&lent).rate_hz,
    )?;
    eprintln!(
        "identification: before trial 1: {motion}. The impedance's damping {:.0} N·s/m; nothing is learned",
        ran.impedance.damping_n_s_m
    );
    identifying.controller = Box::new(motion.controller(start));
    let played = play(lent, &identifying, pace, 1..=1, None)?;
    Ok(match played.reports.last().map(|r| &r.status) {
        Some(TrialStatus::Completed) => Some((ran, played.last)),
        Some(TrialStatus::Aborted { reason }) => {
            eprintln!("identification: aborted ({reason}); the tuner goes on from trial 1");
            None
        }
        None => {
            eprintln!("identification: it did not run; the tuner goes on from trial 1");
            None
        }
    })
}

/// What the tuner made of a trial.
enum Tuned {
    /// The trial could not tell: the next one is tried.
    CannotTell,
    /// Nothing to change: the parameters are the best found.
    Stays,
    /// No candidate was safe on every model (or the tuner failed).
    NothingSafe,
    /// Re-checked: the robot responds as when it was tuned.
    AsBefore,
    /// The scenario with the recommendation applied.
    Changed(Box<silc_sim::ScenarioConfig>),
}

/// The scenario tuned for the robot that ran `samples` (trial `n`, 0 for
/// an identification before trial 1; `name` in words) as the session
/// `ran` (an identification's impedance is its own), what was found said
/// on stderr. `before`: what the tuner found last (a
/// re-check tunes only where the robot drifted from it or the trials
/// until the next re-check go at paces it did not judge), then this.
fn tune_from(
    config: &silc_sim::ScenarioConfig,
    ran: &silc_learner::TeachingSession,
    n: usize,
    name: &str,
    samples: &[TrialSample],
    before: &mut Option<silc_lab::tune::Last>,
) -> Tuned {
    let last = before.as_ref().and_then(|b| b.impedance);
    let observed = match silc_lab::observe::identify_trial_near(ran, samples, last) {
        Ok(o) => o,
        Err(e) => {
            eprintln!("tuner: {name} cannot tell ({e}); the next trial is tried");
            return Tuned::CannotTell;
        }
    };
    match silc_lab::tune::why_tune(config, before.as_ref(), &observed.response, n) {
        None => {
            eprintln!("tuner: {name}: the robot responds as before: nothing to tune");
            return Tuned::AsBefore;
        }
        Some(silc_lab::tune::Why::NewPaces) => eprintln!(
            "tuner: {name}: the robot responds as before, and the next trials go at paces not judged yet"
        ),
        Some(_) => {}
    }
    *before = Some(silc_lab::tune::Last {
        response: observed.response,
        judged_from: n + 1,
        impedance: observed.model.impedance,
    });
    let r = &observed.response;
    eprintln!(
        "tuner: from {name}: {:.0} ms late, a {:.0} ms lag (explains {:.2} % of the motion){}, sensor noise {:.2} N as read; tuning on its model…",
        1e3 * r.delay_s,
        1e3 * r.lag.time_constant_s(),
        100.0 * r.explained,
        match observed.law {
            silc_lab::observe::Law::ForceError => "",
            silc_lab::observe::Law::Force => ", giving way to the measured force",
        },
        observed.noise_n
    );
    eprintln!("tuner: {}", observed.impedance);
    eprintln!("tuner: {}", observed.bias);
    let report = match silc_lab::tune::tune(config, &observed.model, n + 1, silc_lab::tune::TRIALS)
    {
        Ok(report) => report,
        Err(e) => {
            eprintln!("tuner: {e}");
            return Tuned::NothingSafe;
        }
    };
    let Some(best) = report.recommended else {
        eprintln!("tuner: no candidate learned on every model without ringing or a limit");
        return Tuned::NothingSafe;
    };
    if best.candidate == silc_lab::tune::current(config) {
        eprintln!("tuner: the parameters now are the best found: they stay");
        return Tuned::Stays;
    }
    // How far the error falls by the fifth trial judged, in words (a
    // rise said as one: "-0 %" read as nothing).
    let fall = |e: &[f64]| match e.get(4).map(|e5| 100.0 * (1.0 - e5 / e[0])) {
        Some(f) if f >= 0.5 => format!("falls {f:.0} %"),
        Some(f) if f > -0.5 => "stays".to_owned(),
        Some(f) => format!("rises {:.0} %", -f),
        None => "–".to_owned(),
    };
    let now = &report.current;
    eprintln!(
        "tuner: recommended {} (on the model the error {} by trial 5; with the parameters now it {}{})",
        best.candidate.overrides(),
        fall(&best.true_error_n),
        fall(&now.true_error_n),
        now.why_not
            .as_deref()
            .map_or_else(String::new, |why| format!(", and they are not safe: {why}"))
    );
    Tuned::Changed(Box::new(best.candidate.apply(config)))
}

fn row(r: &TrialReport) -> Row {
    let (status, abort_reason) = match &r.status {
        TrialStatus::Completed => ("completed", None),
        TrialStatus::Aborted { reason } => ("aborted", Some(reason.to_string())),
    };
    Row {
        iteration: r.trial,
        speed_m_s: r.speed_m_s,
        mean_abs_force_error_n: r.mean_abs_force_error_n,
        rms_force_error_n: r.rms_force_error_n,
        max_abs_force_error_n: r.max_abs_force_error_n,
        rms_path_error_m: r.rms_path_error_m,
        status,
        abort_reason,
        samples: r.samples,
        deadline_misses: r.deadline_misses,
    }
}

fn table(o: &Output) -> String {
    let mut out = format!(
        "scenario {}  method {}  robot {}  rate {} Hz\n",
        o.scenario, o.method, o.robot, o.rate_hz
    );
    out.push_str("trial  speed m/s  mean|ef| N  rms ef N  max|ef| N  rms path err m  status\n");
    for r in &o.iterations {
        let path = r
            .rms_path_error_m
            .map_or_else(|| "-".to_owned(), |p| format!("{p:.5}"));
        out.push_str(&format!(
            "{:>5}  {:>9.3}  {:>10.4}  {:>8.4}  {:>9.4}  {:>14}  {}{}\n",
            r.iteration,
            r.speed_m_s,
            r.mean_abs_force_error_n,
            r.rms_force_error_n,
            r.max_abs_force_error_n,
            path,
            r.status,
            r.abort_reason
                .as_ref()
                .map(|a| format!(": {a}"))
                .unwrap_or_default()
        ));
    }
    out
}

/// Writes the last trial's traced path (or learned profile) as
/// `initial_path_m`: one table function per axis.
fn save_traced(path: &PathBuf, reports: &[TrialReport]) -> anyhow::Result<()> {
    let Some(last) = reports.last() else {
        bail!("--save-path: no trial ran");
    };
    let profiles = last
        .traced
        .as_ref()
        .or(last.profile.as_ref())
        .context("--save-path: this method neither traces nor learns a path")?;
    let functions: Vec<SpatialFunction> = profiles.iter().map(Profile::to_function).collect();
    std::fs::write(path, serde_json::to_string_pretty(&functions)?)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
