//! Storage's tests of edits at once: a change made from a version no
//! longer the session's, an archive and a trial's start (on either engine,
//! as `tests`).

use silc_learner::{SessionStatus, TrialKind, TrialState};

use crate::StorageError;
use crate::tests::{ended, fresh, one_session};

/// A change made from a version that is no longer the session's is
/// refused (`stale`), nothing stored: of eight made at once from one
/// version, one is stored. A session is not archived while one of its
/// trials runs, and an archived session takes no trial.
#[tokio::test]
async fn a_change_from_an_old_version_is_refused_and_an_archived_session_takes_no_trial() {
    let (db, _dir) = fresh().await;
    let s = one_session(&db).await;
    let v = db.session_version(s.id).await.unwrap();
    let tasks: Vec<_> = (0..8)
        .map(|k| {
            let db = db.clone();
            let mut c = s.clone();
            c.accept_threshold_n = 0.2 + f64::from(k) * 0.01;
            tokio::spawn(async move { db.update_session(&c, r#"{"changed": []}"#, Some(v)).await })
        })
        .collect();
    let (mut stored, mut stale) = (Vec::new(), 0);
    for t in tasks {
        match t.await.unwrap() {
            Ok(s) => stored.push(s.accept_threshold_n),
            Err(StorageError::Conflict { code: "stale", .. }) => stale += 1,
            Err(e) => panic!("{e}"),
        }
    }
    assert_eq!((stored.len(), stale), (1, 7), "{stored:?}");
    assert_eq!(
        db.session(s.id).await.unwrap().accept_threshold_n,
        stored[0]
    );
    let now = db.session_version(s.id).await.unwrap();
    assert!(now > v);
    // Archived while a trial runs: refused, nothing stored.
    let t = db.begin_trial(s.id, TrialKind::Learning).await.unwrap();
    let mut archived = db.session(s.id).await.unwrap();
    archived.status = SessionStatus::Archived;
    match db.update_session(&archived, "{}", Some(now)).await {
        Err(StorageError::Conflict { code, .. }) => assert_eq!(code, "trial_running"),
        other => panic!("{other:?}"),
    }
    assert_eq!(db.session_version(s.id).await.unwrap(), now);
    db.finish_trial(t.id, &ended(TrialState::Completed, &[]))
        .await
        .unwrap();
    db.update_session(&archived, "{}", Some(now)).await.unwrap();
    // Archived: no trial starts, nothing stored.
    match db.begin_trial(s.id, TrialKind::Learning).await {
        Err(StorageError::Conflict { code, .. }) => assert_eq!(code, "archived"),
        other => panic!("{other:?}"),
    }
    assert_eq!(db.trials(s.id).await.unwrap().len(), 1);
}
