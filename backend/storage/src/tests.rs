//! Storage's tests: a fresh database file per test.

use silc_learner::{
    Grid, Impedance, PathSpec, Profile, SafetyConfig, TeachingSession, TrialKind, TrialSample,
    TrialState,
};

use crate::{Address, Engine, NewSession, Session, Storage, StorageError, SweepDone, TrialEnd};

pub(crate) async fn fresh() -> (Storage, tempdir::Dir) {
    let dir = tempdir::Dir::new();
    (Storage::connect(&address(&dir)).await.unwrap(), dir)
}

/// The test's database: a file in `dir`, or, with `SILC_TEST_POSTGRES`
/// naming a server (the test command starts a throwaway one), a database of
/// its own there, named after `dir`.
pub(crate) fn address(dir: &tempdir::Dir) -> Address {
    match std::env::var("SILC_TEST_POSTGRES") {
        Ok(server) if !server.is_empty() => Address::Postgres(format!(
            "{}/{}",
            server.trim_end_matches('/'),
            dir.path
                .file_name()
                .unwrap()
                .to_string_lossy()
                .replace('-', "_")
        )),
        _ => Address::Sqlite(dir.path.join("silc.db")),
    }
}

/// The database opened again after its server died: a station's file marks
/// what ran as interrupted at once; on a fleet's database the next server
/// to take the robot's lease does (its last holder's has expired).
pub(crate) async fn reopened(address: &Address) -> Storage {
    let db = Storage::connect(address).await.unwrap();
    if db.engine() == Engine::Postgres {
        let lease = db
            .take_lease(
                1,
                "the next server",
                std::time::Duration::from_secs(5),
                false,
            )
            .await
            .unwrap();
        assert!(
            matches!(
                lease,
                crate::Lease::Held {
                    taken_over: Some(_)
                }
            ),
            "{lease:?}"
        );
        // And a sweep whose server died: its heartbeat lapses.
        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
        db.interrupt_lapsed_sweeps().await.unwrap();
    }
    db
}

#[tokio::test]
async fn the_engine_is_the_one_the_address_names() {
    let (db, _dir) = fresh().await;
    let want = if std::env::var("SILC_TEST_POSTGRES").is_ok_and(|s| !s.is_empty()) {
        Engine::Postgres
    } else {
        Engine::Sqlite
    };
    assert_eq!(db.engine(), want);
    for (text, engine) in [
        ("silc.db", Engine::Sqlite),
        ("sqlite:/tmp/x.db", Engine::Sqlite),
        ("postgres://u:secret@db:5432/silc", Engine::Postgres),
        ("postgresql://db/silc", Engine::Postgres),
    ] {
        assert_eq!(Address::parse(text).unwrap().engine(), engine, "{text}");
    }
    assert_eq!(
        Address::parse("postgres://u:secret@db:5432/silc")
            .unwrap()
            .redacted(),
        "postgres://u@db:5432/silc"
    );
    for bad in ["", "mysql://db/silc"] {
        assert!(Address::parse(bad).is_err(), "{bad}");
    }
}

/// A temporary directory removed when dropped.
pub(crate) mod tempdir {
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

/// A teaching session's model along a straight line.
pub(crate) fn model() -> TeachingSession {
    TeachingSession::new(
        PathSpec::line(&[0.0, 0.0], &[0.4, 0.0]),
        Impedance {
            mass_kg: 1.0,
            damping_n_s_m: 6.0,
            stiffness_n_m: 9.0,
        },
        0.08,
    )
}

/// A robot and a session on it, with no obstacles.
pub(crate) async fn one_session(db: &Storage) -> Session {
    let robot = db.insert_robot("sim", "sim", None, None).await.unwrap();
    db.insert_session(
        &NewSession {
            name: "x",
            robot_id: robot.id,
            config: &model(),
            world: None,
            safety: &SafetyConfig::simulation(),
            accept_threshold_n: 0.1,
        },
        &[],
    )
    .await
    .unwrap()
}

/// A trial's end with its figures (0.5 N mean) and `profile`.
pub(crate) fn ended(status: TrialState, profile: &[Profile]) -> TrialEnd<'_> {
    TrialEnd {
        status,
        abort_reason: None,
        speed_m_s: Some(0.1),
        mean_abs_force_error_n: Some(0.5),
        rms_force_error_n: Some(0.6),
        max_abs_force_error_n: Some(1.0),
        measured_mean_abs_force_error_n: Some(0.55),
        true_mean_abs_force_error_n: None,
        rms_path_error_m: None,
        deadline_misses: 0,
        live_dropped: 0,
        profile: Some(profile),
    }
}

