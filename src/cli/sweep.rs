//! `silc sweep`: the tuning lab from the command line. Variants of a
//! scenario simulated at once (GPU or CPU), `sweep.csv` with a row per
//! variant, `sweep.png` with the heat map, `sweep.json` with the report.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use plotters::prelude::*;
use silc_lab::estimate::TrialColumns;
use silc_lab::{Backend, Estimate, Progress, SessionModel, Sweep, SweepReport, SweepSpec};
use silc_sim::{Method, RunOptions};

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    scenario: super::simulate::ScenarioSource,
    /// Variants in all (whole replicates of the λ × speed-change grid).
    #[arg(long, default_value_t = 2000)]
    variants: usize,
    /// gpu, cpu, or auto (the GPU where an adapter exists).
    #[arg(long, default_value = "auto")]
    backend: String,
    /// Trials per variant (default: the scenario's).
    #[arg(long)]
    trials: Option<u32>,
    /// Converged: the mean |f − fd| of a trial below this (N).
    #[arg(long, default_value_t = 0.05, allow_negative_numbers = true)]
    threshold_n: f64,
    /// λ from, to (m/N); default a tenth to a hundred times the scenario's.
    #[arg(long, num_args = 2, value_names = ["FROM", "TO"])]
    learning_rate_range_m_n: Option<Vec<f64>>,
    /// Speed change per trial from, to (m/s).
    #[arg(long, num_args = 2, value_names = ["FROM", "TO"], allow_negative_numbers = true)]
    speed_change_range_m_s: Option<Vec<f64>>,
    /// Estimate the environment from two simulated trials instead of
    /// taking the scenario's (what a session does with its own trials).
    #[arg(long)]
    estimate: bool,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder for sweep.csv, sweep.png and sweep.json (created if missing).
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    robustness: super::simulate::RobustnessArgs,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let mut config = args.scenario.load()?;
    args.robustness.apply(&mut config.robustness);
    let backend = Backend::parse(&args.backend).map_err(|e| anyhow::anyhow!("--{e}"))?;
    if !(args.threshold_n.is_finite() && args.threshold_n > 0.0) {
        anyhow::bail!("--threshold-n must be a positive number");
    }
    let trials = args.trials.unwrap_or(config.iterations as u32);
    let estimate = if args.estimate {
        let e = estimate_from_two_trials(&config)?;
        let s = &e.summary;
        eprintln!(
            "environment estimate from 2 trials: ke median {:.3} N/m ({:.3}…{:.3}), {:.0} % of cells confident",
            s.stiffness_median_n_m,
            s.stiffness_min_n_m,
            s.stiffness_max_n_m,
            100.0 * s.confident_fraction
        );
        Some(e)
    } else {
        None
    };
    let model = SessionModel::from_scenario(&config, trials, args.threshold_n, estimate.as_ref())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let pair = |v: Option<Vec<f64>>| v.map(|v| [v[0], v[1]]);
    let spec = SweepSpec {
        variants: args.variants,
        trials: Some(trials),
        learning_rate_range_m_n: pair(args.learning_rate_range_m_n),
        speed_change_range_m_s: pair(args.speed_change_range_m_s),
        seed: args.seed,
        ..SweepSpec::default()
    };
    let sweep = Sweep::new(model, &spec).map_err(|e| {
        anyhow::anyhow!(
            "--{}: {e}",
            e.field().unwrap_or("variants").replace('_', "-")
        )
    })?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let started = Instant::now();
    let progress = Progress::default();
    let (traces, ran) = super::progress::follow(
        "sweep",
        || progress.fraction(),
        || silc_lab::simulate(&sweep.model, &sweep.variants, backend, &progress),
    )
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    let seconds = started.elapsed().as_secs_f64();
    let report = sweep.report(&traces);
    std::fs::write(args.out.join("sweep.csv"), sweep.csv(&traces))?;
    std::fs::write(
        args.out.join("sweep.json"),
        serde_json::to_string_pretty(&serde_json::json!({
            "scenario": config.name,
            "backend": ran.backend,
            "device": ran.device,
            "seconds": seconds,
            "variants": sweep.variants.len(),
            "estimate": estimate.as_ref().map(|e| &e.summary),
            "report": report,
        }))?,
    )?;
    draw_png(&report, &config.name, &args.out.join("sweep.png"))?;
    let c = report.counts;
    println!(
        "{} variants × {} trials of {} on {} ({}) in {seconds:.1} s: {} converged, {} slow, {} oscillating, {} unstable",
        sweep.variants.len(),
        report.trials,
        config.name,
        ran.backend,
        ran.device,
        c.converged,
        c.slow,
        c.oscillating,
        c.unstable
    );
    let nominal = &report.nominal;
    println!(
        "the scenario's own λ = {} m/N: {} ({})",
        nominal.variant.learning_rate_m_n,
        nominal.outcome.status.as_str(),
        nominal
            .outcome
            .trials_to_converge
            .map_or("not within the trials".into(), |n| format!(
                "converged in {n} trials"
            ))
    );
    if let Some(r) = &report.recommended {
        println!(
            "recommended λ = {:.4} m/N: {}{}",
            r.learning_rate_m_n,
            r.reason,
            r.largest_safe_m_n.map_or(String::new(), |l| format!(
                "; largest safe λ swept {l:.4} m/N"
            ))
        );
    }
    println!(
        "wrote {}/sweep.csv, sweep.png, sweep.json",
        args.out.display()
    );
    Ok(())
}

