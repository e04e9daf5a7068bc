//! The tuner's unit tests: when a tuning is due, and a recommendation applied.

use super::*;

fn row(trial: i64, status: &str) -> silc_storage::TuningRow {
    silc_storage::TuningRow {
        id: 1,
        session_id: 1,
        trial,
        status: status.into(),
        holder: "a".into(),
        report: None,
        reason: None,
        created_at: String::new(),
        finished_at: None,
        applied_at: None,
        applied_by: None,
    }
}

#[test]
fn a_tuning_is_due_after_the_first_trial_again_while_it_could_not_tell_and_in_auto_every_few() {
    assert!(!due(Tuning::Off, None, 1, false));
    assert!(due(Tuning::Advise, None, 1, false));
    assert!(due(Tuning::Auto, None, 4, false));
    assert!(!due(Tuning::Auto, Some(&row(1, "running")), 2, false));
    assert!(due(Tuning::Advise, Some(&row(1, "refused")), 2, false));
    assert!(!due(Tuning::Advise, Some(&row(1, "ready")), 9, false));
    assert!(!due(
        Tuning::Auto,
        Some(&row(1, "ready")),
        1 + RECHECK_EVERY - 1,
        false
    ));
    assert!(due(
        Tuning::Auto,
        Some(&row(1, "ready")),
        1 + RECHECK_EVERY,
        false
    ));
    assert!(!due(Tuning::Auto, Some(&row(4, "unchanged")), 5, false));
    assert!(due(
        Tuning::Auto,
        Some(&row(4, "unchanged")),
        4 + RECHECK_EVERY,
        false
    ));
    // Advised, then set to auto: what nobody applied is tuned again from
    // the next trial (and applied); one applied, or without changes, not.
    let advised = |applied: bool, changes: &str| silc_storage::TuningRow {
        report: Some(format!(r#"{{"changes": {changes}}}"#)),
        applied_at: applied.then(String::new),
        ..row(2, "ready")
    };
    let change = r#"[{"field": "learning_rate_m_n", "from": 0.2, "to": 0.1}]"#;
    assert!(due(Tuning::Auto, Some(&advised(false, change)), 3, false));
    assert!(!due(Tuning::Auto, Some(&advised(true, change)), 3, false));
    assert!(!due(Tuning::Auto, Some(&advised(false, "[]")), 3, false));
    assert!(!due(
        Tuning::Advise,
        Some(&advised(false, change)),
        3,
        false
    ));
    // An identification trial is run to be tuned from.
    assert!(due(Tuning::Advise, Some(&row(1, "ready")), 9, true));
    assert!(due(Tuning::Auto, Some(&row(4, "unchanged")), 5, true));
    assert!(!due(Tuning::Auto, Some(&row(4, "running")), 5, true));
    assert!(!due(Tuning::Off, None, 1, true));
}

#[test]
fn a_candidates_overrides_merged_into_a_session_are_the_candidate_applied() {
    let config = silc_sim::built_in("teach-realistic").unwrap();
    let candidate = silc_lab::tune::Candidate {
        learning_rate_m_n: 0.05,
        damping_n_s_m: 120.0,
        learning_lead_s: None,
        in_trial_feedback: Some(0.5),
        force_deadband_n: None,
        gain_decay_after_trials: Some(5.0),
        force_tare_s: Some(0.2),
    };
    let mut doc = serde_json::to_value(&config).unwrap();
    crate::json::merge(&mut doc, &candidate.overrides());
    let merged: silc_sim::ScenarioConfig = serde_json::from_value(doc).unwrap();
    assert_eq!(merged, candidate.apply(&config));
}