pub(crate) fn sample(i: usize) -> TrialSample {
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
    let robot = db.insert_robot("sim", "sim", None, None).await.unwrap();
    let s = db
        .insert_session(
            &NewSession {
                name: "demo",
                robot_id: robot.id,
                config: &model(),
                world: None,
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
    let end = ended(TrialState::Completed, &profile);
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
        crate::on!(db, pool => sqlx::query("UPDATE accepted_paths SET name = 'x' WHERE id = $1")
            .bind(a1.id)
            .execute(pool)
            .await
            .is_err())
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
    assert_eq!(
        kinds,
        [
            "created",
            "trial_started",
            "trial_ended",
            "accept",
            "accept",
            "reset"
        ]
    );
}

#[tokio::test]
async fn every_kind_of_trial_is_kept_and_read_back_as_itself() {
    let (db, _dir) = fresh().await;
    let s = one_session(&db).await;
    for kind in TrialKind::ALL {
        let t = db.begin_trial(s.id, *kind).await.unwrap();
        let t = db
            .finish_trial(
                t.id,
                &TrialEnd {
                    profile: None,
                    ..ended(TrialState::Completed, &[])
                },
            )
            .await
            .unwrap();
        assert_eq!(t.kind, *kind);
        assert_eq!(db.trial(s.id, t.number).await.unwrap().kind, *kind);
    }
    // Only a learning trial counts as learned.
    assert_eq!(db.trials_learned(s.id).await.unwrap(), 1);
}

#[tokio::test]
async fn running_trials_are_interrupted_on_reopen_with_their_samples() {
    let dir = tempdir::Dir::new();
    let file = address(&dir);
    {
        let db = Storage::connect(&file).await.unwrap();
        let s = one_session(&db).await;
        let t = db.begin_trial(s.id, TrialKind::Learning).await.unwrap();
        let batch: Vec<_> = (0..250).map(sample).collect();
        db.append_samples(t.id, 0, &batch).await.unwrap();
        // The process dies here: no finish_trial.
    }
    let db = reopened(&file).await;
    let t = db.trial(1, 1).await.unwrap();
    assert_eq!((t.status.as_str(), t.samples), ("interrupted", 250));
    assert_eq!(db.samples(t.id).await.unwrap().len(), 250);
}

#[tokio::test]
async fn sweeps_keep_their_report_and_are_interrupted_on_reopen() {
    let dir = tempdir::Dir::new();
    let file = address(&dir);
    {
        let db = Storage::connect(&file).await.unwrap();
        let s = one_session(&db).await;
        let beat = std::time::Duration::ZERO;
        let a = db
            .insert_sweep(s.id, r#"{"variants": 10}"#, "here", beat)
            .await
            .unwrap();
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
        let failed = db.insert_sweep(s.id, "{}", "here", beat).await.unwrap();
        let f = db.fail_sweep(failed.id, "no adapter").await.unwrap();
        assert_eq!(f.error.as_deref(), Some("no adapter"));
        db.insert_sweep(s.id, "{}", "here", beat).await.unwrap();
        assert!(
            db.insert_sweep(99, "{}", "here", beat).await.is_err(),
            "no such session"
        );
        // The process dies with the third running.
    }
    let db = reopened(&file).await;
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
                    db.update_session(&s, r#"{"changed": ["accept_threshold_n"]}"#, None)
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

#[tokio::test]
async fn the_trials_learned_count_from_the_last_change() {
    let (db, _dir) = fresh().await;
    let s = one_session(&db).await;
    let profile = vec![Profile::constant(Grid::new(0.4, 0.1).unwrap(), 0.02)];
    let end = |status| ended(status, &profile);
    let trial = |status| {
        let db = &db;
        let end = end(status);
        async move {
            let t = db.begin_trial(s.id, TrialKind::Learning).await.unwrap();
            // Timestamps are to the millisecond.
            tokio::time::sleep(std::time::Duration::from_millis(3)).await;
            db.finish_trial(t.id, &end).await.unwrap()
        }
    };
    assert_eq!(db.trials_learned(s.id).await.unwrap(), 0);
    trial(TrialState::Completed).await;
    trial(TrialState::Aborted).await;
    let last = trial(TrialState::Completed).await;
    assert_eq!(db.trials_learned(s.id).await.unwrap(), 2);
    db.discard_trial(s.id, last.number).await.unwrap();
    assert_eq!(db.trials_learned(s.id).await.unwrap(), 1);
    // A change of parameters starts the count again.
    tokio::time::sleep(std::time::Duration::from_millis(3)).await;
    db.update_session(&s, r#"{"changed": ["learning_rate_m_n"]}"#, None)
        .await
        .unwrap();
    assert_eq!(db.trials_learned(s.id).await.unwrap(), 0);
    tokio::time::sleep(std::time::Duration::from_millis(3)).await;
    trial(TrialState::Completed).await;
    assert_eq!(db.trials_learned(s.id).await.unwrap(), 1);
    db.reset_session(s.id).await.unwrap();
    assert_eq!(db.trials_learned(s.id).await.unwrap(), 0);
}

/// What a database ends a call with "for now" (a timeout, another writer
/// holding the lock) counts as unavailable, so that the server answers
/// 503 and a trial's writer waits instead of dropping what it holds.
#[tokio::test]
async fn a_call_the_database_ends_for_now_is_unavailable() {
    use sqlx::Connection;
    let (db, dir) = fresh().await;
    let unavailable = |e: sqlx::Error| StorageError::from(e).is_unavailable();
    match &db.pool {
        crate::Pool::Postgres(pool) => {
            // A transaction left idle past its timeout (a server frozen
            // mid-transaction); a statement past its timeout.
            let mut tx = pool.begin().await.unwrap();
            sqlx::query("SET LOCAL idle_in_transaction_session_timeout = '100ms'")
                .execute(&mut *tx)
                .await
                .unwrap();
            tokio::time::sleep(std::time::Duration::from_millis(400)).await;
            let ended = sqlx::query("SELECT 1").execute(&mut *tx).await.unwrap_err();
            assert!(unavailable(ended), "idle in transaction");
            let mut tx = pool.begin().await.unwrap();
            sqlx::query("SET LOCAL statement_timeout = '50ms'")
                .execute(&mut *tx)
                .await
                .unwrap();
            let ended = sqlx::query("SELECT pg_sleep(2)")
                .execute(&mut *tx)
                .await
                .unwrap_err();
            assert!(unavailable(ended), "statement timeout");
        }
        crate::Pool::Sqlite(_) => {
            // Another connection holds the write lock past the busy timeout.
            let options = sqlx::sqlite::SqliteConnectOptions::new()
                .filename(dir.path.join("silc.db"))
                .busy_timeout(std::time::Duration::ZERO);
            let mut holder = sqlx::SqliteConnection::connect_with(&options)
                .await
                .unwrap();
            let mut other = sqlx::SqliteConnection::connect_with(&options)
                .await
                .unwrap();
            sqlx::query("BEGIN IMMEDIATE")
                .execute(&mut holder)
                .await
                .unwrap();
            let busy = sqlx::query("BEGIN IMMEDIATE")
                .execute(&mut other)
                .await
                .unwrap_err();
            assert!(unavailable(busy), "busy");
            sqlx::query("ROLLBACK").execute(&mut holder).await.unwrap();
        }
    }
    // What a retry cannot cure is not.
    let s = one_session(&db).await;
    let never = crate::on!(db, pool => sqlx::query("INSERT INTO sessions (id) VALUES ($1)")
        .bind(s.id)
        .execute(pool)
        .await
        .unwrap_err());
    let said = never.to_string();
    assert!(!unavailable(never), "{said}");
}

#[tokio::test]
async fn a_sessions_tunings_run_one_at_a_time_and_are_applied_once() {
    let (db, _dir) = fresh().await;
    let s = one_session(&db).await;
    assert!(db.latest_tuning(s.id).await.unwrap().is_none());
    let id = db.begin_tuning(s.id, 1, "a").await.unwrap();
    match db.begin_tuning(s.id, 2, "b").await {
        Err(StorageError::Conflict { code, .. }) => assert_eq!(code, "tuning_running"),
        other => panic!("{other:?}"),
    }
    assert!(
        !db.mark_tuning_applied(id, "ada").await.unwrap(),
        "not ready"
    );
    db.finish_tuning(id, "ready", Some("{}"), None, None)
        .await
        .unwrap();
    // Ended once: a late second end changes nothing.
    db.finish_tuning(id, "failed", None, Some("late"), None)
        .await
        .unwrap();
    let t = db.latest_tuning(s.id).await.unwrap().unwrap();
    assert_eq!(
        (t.trial, t.status.as_str(), t.report.as_deref()),
        (1, "ready", Some("{}"))
    );
    assert!(db.mark_tuning_applied(id, "ada").await.unwrap());
    assert!(
        !db.mark_tuning_applied(id, "bob").await.unwrap(),
        "applied once"
    );
    let t = db.latest_tuning(s.id).await.unwrap().unwrap();
    assert_eq!(t.applied_by.as_deref(), Some("ada"));
    // The next one may start; the latest is the newest.
    let next = db.begin_tuning(s.id, 2, "a").await.unwrap();
    db.finish_tuning(next, "refused", None, Some("too little excitation"), None)
        .await
        .unwrap();
    let t = db.latest_tuning(s.id).await.unwrap().unwrap();
    assert_eq!((t.trial, t.status.as_str()), (2, "refused"));
    // Applied as it ends (auto): ready and applied in one write, and the
    // latest ready one.
    let auto = db.begin_tuning(s.id, 3, "a").await.unwrap();
    db.finish_tuning(auto, "ready", Some("{}"), None, Some("the tuner"))
        .await
        .unwrap();
    let t = db.latest_ready_tuning(s.id).await.unwrap().unwrap();
    assert_eq!(
        (t.id, t.applied_by.as_deref(), t.applied_at.is_some()),
        (auto, Some("the tuner"), true)
    );
    // Deleting the session takes its tunings.
    db.delete_session(s.id).await.unwrap();
    assert!(db.latest_tuning(s.id).await.unwrap().is_none());
}
