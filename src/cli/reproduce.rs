//! `silc reproduce`: every paper scenario with every method it is compared
//! with; CSV per run, an SVG per figure, and `summary.md`.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use anyhow::Context;
use plotters::prelude::*;
use silc_sim::{Method, RunOptions, RunReport};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Folder for the CSV files, plots and summary (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Rate of the samples written to the CSV files (Hz); the simulation
    /// itself runs at the scenario's control rate (1 kHz).
    #[arg(long, default_value_t = 100.0)]
    csv_rate_hz: f64,
}

/// The paper's Table I: mean interaction force per trial (N).
const TABLE_I: [(&str, [f64; 5]); 2] = [
    ("teach-one-obstacle", [6.47, 4.15, 2.56, 1.89, 1.39]),
    ("teach-two-obstacles", [6.27, 3.76, 2.45, 2.06, 1.75]),
];

/// Which figure of the paper each plot stands for.
const FIGURES: [(&str, &str); 8] = [
    ("surface-fd0", "Figs. 2-3: surface exploration, fd = 0"),
    ("surface-fd1", "Fig. 4: fd = 1 N"),
    ("surface-fd-ramp", "Fig. 5: fd = 1 - s/(2 pi) N"),
    (
        "speed-up",
        "Fig. 6: speed rising, sILC against time-based ILC",
    ),
    (
        "speed-down",
        "Fig. 7: speed falling, sILC against time-based ILC",
    ),
    (
        "impedance-ke5",
        "Fig. 8: sILC against impedance control, ke = 5",
    ),
    (
        "teach-one-obstacle",
        "Figs. 11, 13: teaching, one obstacle; sILC against the RBF network",
    ),
    (
        "teach-two-obstacles",
        "Figs. 12, 14: teaching, two obstacles; sILC against the RBF network",
    ),
];

pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.csv_rate_hz.is_finite() && args.csv_rate_hz > 0.0) {
        anyhow::bail!(
            "--csv-rate-hz must be a positive number, got {}",
            args.csv_rate_hz
        );
    }
    fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let mut summary = String::from("# silc reproduce: the paper's simulations and experiments\n\n");
    summary.push_str(
        "Mean |f - fd| per trial (N) from `silc simulate`, for every built-in scenario and every method \
         the paper compares on it. Plots are the SVG files beside this page; per-sample data the CSV files.\n\n",
    );
    let runs: usize = FIGURES
        .iter()
        .map(|(name, _)| silc_sim::paper_methods(name).len())
        .sum();
    let bar = super::progress::Bar::new(runs as u64, "reproduce");
    for (name, figure) in FIGURES {
        bar.say(name);
        let scenario = silc_sim::paper(name)?;
        let every = ((scenario.rate_hz / args.csv_rate_hz).round() as usize).max(1);
        let mut reports = Vec::new();
        for &method in silc_sim::paper_methods(name) {
            let report = silc_sim::run(
                &scenario,
                method,
                RunOptions {
                    record_every: Some(every),
                    ..Default::default()
                },
            )?;
            write_csv(&args.out.join(format!("{name}-{method}.csv")), &report)?;
            reports.push(report);
            bar.inc(1);
        }
        let plot = args.out.join(format!("{name}.svg"));
        plot_runs(&plot, figure, &reports)
            .with_context(|| format!("plotting {}", plot.display()))?;
        let _ = writeln!(
            summary,
            "## {name}\n\n{figure}. {}\n\n![{name}]({name}.svg)\n",
            scenario.description
        );
        summary.push_str(&force_table(&reports));
        bar.println(&format!("{name}: done"));
    }
    bar.finish();
    summary.push_str(&table_i_section(&args.out)?);
    fs::write(args.out.join("summary.md"), summary)?;
    println!("wrote {}", args.out.display());
    Ok(())
}

