//! Storage's tests of a fleet's parts: leases, the copy between
//! databases, the library and the audit (on either engine, as `tests`).

use silc_learner::{Grid, Profile, SafetyConfig, TrialKind, TrialState};

use crate::tests::{ended, fresh, model, one_session, sample};
use crate::{NewSession, Search};

#[tokio::test]
async fn a_lease_is_one_holders_until_it_expires() {
    let (db, _dir) = fresh().await;
    let s = one_session(&db).await;
    let ttl = std::time::Duration::from_millis(300);
    let t = db.begin_trial(s.id, TrialKind::Learning).await.unwrap();
    assert_eq!(
        db.take_lease(s.robot_id, "a", ttl, false).await.unwrap(),
        crate::Lease::Held {
            taken_over: Some(1)
        },
        "taken from nobody: the trial left running is interrupted"
    );
    assert_eq!(
        db.trial(s.id, t.number).await.unwrap().status,
        TrialState::Interrupted
    );
    let t = db.begin_trial(s.id, TrialKind::Learning).await.unwrap();
    match db.take_lease(s.robot_id, "b", ttl, false).await.unwrap() {
        crate::Lease::Elsewhere { holder, .. } => assert_eq!(holder, "a"),
        other => panic!("{other:?}"),
    }
    assert_eq!(db.lease_holder(s.robot_id).await.unwrap().unwrap().0, "a");
    // Renewed by its holder, late or not, nothing is interrupted.
    tokio::time::sleep(std::time::Duration::from_millis(400)).await;
    assert_eq!(
        db.take_lease(s.robot_id, "a", ttl, false).await.unwrap(),
        crate::Lease::Held { taken_over: None }
    );
    assert_eq!(
        db.trial(s.id, t.number).await.unwrap().status,
        TrialState::Running
    );
    // Expired: another takes it over, and the trial is interrupted.
    tokio::time::sleep(std::time::Duration::from_millis(400)).await;
    assert!(db.lease_holder(s.robot_id).await.unwrap().is_none());
    assert_eq!(
        db.take_lease(s.robot_id, "b", ttl, false).await.unwrap(),
        crate::Lease::Held {
            taken_over: Some(1)
        }
    );
    assert_eq!(
        db.trial(s.id, t.number).await.unwrap().status,
        TrialState::Interrupted
    );
    db.release_lease(s.robot_id, "b").await.unwrap();
    assert!(db.lease_holder(s.robot_id).await.unwrap().is_none());
}

#[tokio::test]
async fn a_sweep_whose_heartbeat_lapses_is_interrupted_by_any_server() {
    let (db, _dir) = fresh().await;
    let s = one_session(&db).await;
    let ttl = std::time::Duration::from_millis(300);
    let a = db.insert_sweep(s.id, "{}", "server-a", ttl).await.unwrap();
    let b = db.insert_sweep(s.id, "{}", "server-b", ttl).await.unwrap();
    assert_eq!(db.interrupt_lapsed_sweeps().await.unwrap(), 0, "both beat");
    // b's server lives and renews its heartbeat (only its holder can);
    // a's died.
    for _ in 0..4 {
        tokio::time::sleep(std::time::Duration::from_millis(150)).await;
        assert!(db.renew_sweep(b.id, "server-b", ttl).await.unwrap());
        assert!(!db.renew_sweep(b.id, "server-a", ttl).await.unwrap());
    }
    assert_eq!(db.interrupt_lapsed_sweeps().await.unwrap(), 1);
    let gone = db.sweep(s.id, a.id).await.unwrap();
    assert_eq!(gone.status, "interrupted");
    assert!(gone.error.unwrap().contains("heartbeat"));
    assert!(gone.finished_at.is_some());
    assert_eq!(db.sweep(s.id, b.id).await.unwrap().status, "running");
    assert!(!db.renew_sweep(a.id, "server-a", ttl).await.unwrap());
    // A server that stalled past its heartbeat and finished after all
    // keeps its result; an ended sweep is not ended again.
    let done = crate::SweepDone {
        backend: "cpu",
        device: "2 threads",
        report: "{}",
        variants_csv: "variant\n",
        seconds: 1.0,
    };
    let late = db.finish_sweep(a.id, &done).await.unwrap();
    assert_eq!((late.status.as_str(), late.error), ("completed", None));
    assert!(db.fail_sweep(a.id, "late").await.is_err());
    assert_eq!(db.interrupt_lapsed_sweeps().await.unwrap(), 0);
    // b's server stops too.
    tokio::time::sleep(std::time::Duration::from_millis(400)).await;
    assert_eq!(db.interrupt_lapsed_sweeps().await.unwrap(), 1);
    assert_eq!(db.sweep(s.id, b.id).await.unwrap().status, "interrupted");
}