/// Two trials of the scenario in the simulator, and the environment they
/// show.
fn estimate_from_two_trials(config: &silc_sim::ScenarioConfig) -> anyhow::Result<Estimate> {
    let report = silc_sim::run(
        config,
        Method::Silc,
        RunOptions {
            iterations: Some(2),
            record_every: Some(1),
            ..RunOptions::default()
        },
    )?;
    let trials: Vec<TrialColumns> = report
        .iterations
        .iter()
        .map(|it| TrialColumns::from_samples(&it.samples))
        .collect();
    let path = silc_learner::NominalPath::new(&config.path)?;
    let grid = silc_learner::Grid::new(path.length(), config.grid_cell_m)?;
    Estimate::from_columns(grid, &trials).map_err(|e| anyhow::anyhow!("--estimate: {e}"))
}

/// A cell's colour: red where most replicates go unstable, orange where
/// most oscillate, green (1 trial) to yellow (all of them) by the median
/// trials to converge, grey for not within the trials.
fn cell_colour(c: &silc_lab::sweep::Cell, trials: f64) -> RGBColor {
    if c.unstable_fraction >= 0.5 {
        RGBColor(200, 40, 40)
    } else if c.oscillating_fraction >= 0.5 {
        RGBColor(240, 140, 30)
    } else if let Some(m) = c.median_trials {
        let w = if trials > 1.0 {
            (m - 1.0) / (trials - 1.0)
        } else {
            0.0
        };
        RGBColor(
            (26.0 + 228.0 * w) as u8,
            (150.0 + 74.0 * w) as u8,
            (65.0 + 15.0 * w) as u8,
        )
    } else {
        RGBColor(170, 170, 170)
    }
}

/// Where the scenario's own λ (on the log axis) and speed change fall on
/// the map, in cells.
fn nominal_cell(report: &SweepReport) -> (f64, f64) {
    let n = &report.nominal.variant;
    let at = |values: &[f64], v: f64, log: bool| {
        let f = |x: f64| if log { x.ln() } else { x };
        let (a, b) = (f(values[0]), f(values[values.len() - 1]));
        if values.len() == 1 || a == b {
            0.5
        } else {
            (f(v) - a) / (b - a) * (values.len() - 1) as f64 + 0.5
        }
    };
    (
        at(&report.learning_rates_m_n, n.learning_rate_m_n, true),
        at(&report.speed_changes_m_s, n.speed_change_m_s, false),
    )
}