fn force_table(reports: &[RunReport]) -> String {
    let mut out = String::from("| trial |");
    for r in reports {
        let _ = write!(
            out,
            " {} mean abs(ef) N | {} rms path error m |",
            r.method, r.method
        );
    }
    out.push_str("\n|---|");
    out.push_str(&"---|---|".repeat(reports.len()));
    out.push('\n');
    for i in 0..reports[0].iterations.len() {
        let _ = write!(out, "| {} |", i + 1);
        for r in reports {
            let it = &r.iterations[i];
            let _ = write!(
                out,
                " {:.4} | {:.5} |",
                it.mean_abs_force_error_n, it.rms_path_error_m
            );
        }
        out.push('\n');
    }
    out.push('\n');
    out
}

fn table_i_section(_out: &Path) -> anyhow::Result<String> {
    let mut s = String::from(
        "## Table I: mean interaction force per trial, paper against simulation\n\n\
         | trial | exp. 1 paper N | exp. 1 sILC sim N | exp. 2 paper N | exp. 2 sILC sim N |\n|---|---|---|---|---|\n",
    );
    let mut sims = Vec::new();
    for (name, _) in TABLE_I {
        sims.push(silc_sim::run(
            &silc_sim::paper(name)?,
            Method::Silc,
            RunOptions::default(),
        )?);
    }
    for i in 0..5 {
        let _ = writeln!(
            s,
            "| {} | {:.2} | {:.3} | {:.2} | {:.3} |",
            i + 1,
            TABLE_I[0].1[i],
            sims[0].iterations[i].mean_abs_force_error_n,
            TABLE_I[1].1[i],
            sims[1].iterations[i].mean_abs_force_error_n
        );
    }
    s.push_str(
        "\nBoth fall trial after trial, but the simulated teacher pushes far less than the person in the \
         paper's Sawyer experiment. No model of robot or teacher can close that gap at the paper's λ = 0.08 m/N: \
         eq. (21) moves the profile at s by λ·ef(s) in every trial, so removing a detour d(s) takes forces \
         that sum over the trials to about d(s)/λ (less where the term ev/v helps). Table I's five trials sum \
         to 16.5 N and 16.3 N and are not finished, which needs a mean detour of more than 1.3 m on a 0.4 m \
         path. In the simulated closed loop the robot also follows the learned profile exactly (x = x̂d), and \
         ev/v lets it yield to a push within the trial, so a tenth of a newton suffices to guide it around \
         the obstacle; the teacher's stiffness hardly matters. The real robot was position-controlled and its \
         force was estimated from joint torques; the simulation reproduces the method, not that hardware.\n",
    );
    Ok(s)
}

/// One recorded tick with what the figures draw beside it: the target path
/// and the desired force there.
struct Row {
    t_s: f64,
    s_m: f64,
    x_m: [f64; 2],
    xd_m: [f64; 2],
    f_n: [f64; 2],
    fd_n: [f64; 2],
    reference_m: [f64; 2],
}

/// The rows of each trial of `report`.
fn rows(report: &RunReport) -> Vec<Vec<Row>> {
    report
        .iterations
        .iter()
        .map(|it| {
            it.samples
                .iter()
                .zip(&it.targets_m)
                .map(|(s, xd)| {
                    let mut fd_n = [0.0; 2];
                    for (fd, f) in fd_n.iter_mut().zip(&report.desired_force) {
                        *fd = f.eval(s.s_m);
                    }
                    Row {
                        t_s: s.t_s,
                        s_m: s.s_m,
                        x_m: s.position_m,
                        xd_m: *xd,
                        f_n: s.force_n,
                        fd_n,
                        reference_m: s.reference_m,
                    }
                })
                .collect()
        })
        .collect()
}