#[tokio::test]
async fn a_copy_takes_every_session_once() {
    let (src, _a) = fresh().await;
    let (dst, _b) = fresh().await;
    let s = one_session(&src).await;
    src.insert_obstacle(s.id, &serde_json::json!({"o": 1}))
        .await
        .unwrap();
    let t = src.begin_trial(s.id, TrialKind::Learning).await.unwrap();
    let all: Vec<_> = (0..700).map(sample).collect();
    src.append_samples(t.id, 0, &all[..500]).await.unwrap();
    src.append_samples(t.id, 500, &all[500..]).await.unwrap();
    let profile = vec![Profile::constant(Grid::new(0.4, 0.1).unwrap(), 0.02)];
    src.finish_trial(t.id, &ended(TrialState::Completed, &profile))
        .await
        .unwrap();
    src.accept(
        s.id,
        Some(1),
        &serde_json::json!({"p": 1}),
        Some("first"),
        None,
    )
    .await
    .unwrap();
    let report = src.copy_into(&dst, |_, _| {}).await.unwrap();
    assert_eq!(
        (
            report.sessions,
            report.skipped,
            report.trials,
            report.samples,
            report.robots_created
        ),
        (1, 0, 1, 700, 1)
    );
    // Again: nothing new.
    let again = src.copy_into(&dst, |_, _| {}).await.unwrap();
    assert_eq!((again.sessions, again.skipped), (0, 1));
    let copied = dst.sessions().await.unwrap();
    assert_eq!(copied.len(), 1);
    let c = &copied[0];
    assert_eq!((c.name.as_str(), c.config.learning_rate_m_n), ("x", 0.08));
    assert_eq!(dst.obstacles(c.id).await.unwrap().len(), 1);
    let ct = dst.trial(c.id, 1).await.unwrap();
    assert_eq!((ct.samples, ct.status), (700, TrialState::Completed));
    assert_eq!(dst.samples(ct.id).await.unwrap(), all);
    assert_eq!(dst.profile(c.id, 1).await.unwrap(), profile);
    let paths = dst.accepted_paths(c.id).await.unwrap();
    assert_eq!(paths[0].name.as_deref(), Some("first"));
    assert_eq!(
        dst.events(c.id).await.unwrap().len(),
        src.events(s.id).await.unwrap().len()
    );
    // A session added at the station later is copied on the next run.
    let robot = src.robots().await.unwrap()[0].id;
    src.insert_session(
        &NewSession {
            name: "y",
            robot_id: robot,
            config: &model(),
            world: None,
            safety: &SafetyConfig::simulation(),
            accept_threshold_n: 0.1,
        },
        &[],
    )
    .await
    .unwrap();
    let third = src.copy_into(&dst, |_, _| {}).await.unwrap();
    assert_eq!(
        (third.sessions, third.skipped, third.robots_created),
        (1, 1, 0)
    );
    assert_eq!(dst.sessions().await.unwrap().len(), 2);
}

