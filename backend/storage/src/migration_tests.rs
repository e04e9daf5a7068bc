//! Storage's tests of its schema's history: a database an earlier version
//! left, migrated; ids that stay retired.

use silc_learner::SafetyConfig;

use crate::tests::{fresh, one_session, tempdir};
use crate::{NewSession, Storage};

#[tokio::test]
async fn sessions_stored_as_whole_scenarios_are_split_into_model_and_world() {
    // SQLite's history: PostgreSQL's migrations start from the split.
    use sqlx::sqlite::{SqliteConnectOptions, SqlitePoolOptions};
    let dir = tempdir::Dir::new();
    let path = dir.path.join("silc.db");
    // The database as the version before the split left it.
    let all = sqlx::migrate!("../../migrations/sqlite");
    let before: Vec<_> = all
        .migrations
        .iter()
        .filter(|m| m.version < 20_261_218_000_001)
        .cloned()
        .collect();
    let old = sqlx::migrate::Migrator {
        migrations: std::borrow::Cow::Owned(before),
        ..sqlx::migrate::Migrator::DEFAULT
    };
    let pool = SqlitePoolOptions::new()
        .connect_with(
            SqliteConnectOptions::new()
                .filename(&path)
                .create_if_missing(true),
        )
        .await
        .unwrap();
    old.run(&pool).await.unwrap();
    let scenario = |speed: serde_json::Value| {
        serde_json::json!({
            "name": "surface-fd1", "description": "a surface",
            "path": {"points": [[0.0, 0.0], [0.4, 0.0]]},
            "impedance": {"mass_kg": 10.0, "damping_n_s_m": 16.0, "stiffness_n_m": 19.0},
            "learning_rate_m_n": 0.35, "min_speed_m_s": 0.05, "stop_speed_m_s": 0.0,
            "reference_time_constant_s": 0.01, "grid_cell_m": 0.001,
            "desired_force_n": [{"kind": "constant", "value": 1.0}], "initial_path_m": null,
            "environment": {"kind": "surface", "stiffness_n_m": {"kind": "constant", "value": 2.5}},
            "speed": speed, "iterations": 10, "rate_hz": 1000.0, "force_noise_n": 0.01,
            "seed": 7, "robot_impedance": null, "rbfnn": {"alpha": 1.0},
            "robustness": {"q_filter_m": null}
        })
    };
    let planned = serde_json::json!({"kind": "linear", "a_m_s": 0.1, "b_m_s": 0.01});
    let persons = serde_json::json!({"kind": "human_like", "nominal_m_s": 0.1});
    for (kind, speed) in [("sim", &planned), ("bridge", &planned), ("arm", &persons)] {
        sqlx::query("INSERT INTO robots (name, kind) VALUES ($1, $2)")
            .bind(kind)
            .bind(kind)
            .execute(&pool)
            .await
            .unwrap();
        sqlx::query(
            "INSERT INTO sessions (name, robot_id, config, safety, accept_threshold_n)
             VALUES ($1, (SELECT id FROM robots WHERE name = $2), $3, $4, 0.05)",
        )
        .bind(kind)
        .bind(kind)
        .bind(scenario(speed.clone()).to_string())
        .bind(serde_json::to_string(&SafetyConfig::simulation()).unwrap())
        .execute(&pool)
        .await
        .unwrap();
    }
    sqlx::query(
        "INSERT INTO obstacles (session_id, obstacle) VALUES ((SELECT id FROM sessions WHERE name = 'sim'), $1)",
    )
    .bind(r#"{"shape": {"kind": "circle", "center_m": [0.1, 0.0], "radius_m": 0.01}, "pass": "above"}"#)
    .execute(&pool)
    .await
    .unwrap();
    pool.close().await;

    let db = Storage::open(&path).await.unwrap();
    let sessions = db.sessions().await.unwrap();
    let [sim, bridge, arm] = &sessions[..] else {
        panic!("{sessions:?}")
    };
    for s in &sessions {
        assert_eq!(s.config.learning_rate_m_n, 0.35);
        assert_eq!(s.config.impedance.mass_kg, 10.0);
        assert_eq!(s.config.desired_force_n.len(), 1);
    }
    assert_eq!(
        sim.config.speed,
        Some(silc_learner::PlannedSpeed::Linear {
            a_m_s: 0.1,
            b_m_s: 0.01
        })
    );
    let world = sim.world.as_ref().unwrap();
    assert_eq!(world["environment"]["kind"], "surface");
    assert_eq!(
        (world["seed"].as_i64(), world["name"].as_str()),
        (Some(7), Some("surface-fd1"))
    );
    for f in [
        "path",
        "impedance",
        "learning_rate_m_n",
        "speed",
        "robustness",
    ] {
        assert!(world.get(f).is_none(), "{f} in {world}");
    }
    // The tables made again so that no id is reused kept every row under
    // its id: the obstacle is still its session's.
    let obstacles = db.obstacles(sim.id).await.unwrap();
    assert_eq!(obstacles.len(), 1, "{obstacles:?}");
    // A real robot's session keeps its model and its planned pace, no world.
    assert!(bridge.world.is_none());
    assert_eq!(bridge.config.speed, sim.config.speed);
    // A person's pace is the world's.
    assert_eq!(arm.config.speed, None);
    assert_eq!(arm.world.as_ref().unwrap()["speed"]["kind"], "human_like");
    // The robots table made again for Franka arms kept every robot under
    // its id, and the sessions' references to them hold.
    let robots = db.robots().await.unwrap();
    assert_eq!(robots.len(), 3);
    for s in &sessions {
        assert!(
            robots
                .iter()
                .any(|r| r.id == s.robot_id && r.name == s.name)
        );
    }
    let options = serde_json::json!({"force_deadband_n": 0.5});
    let fr3 = db
        .insert_robot("fr3", "franka", Some("172.16.0.2:1337"), Some(&options))
        .await
        .unwrap();
    assert_eq!(db.robot(fr3.id).await.unwrap().options, Some(options));
    let moved = db
        .update_robot(fr3.id, Some("172.16.0.3:1337"), None)
        .await
        .unwrap();
    assert_eq!(
        (moved.address.as_deref(), moved.options),
        (Some("172.16.0.3:1337"), None)
    );
    let pool = SqlitePoolOptions::new()
        .connect_with(SqliteConnectOptions::new().filename(&path))
        .await
        .unwrap();
    let broken: Vec<(String,)> = sqlx::query_as("SELECT \"table\" FROM pragma_foreign_key_check")
        .fetch_all(&pool)
        .await
        .unwrap();
    assert!(broken.is_empty(), "{broken:?}");
}

/// An id given out is never given to another row, on either engine: the
/// newest session, obstacle and audit event deleted leave their ids
/// retired (SQLite's plain `INTEGER PRIMARY KEY` handed the newest
/// deleted row's id to the next: a tab still on deleted session 2 drove
/// the new session 2, and a follower of the events after the last id it
/// had seen missed the new ones).
#[tokio::test]
async fn an_id_given_out_is_never_given_again() {
    let (db, _dir) = fresh().await;
    let first = one_session(&db).await;
    let safety = SafetyConfig::simulation();
    let new = |name| NewSession {
        name,
        robot_id: first.robot_id,
        config: &first.config,
        world: None,
        safety: &safety,
        accept_threshold_n: 0.1,
    };
    let second = db.insert_session(&new("second"), &[]).await.unwrap();
    let last_event = db.last_event_id().await.unwrap();
    let obstacle = serde_json::json!({"shape": {"kind": "circle", "center_m": [0.1, 0.0], "radius_m": 0.01}, "pass": "above"});
    let a = db.insert_obstacle(first.id, &obstacle).await.unwrap();
    let b = db.insert_obstacle(first.id, &obstacle).await.unwrap();
    db.delete_obstacle(first.id, b.id).await.unwrap();
    let c = db.insert_obstacle(first.id, &obstacle).await.unwrap();
    assert!(
        c.id > b.id && b.id > a.id,
        "obstacles {} {} {}",
        a.id,
        b.id,
        c.id
    );
    // The newest session and, with it, the newest events.
    let seen = db.last_event_id().await.unwrap();
    db.delete_session(second.id).await.unwrap();
    let third = db.insert_session(&new("third"), &[]).await.unwrap();
    assert!(third.id > second.id, "sessions {} {}", second.id, third.id);
    let after = db.events_after(seen, 10).await.unwrap();
    assert!(
        after
            .iter()
            .any(|e| e.session_id == third.id && e.kind == "created"),
        "the new session's event follows the last one seen ({seen}, {last_event}): {after:?}"
    );
}