fn write_csv(path: &Path, report: &RunReport) -> anyhow::Result<()> {
    let mut out = String::from("iteration,t_s,s_m,x_m,xd_m,f_n,fd_n,reference_m");
    if report.axes > 1 {
        out.push_str(",x2_m,xd2_m,f2_n,fd2_n,reference2_m");
    }
    out.push('\n');
    for (it, rows) in report.iterations.iter().zip(rows(report)) {
        for r in &rows {
            let _ = write!(
                out,
                "{},{},{},{},{},{},{},{}",
                it.iteration,
                r.t_s,
                r.s_m,
                r.x_m[0],
                r.xd_m[0],
                r.f_n[0],
                r.fd_n[0],
                r.reference_m[0]
            );
            if report.axes > 1 {
                let _ = write!(
                    out,
                    ",{},{},{},{},{}",
                    r.x_m[1], r.xd_m[1], r.f_n[1], r.fd_n[1], r.reference_m[1]
                );
            }
            out.push('\n');
        }
    }
    fs::write(path, out).with_context(|| format!("writing {}", path.display()))
}

/// One figure: a column per method; the path of every trial over the
/// target (top) and the force of every trial (bottom), trial 1 light to the
/// last dark.
fn plot_runs(path: &Path, title: &str, reports: &[RunReport]) -> anyhow::Result<()> {
    super::fonts::register();
    let width = 560 * reports.len() as u32;
    let root = SVGBackend::new(path, (width, 760)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 20))?;
    let columns = root.split_evenly((1, reports.len()));
    for (area, report) in columns.iter().zip(reports) {
        let rows = area.split_evenly((2, 1));
        let ticks = self::rows(report);
        let all = || ticks.iter().flatten();
        let (s_min, s_max) = bounds(all().map(|r| r.s_m));
        let (x_min, x_max) = bounds(all().flat_map(|r| [r.x_m[0], r.xd_m[0]]));
        let (f_min, f_max) = bounds(all().flat_map(|r| [r.f_n[0], r.fd_n[0]]));
        let n = report.iterations.len();
        let shade = |i: usize| {
            let w = if n > 1 {
                i as f64 / (n - 1) as f64
            } else {
                1.0
            };
            RGBColor(
                (200.0 * (1.0 - w)) as u8,
                (200.0 * (1.0 - w)) as u8,
                (120.0 + 135.0 * w) as u8,
            )
        };

        let mut chart = ChartBuilder::on(&rows[0])
            .caption(
                format!("{}: path per trial", report.method),
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(s_min..s_max, x_min..x_max)?;
        chart
            .configure_mesh()
            .x_desc("s (m)")
            .y_desc("x (m)")
            .draw()?;
        if let Some(last) = ticks.last() {
            chart
                .draw_series(DashedLineSeries::new(
                    last.iter().map(|r| (r.s_m, r.xd_m[0])),
                    6,
                    4,
                    RED.stroke_width(2),
                ))?
                .label("target xd")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        }
        for (i, it) in report.iterations.iter().enumerate() {
            let style = shade(i).stroke_width(if i + 1 == n { 3 } else { 1 });
            let series = chart.draw_series(LineSeries::new(
                ticks[i].iter().map(|r| (r.s_m, r.x_m[0])),
                style,
            ))?;
            if i == 0 || i + 1 == n {
                series
                    .label(format!("trial {}", it.iteration))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;

        let mut chart = ChartBuilder::on(&rows[1])
            .caption(
                format!("{}: force per trial", report.method),
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(s_min..s_max, f_min..f_max)?;
        chart
            .configure_mesh()
            .x_desc("s (m)")
            .y_desc("f (N)")
            .draw()?;
        if let Some(last) = ticks.last() {
            chart.draw_series(DashedLineSeries::new(
                last.iter().map(|r| (r.s_m, r.fd_n[0])),
                6,
                4,
                RED.stroke_width(2),
            ))?;
        }
        for (i, trial) in ticks.iter().enumerate() {
            let style = shade(i).stroke_width(if i + 1 == n { 3 } else { 1 });
            chart.draw_series(LineSeries::new(
                trial.iter().map(|r| (r.s_m, r.f_n[0])),
                style,
            ))?;
        }
    }
    root.present()?;
    Ok(())
}

/// The range of the values with a 5 % margin (never empty).
fn bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !lo.is_finite() || !hi.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-3);
    (lo - pad, hi + pad)
}