#[tokio::test]
async fn the_library_and_the_audit_search_across_sessions_robots_and_cells() {
    let (db, _dir) = fresh().await;
    let db = db.with_actor("cell-a (host h, pid 1)");
    let a = db
        .insert_robot("cell-a/sim", "sim", None, None)
        .await
        .unwrap();
    let b = db
        .insert_robot("cell-b/sim", "sim", None, None)
        .await
        .unwrap();
    let mut ids = Vec::new();
    for (robot, name) in [
        (a.id, "weld seam"),
        (b.id, "Glue bead 50%"),
        (b.id, "polish"),
    ] {
        let s = db
            .insert_session(
                &NewSession {
                    name,
                    robot_id: robot,
                    config: &model(),
                    world: None,
                    safety: &SafetyConfig::simulation(),
                    accept_threshold_n: 0.1,
                },
                &[],
            )
            .await
            .unwrap();
        db.accept(
            s.id,
            None,
            &serde_json::json!({"p": 1}),
            Some(&format!("{name} v1")),
            None,
        )
        .await
        .unwrap();
        ids.push(s.id);
    }
    let all = |q: Search<'static>| {
        let db = db.clone();
        let limit = if q.limit == 0 { 100 } else { q.limit };
        async move { db.library(&Search { limit, ..q }).await.unwrap() }
    };
    let names =
        |v: Vec<crate::LibraryEntry>| v.into_iter().map(|e| e.session_name).collect::<Vec<_>>();
    let any = Search::default;
    let cases: [(Search<'static>, &[&str]); 10] = [
        (any(), &["polish", "Glue bead 50%", "weld seam"]),
        (
            Search {
                text: Some("GLUE"),
                ..any()
            },
            &["Glue bead 50%"],
        ),
        // `%` and `_` are characters, not wildcards.
        (
            Search {
                text: Some("50%"),
                ..any()
            },
            &["Glue bead 50%"],
        ),
        (
            Search {
                text: Some("5_%"),
                ..any()
            },
            &[],
        ),
        (
            Search {
                cell: Some("cell-b"),
                ..any()
            },
            &["polish", "Glue bead 50%"],
        ),
        (
            Search {
                robot: Some("cell-a/sim"),
                ..any()
            },
            &["weld seam"],
        ),
        (
            Search {
                session_id: Some(ids[2]),
                ..any()
            },
            &["polish"],
        ),
        (
            Search {
                since: Some("2999-01-01"),
                ..any()
            },
            &[],
        ),
        (
            Search {
                until: Some("2999-01-01"),
                ..any()
            },
            &["polish", "Glue bead 50%", "weld seam"],
        ),
        (Search { limit: 1, ..any() }, &["polish"]),
    ];
    for (q, want) in cases {
        let shown = format!("{q:?}");
        assert_eq!(names(all(q).await), want, "{shown}");
    }
    // The audit: who accepted what, when, for a cell or all of them.
    db.reset_session(ids[0]).await.unwrap();
    let audit = db
        .audit(&Search {
            cell: Some("cell-a"),
            limit: 100,
            ..Search::default()
        })
        .await
        .unwrap();
    let kinds: Vec<_> = audit.iter().map(|e| e.kind.as_str()).collect();
    assert_eq!(kinds, ["reset", "accept", "created"]);
    assert!(
        audit
            .iter()
            .all(|e| e.by_whom.as_deref() == Some("cell-a (host h, pid 1)"))
    );
    let accepts = db
        .audit(&Search {
            kind: Some("accept"),
            limit: 100,
            ..Search::default()
        })
        .await
        .unwrap();
    assert_eq!(accepts.len(), 3);
}