/// The legend beside the map: what each colour says.
fn draw_legend(
    legend: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    trials: u32,
) -> anyhow::Result<()> {
    let items: [(&str, RGBColor); 6] = [
        ("1 trial", RGBColor(26, 150, 65)),
        (&format!("{} trials", trials), RGBColor(254, 224, 80)),
        ("not within", RGBColor(170, 170, 170)),
        ("oscillating", RGBColor(240, 140, 30)),
        ("unstable", RGBColor(200, 40, 40)),
        ("session (dot)", WHITE),
    ];
    for (i, (label, colour)) in items.iter().enumerate() {
        let y = 60 + 34 * i as i32;
        legend.draw(&Rectangle::new([(8, y), (30, y + 20)], colour.filled()))?;
        legend.draw(&Rectangle::new([(8, y), (30, y + 20)], BLACK))?;
        legend.draw(&Text::new(
            label.to_string(),
            (36, y + 3),
            ("sans-serif", 14),
        ))?;
    }
    legend.draw(&Text::new(
        "framed: recommended λ",
        (8, 60 + 34 * 6),
        ("sans-serif", 13),
    ))?;
    Ok(())
}

/// The heat map: λ across, the speed change per trial down; green for few
/// trials to converge, yellow for many, grey for not within the trials,
/// orange where most replicates oscillate, red where most go unstable; the
/// recommended λ framed, the scenario's own parameters marked.
fn draw_png(report: &SweepReport, name: &str, path: &std::path::Path) -> anyhow::Result<()> {
    super::fonts::register();
    let (nl, nb) = (
        report.learning_rates_m_n.len(),
        report.speed_changes_m_s.len(),
    );
    let root = BitMapBackend::new(path, (1000, 640)).into_drawing_area();
    root.fill(&WHITE)?;
    let (map, legend) = root.split_horizontally(860);
    let mut chart = ChartBuilder::on(&map)
        .caption(
            format!(
                "{name}: trials to converge (mean |f - fd| < {} N)",
                report.threshold_n
            ),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(0f64..nl as f64, 0f64..nb as f64)?;
    let lr = report.learning_rates_m_n.clone();
    let sc = report.speed_changes_m_s.clone();
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("learning rate λ (m/N)")
        .y_desc("speed change per trial (m/s)")
        .x_labels(nl.min(8))
        .y_labels(nb.min(10))
        .x_label_formatter(&|x| {
            let i = (x.floor() as usize).min(lr.len() - 1);
            format!("{:.3}", lr[i])
        })
        .y_label_formatter(&|y| {
            let i = (y.floor() as usize).min(sc.len() - 1);
            format!("{:+.3}", sc[i])
        })
        .draw()?;
    let trials = f64::from(report.trials);
    chart.draw_series(report.cells.iter().enumerate().map(|(k, c)| {
        let (row, col) = (k / nl, k % nl);
        let colour = cell_colour(c, trials);
        Rectangle::new(
            [
                (col as f64, row as f64),
                (col as f64 + 1.0, row as f64 + 1.0),
            ],
            colour.filled(),
        )
    }))?;
    if let Some(r) = &report.recommended
        && let Some(col) = report
            .learning_rates_m_n
            .iter()
            .position(|&l| l == r.learning_rate_m_n)
    {
        chart.draw_series(std::iter::once(Rectangle::new(
            [(col as f64, 0.0), (col as f64 + 1.0, nb as f64)],
            BLACK.stroke_width(3),
        )))?;
    }
    // The scenario's own λ and speed change, where they fall on the map.
    let (x, y) = nominal_cell(report);
    chart.draw_series(std::iter::once(Circle::new((x, y), 7, WHITE.filled())))?;
    chart.draw_series(std::iter::once(Circle::new(
        (x, y),
        7,
        BLACK.stroke_width(2),
    )))?;
    draw_legend(&legend, report.trials)?;
    root.present()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
