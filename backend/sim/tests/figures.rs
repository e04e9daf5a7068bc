//! Every preset under every method gives the figures it gave when they
//! were stored (`tests/figures/figures.json`), to 1e-12: the trial loop may
//! be made faster, not different. Each trial's speed, force errors (as the
//! learner took them, as measured, as they were), path error and status.
//!
//! After a change that is meant to change them, store them again (and say
//! why in the commit):
//!
//!     SILC_STORE_FIGURES=1 cargo test -p silc-sim --test figures

use std::collections::BTreeMap;

use serde_json::{Value, json};
use silc_sim::{BUILT_IN, Method, RunOptions, built_in, run};

const STORED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/figures/figures.json");

/// How far a figure may move (relative, and absolute below 1).
const TOLERANCE: f64 = 1e-12;

/// The figures of one preset under one method: per trial, or the refusal.
fn figures(preset: &str, method: Method) -> Value {
    let scenario = built_in(preset).unwrap();
    match run(&scenario, method, RunOptions::default()) {
        Err(e) => json!({"refused": e.to_string()}),
        Ok(report) => Value::Array(
            report
                .iterations
                .iter()
                .map(|i| {
                    json!({
                        "speed_m_s": i.speed_m_s,
                        "mean_abs_force_error_n": i.mean_abs_force_error_n,
                        "rms_force_error_n": i.rms_force_error_n,
                        "max_abs_force_error_n": i.max_abs_force_error_n,
                        "measured_mean_abs_force_error_n": i.measured_mean_abs_force_error_n,
                        "true_mean_abs_force_error_n": i.true_mean_abs_force_error_n,
                        "rms_path_error_m": i.rms_path_error_m,
                        "duration_s": i.duration_s,
                        "status": i.status,
                    })
                })
                .collect(),
        ),
    }
}

/// Where `now` differs from `was` beyond [`TOLERANCE`], by path.
fn differences(was: &Value, now: &Value, at: &str, out: &mut Vec<String>) {
    match (was, now) {
        (Value::Number(a), Value::Number(b)) => {
            let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
            if (a - b).abs() > TOLERANCE * a.abs().max(1.0) {
                out.push(format!("{at}: {a:e} → {b:e}"));
            }
        }
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => {
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                differences(x, y, &format!("{at}[{i}]"), out);
            }
        }
        (Value::Object(a), Value::Object(b)) if a.len() == b.len() => {
            for (k, x) in a {
                match b.get(k) {
                    Some(y) => differences(x, y, &format!("{at}.{k}"), out),
                    None => out.push(format!("{at}.{k}: gone")),
                }
            }
        }
        (a, b) if a == b => {}
        (a, b) => out.push(format!("{at}: {a} → {b}")),
    }
}

#[test]
fn every_preset_under_every_method_gives_its_stored_figures() {
    let now: BTreeMap<String, Value> = BUILT_IN
        .iter()
        .flat_map(|p| Method::ALL.iter().map(move |m| (*p, *m)))
        .map(|(p, m)| (format!("{p} {}", m.name()), figures(p, m)))
        .collect();
    let now = serde_json::to_value(&now).unwrap();
    if std::env::var_os("SILC_STORE_FIGURES").is_some() {
        std::fs::write(STORED, serde_json::to_string_pretty(&now).unwrap() + "\n").unwrap();
        eprintln!("figures stored in {STORED}");
        return;
    }
    let was: Value = serde_json::from_str(
        &std::fs::read_to_string(STORED)
            .unwrap_or_else(|e| panic!("{STORED}: {e} (store them: SILC_STORE_FIGURES=1)")),
    )
    .unwrap();
    assert_eq!(
        was.as_object().unwrap().keys().collect::<Vec<_>>(),
        now.as_object().unwrap().keys().collect::<Vec<_>>(),
        "the presets and methods are the stored ones"
    );
    let mut out = Vec::new();
    differences(&was, &now, "", &mut out);
    assert!(
        out.is_empty(),
        "{} figures differ from the stored ones:\n{}",
        out.len(),
        out.join("\n")
    );
}
