//! Storage's tests: a fresh database file per test.

use silc_learner::{Grid, Profile, SafetyConfig, TrialKind, TrialSample, TrialState};

use crate::{NewSession, Session, Storage, StorageError, SweepDone, TrialEnd};

async fn fresh() -> (Storage, tempdir::Dir) {
    let dir = tempdir::Dir::new();
    (Storage::open(&dir.path.join("silc.db")).await.unwrap(), dir)
}

/// A temporary directory removed when dropped.
mod tempdir {
    pub struct Dir {
        pub path: std::path::PathBuf,
    }
    impl Dir {
        pub fn new() -> Self {
            use std::sync::atomic::{AtomicU32, Ordering};
            static N: AtomicU32 = AtomicU32::new(0);
            let path = std::env::temp_dir().join(format!(
                "silc-storage-{}-{}",
                std::process::id(),
                N.fetch_add(1, Ordering::SeqCst)
            ));
            std::fs::create_dir_all(&path).unwrap();
            Self { path }
        }
    }
    impl Drop for Dir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

/// A robot and a session on it, with no obstacles.
async fn one_session(db: &Storage) -> Session {
    let robot = db.insert_robot("sim", "sim", None).await.unwrap();
    db.insert_session(
        &NewSession {
            name: "x",
            robot_id: robot.id,
            config: &serde_json::json!({}),
            safety: &SafetyConfig::simulation(),
            accept_threshold_n: 0.1,
        },
        &[],
    )
    .await
    .unwrap()
}

fn sample(i: usize) -> TrialSample {
    TrialSample {
        t_s: i as f64 * 1e-3,
        s_m: i as f64 * 1e-4,
        force_n: [i as f64, 0.0],
        ..TrialSample::default()
    }
}

#[tokio::test]
async fn a_session_keeps_its_trials_samples_profiles_and_paths() {
    let (db, _dir) = fresh().await;
    let robot = db.insert_robot("sim", "sim", None).await.unwrap();
    let s = db
        .insert_session(
            &NewSession {
                name: "demo",
                robot_id: robot.id,
                config: &serde_json::json!({}),
                safety: &SafetyConfig::simulation(),
                accept_threshold_n: 0.1,
            },
            &[serde_json::json!({"o": 1})],
        )
        .await
        .unwrap();
    assert_eq!(db.obstacles(s.id).await.unwrap().len(), 1);
    let t = db.begin_trial(s.id, TrialKind::Learning).await.unwrap();
    assert_eq!((t.number, t.status.as_str()), (1, "running"));
    let profile = vec![Profile::constant(Grid::new(0.4, 0.1).unwrap(), 0.02)];
    let all: Vec<_> = (0..1000).map(sample).collect();
    db.append_samples(t.id, 0, &all[..600]).await.unwrap();
    db.append_samples(t.id, 600, &all[600..]).await.unwrap();
    let end = TrialEnd {
        status: TrialState::Completed,
        abort_reason: None,
        speed_m_s: 0.1,
        mean_abs_force_error_n: 0.5,
        rms_force_error_n: 0.6,
        max_abs_force_error_n: 1.0,
        rms_path_error_m: None,
        deadline_misses: 0,
        live_dropped: 0,
        profile: Some(&profile),
    };
    let t = db.finish_trial(t.id, &end).await.unwrap();
    assert_eq!((t.status.as_str(), t.samples), ("completed", 1000));
    assert_eq!(db.samples(t.id).await.unwrap(), all);
    assert_eq!(db.profile(s.id, 1).await.unwrap(), profile);
    assert_eq!(db.current_profile(s.id).await.unwrap().unwrap().0, 1);
    let a1 = db
        .accept(
            s.id,
            Some(1),
            &serde_json::json!({"p": 1}),
            Some("first"),
            None,
        )
        .await
        .unwrap();
    let a2 = db
        .accept(
            s.id,
            Some(1),
            &serde_json::json!({"p": 2}),
            None,
            Some("better"),
        )
        .await
        .unwrap();
    assert_eq!(
        (a1.name.as_deref(), a2.comment.as_deref()),
        (Some("first"), Some("better"))
    );
    assert_eq!((a1.version, a2.version), (1, 2));
    // Immutable.
    assert!(
        sqlx::query("UPDATE accepted_paths SET path = 'x' WHERE id = ?")
            .bind(a1.id)
            .execute(&db.pool)
            .await
            .is_err()
    );
    // A reset starts a new epoch: the old profile is history.
    db.reset_session(s.id).await.unwrap();
    assert!(db.current_profile(s.id).await.unwrap().is_none());
    let kinds: Vec<_> = db
        .events(s.id)
        .await
        .unwrap()
        .into_iter()
        .map(|e| e.kind)
        .collect();
    assert_eq!(kinds, ["created", "accept", "accept", "reset"]);
}

#[tokio::test]
async fn running_trials_are_interrupted_on_reopen_with_their_samples() {
    let dir = tempdir::Dir::new();
    let file = dir.path.join("silc.db");
    {
        let db = Storage::open(&file).await.unwrap();
        let s = one_session(&db).await;
        let t = db.begin_trial(s.id, TrialKind::Learning).await.unwrap();
        let batch: Vec<_> = (0..250).map(sample).collect();
        db.append_samples(t.id, 0, &batch).await.unwrap();
        // The process dies here: no finish_trial.
    }
    let db = Storage::open(&file).await.unwrap();
    let t = db.trial(1, 1).await.unwrap();
    assert_eq!((t.status.as_str(), t.samples), ("interrupted", 250));
    assert_eq!(db.samples(t.id).await.unwrap().len(), 250);
}

#[tokio::test]
async fn sweeps_keep_their_report_and_are_interrupted_on_reopen() {
    let dir = tempdir::Dir::new();
    let file = dir.path.join("silc.db");
    {
        let db = Storage::open(&file).await.unwrap();
        let s = one_session(&db).await;
        let a = db.insert_sweep(s.id, r#"{"variants": 10}"#).await.unwrap();
        assert_eq!(a.status, "running");
        let done = db
            .finish_sweep(
                a.id,
                &SweepDone {
                    backend: "cpu",
                    device: "2 threads",
                    report: "{}",
                    variants_csv: "variant\n0\n",
                    seconds: 1.5,
                },
            )
            .await
            .unwrap();
        assert_eq!(
            (done.status.as_str(), done.seconds),
            ("completed", Some(1.5))
        );
        assert_eq!(
            db.sweep_csv(s.id, a.id).await.unwrap().as_deref(),
            Some("variant\n0\n")
        );
        let failed = db.insert_sweep(s.id, "{}").await.unwrap();
        let f = db.fail_sweep(failed.id, "no adapter").await.unwrap();
        assert_eq!(f.error.as_deref(), Some("no adapter"));
        db.insert_sweep(s.id, "{}").await.unwrap();
        assert!(db.insert_sweep(99, "{}").await.is_err(), "no such session");
        // The process dies with the third running.
    }
    let db = Storage::open(&file).await.unwrap();
    let all = db.sweeps(1).await.unwrap();
    let statuses: Vec<_> = all.iter().map(|s| s.status.as_str()).collect();
    assert_eq!(statuses, ["completed", "failed", "interrupted"]);
    assert!(matches!(
        db.sweep(1, 42).await,
        Err(StorageError::NotFound { .. })
    ));
}

#[tokio::test]
async fn concurrent_writers_wait_for_each_other_instead_of_failing() {
    // A transaction that reads before it writes (a change recording what it
    // replaced, an obstacle moved, a trial discarded) beside samples being
    // stored: each waits for the write lock, none answers "database is
    // locked".
    let (db, _dir) = fresh().await;
    let s = one_session(&db).await;
    let o = db
        .insert_obstacle(s.id, &serde_json::json!({"pass": "above"}))
        .await
        .unwrap();
    let t = db.begin_trial(s.id, TrialKind::Learning).await.unwrap();
    let mut tasks = Vec::new();
    for k in 0..40 {
        let (db, mut s) = (db.clone(), s.clone());
        tasks.push(tokio::spawn(async move {
            match k % 3 {
                0 => {
                    s.accept_threshold_n = 0.01 + f64::from(k) * 1e-3;
                    db.update_session(&s, r#"{"changed": ["accept_threshold_n"]}"#)
                        .await
                        .map(|_| ())
                }
                1 => db
                    .update_obstacle(s.id, o.id, &serde_json::json!({"pass": "below", "k": k}))
                    .await
                    .map(|_| ()),
                _ => {
                    let batch: Vec<TrialSample> = (0..200).map(sample).collect();
                    db.append_samples(t.id, i64::from(k) * 1000, &batch).await
                }
            }
        }));
    }
    for task in tasks {
        task.await
            .unwrap()
            .expect("a writer failed instead of waiting");
    }
}