#[tokio::test]
async fn a_trial_taken_over_stores_no_more_samples_and_keeps_its_interruption() {
    // A server frozen past its lease comes back: the trial it ran was
    // interrupted by the server that took the robot over. Its next batch
    // is refused, naming why, and stored nowhere; its end does not
    // overwrite the interruption. A batch written again (its commit's
    // answer lost) is stored once.
    let (db, _dir) = fresh().await;
    let s = one_session(&db).await;
    let t = db.begin_trial(s.id, TrialKind::Learning).await.unwrap();
    let all: Vec<_> = (0..600).map(sample).collect();
    db.append_samples(t.id, 0, &all[..300]).await.unwrap();
    db.append_samples(t.id, 0, &all[..300]).await.unwrap();
    assert_eq!(db.samples(t.id).await.unwrap(), all[..300].to_vec());
    let lease = db
        .take_lease(
            s.robot_id,
            "another server",
            std::time::Duration::from_secs(5),
            true,
        )
        .await
        .unwrap();
    assert_eq!(
        lease,
        crate::Lease::Held {
            taken_over: Some(1)
        }
    );
    let e = db.append_samples(t.id, 300, &all[300..]).await.unwrap_err();
    assert!(
        matches!(
            e,
            crate::StorageError::Conflict {
                code: "trial_not_running",
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("is interrupted"), "{e}");
    let profile = vec![Profile::constant(Grid::new(0.4, 0.1).unwrap(), 0.02)];
    let stored = db
        .finish_trial(t.id, &ended(TrialState::Completed, &profile))
        .await
        .unwrap();
    assert_eq!(
        (stored.status.as_str(), stored.samples),
        ("interrupted", 300)
    );
    assert_eq!(db.samples(t.id).await.unwrap(), all[..300].to_vec());
    assert!(db.profile(s.id, 1).await.is_err(), "no profile kept");
    // Ending a trial twice (the first answer lost) answers the first end.
    let t2 = db.begin_trial(s.id, TrialKind::Learning).await.unwrap();
    db.append_samples(t2.id, 0, &all).await.unwrap();
    let first = db
        .finish_trial(t2.id, &ended(TrialState::Completed, &profile))
        .await
        .unwrap();
    let again = db
        .finish_trial(t2.id, &ended(TrialState::Aborted, &profile))
        .await
        .unwrap();
    assert_eq!(first, again);
    assert_eq!(again.status.as_str(), "completed");
}

#[tokio::test]
async fn a_stop_asked_at_another_station_reaches_only_the_trial_it_names() {
    let (db, _dir) = fresh().await;
    let s = one_session(&db).await;
    let other = db.insert_robot("other", "sim", None, None).await.unwrap();
    let t = db.begin_trial(s.id, TrialKind::Learning).await.unwrap();
    let r = db
        .request_stop(s.id, t.number, "the operator", "cell-b")
        .await
        .unwrap();
    assert_eq!((r.robot_id, r.session_id, r.trial), (s.robot_id, s.id, 1));
    // The server driving the robot sees it; a server driving another does not.
    assert_eq!(
        db.pending_stops(&[s.robot_id]).await.unwrap(),
        vec![r.clone()]
    );
    assert!(db.pending_stops(&[other.id]).await.unwrap().is_empty());
    // Asked twice (two stations), both wait; settled once, the first
    // outcome stays.
    let r2 = db
        .request_stop(s.id, t.number, "ana", "cell-c")
        .await
        .unwrap();
    db.settle_stop(r.id, "stopped").await.unwrap();
    db.settle_stop(r.id, "again").await.unwrap();
    let (_, settled) = db.stop_request(r.id).await.unwrap();
    assert_eq!(settled.map(|(_, o)| o).as_deref(), Some("stopped"));
    assert_eq!(
        db.pending_stops(&[s.robot_id]).await.unwrap(),
        vec![r2.clone()]
    );
    // The history says who asked, and where.
    let events = db.events(s.id).await.unwrap();
    let asked: Vec<_> = events
        .iter()
        .filter(|e| e.kind == "stop_requested")
        .collect();
    assert_eq!(asked.len(), 2);
    assert!(
        asked[1].detail.contains("cell-c") && asked[1].detail.contains("ana"),
        "{}",
        asked[1].detail
    );
    // The trial ends: what still waits is settled as such, and never stops
    // the next trial.
    db.finish_trial(t.id, &ended(TrialState::Aborted, &[]))
        .await
        .unwrap();
    let next = db.begin_trial(s.id, TrialKind::Learning).await.unwrap();
    assert!(db.pending_stops(&[s.robot_id]).await.unwrap().is_empty());
    let (_, settled) = db.stop_request(r2.id).await.unwrap();
    assert_eq!(
        settled.map(|(_, o)| o).as_deref(),
        Some("the trial had ended")
    );
    // Only a running trial may be asked to stop.
    match db
        .request_stop(s.id, t.number, "the operator", "cell-b")
        .await
    {
        Err(crate::StorageError::Conflict { code, .. }) => assert_eq!(code, "not_running"),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        db.request_stop(s.id, 99, "the operator", "cell-b").await,
        Err(crate::StorageError::NotFound { .. })
    ));
    assert!(
        db.request_stop(s.id, next.number, "the operator", "cell-b")
            .await
            .is_ok()
    );
}

#[tokio::test]
async fn a_watched_trials_samples_are_read_from_where_the_last_read_ended() {
    let (db, _dir) = fresh().await;
    let s = one_session(&db).await;
    let t = db.begin_trial(s.id, TrialKind::Learning).await.unwrap();
    assert_eq!(db.samples_end(t.id).await.unwrap(), 0);
    let all: Vec<_> = (0..25).map(sample).collect();
    db.append_samples(t.id, 0, &all[..10]).await.unwrap();
    db.append_samples(t.id, 10, &all[10..25]).await.unwrap();
    assert_eq!(db.samples_end(t.id).await.unwrap(), 25);
    let (first, next) = db.samples_from(t.id, 0).await.unwrap();
    assert_eq!((first.len(), next), (25, 25));
    let (rest, next) = db.samples_from(t.id, 10).await.unwrap();
    assert_eq!((rest.as_slice(), next), (&all[10..], 25));
    let (none, next) = db.samples_from(t.id, 25).await.unwrap();
    assert_eq!((none.len(), next), (0, 25));
}

#[tokio::test]
async fn people_their_logins_and_tokens_end_when_disabled_or_revoked() {
    use crate::Role;
    let (db, _dir) = fresh().await;
    let hour = std::time::Duration::from_secs(3600);
    assert!(!db.any_users().await.unwrap());
    let ana = db
        .add_user("ana", Role::Operator, "$argon2id$h1")
        .await
        .unwrap();
    assert!(db.any_users().await.unwrap());
    assert!(matches!(
        db.add_user("ana", Role::Viewer, "$argon2id$h2").await,
        Err(crate::StorageError::Conflict {
            code: "name_taken",
            ..
        })
    ));
    db.begin_login(ana.id, "login-hash", std::time::Duration::from_secs(60))
        .await
        .unwrap();
    db.begin_login(ana.id, "expired", std::time::Duration::ZERO)
        .await
        .unwrap();
    let token = db.add_token("ana", "token-hash", "cron").await.unwrap();
    assert_eq!(
        db.login_user("login-hash", hour)
            .await
            .unwrap()
            .map(|u| u.name),
        Some("ana".into())
    );
    assert_eq!(db.login_user("expired", hour).await.unwrap(), None);
    assert_eq!(
        db.token_user("token-hash").await.unwrap().map(|u| u.role),
        Some(Role::Operator)
    );
    assert_eq!(db.token_user("other").await.unwrap(), None);
    assert_eq!(
        db.password_hash("ana")
            .await
            .unwrap()
            .map(|(_, h)| h)
            .as_deref(),
        Some("$argon2id$h1")
    );
    // Disabled: nothing of theirs works; enabled again, it does.
    db.set_disabled("ana", true).await.unwrap();
    assert_eq!(db.login_user("login-hash", hour).await.unwrap(), None);
    assert_eq!(db.token_user("token-hash").await.unwrap(), None);
    assert_eq!(db.password_hash("ana").await.unwrap(), None);
    db.set_disabled("ana", false).await.unwrap();
    assert!(db.token_user("token-hash").await.unwrap().is_some());
    assert_eq!(
        db.login_user("login-hash", hour).await.unwrap(),
        None,
        "enabled again, a login from before stays ended"
    );
    // A login in use is kept: its expiry moves on.
    db.begin_login(ana.id, "short", std::time::Duration::from_millis(300))
        .await
        .unwrap();
    assert!(db.login_user("short", hour).await.unwrap().is_some());
    tokio::time::sleep(std::time::Duration::from_millis(400)).await;
    assert!(
        db.login_user("short", hour).await.unwrap().is_some(),
        "past its first expiry, renewed for the hour by its use"
    );
    db.begin_login(ana.id, "unused", std::time::Duration::from_millis(300))
        .await
        .unwrap();
    tokio::time::sleep(std::time::Duration::from_millis(400)).await;
    assert_eq!(db.login_user("unused", hour).await.unwrap(), None);
    // A new role; a new password ends the logins; a revoked token stays so.
    assert_eq!(
        db.set_role("ana", Role::Engineer).await.unwrap().role,
        Role::Engineer
    );
    db.set_password("ana", "$argon2id$h3").await.unwrap();
    assert_eq!(db.login_user("login-hash", hour).await.unwrap(), None);
    let revoked = db.revoke_token("ana", token.id).await.unwrap();
    assert!(revoked.revoked_at.is_some());
    assert_eq!(db.token_user("token-hash").await.unwrap(), None);
    assert_eq!(db.tokens("ana").await.unwrap(), vec![revoked]);
    db.end_login("login-hash").await.unwrap();
    assert!(matches!(
        db.revoke_token("ana", 999).await,
        Err(crate::StorageError::NotFound { .. })
    ));
    assert!(matches!(
        db.user("bo").await,
        Err(crate::StorageError::NotFound { .. })
    ));
    // The events of a request name its person; of the server, nobody.
    let s = one_session(&db).await;
    crate::as_person(
        Some("ana".into()),
        db.begin_trial(s.id, TrialKind::Learning),
    )
    .await
    .unwrap();
    let events = db.events(s.id).await.unwrap();
    assert_eq!(events[0].person, None, "created by nobody named");
    assert_eq!(events.last().unwrap().person.as_deref(), Some("ana"));
    assert_eq!(crate::person(), None);
}
