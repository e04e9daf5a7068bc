//! `silc serve` end to end: a real server on port 0 with a real SQLite file,
//! spoken to over HTTP and the live WebSocket.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

#[path = "../support/mod.rs"]
mod support;
use support::*;

mod accounts;
mod auth;
mod export;
mod lab;
mod recordings;
mod robots;
mod sessions;
mod trials;
mod tuning;

pub(crate) fn patch(addr: &str, path: &str, body: &Value) -> (u16, Value) {
    let (status, body) = http(
        addr,
        "PATCH",
        path,
        &[("Content-Type", "application/json")],
        body.to_string().as_bytes(),
    );
    (status, serde_json::from_slice(&body).unwrap_or(Value::Null))
}

pub(crate) fn wait_sweep(addr: &str, session: i64, id: i64) -> Value {
    wait_done(
        addr,
        &format!("/api/v1/sessions/{session}/sweeps/{id}"),
        Duration::from_secs(120),
    )
}

/// The keys of a JSON object, sorted.
pub(crate) fn keys(v: &Value) -> Vec<String> {
    let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
    k.sort();
    k
}

/// Runs `sql` on the database behind the server's back.
pub(crate) fn damage(db: &Path, sql: &str) -> bool {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let address = database(db);
    runtime.block_on(async {
        use sqlx::ConnectOptions;
        let sql = sqlx::AssertSqlSafe(sql.to_owned());
        if address.starts_with("postgres") {
            let Ok(options) = address.parse::<sqlx::postgres::PgConnectOptions>() else {
                return false;
            };
            let Ok(mut c) = options.connect().await else {
                return false;
            };
            return sqlx::raw_sql(sql)
                .execute(&mut c)
                .await
                .is_ok_and(|r| r.rows_affected() > 0);
        }
        let Ok(mut c) = sqlx::sqlite::SqliteConnectOptions::new()
            .filename(db)
            .connect()
            .await
        else {
            return false;
        };
        sqlx::raw_sql(sql)
            .execute(&mut c)
            .await
            .is_ok_and(|r| r.rows_affected() > 0)
    })
}

/// A new session around one obstacle taught over `trials` trials and its
/// path accepted: the accepted path's id.
pub(crate) fn accepted_after(a: &str, trials: i64) -> i64 {
    let (_, session) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "to export", "robot_id": 1, "preset": "teach-one-obstacle"}),
    );
    let id = session["id"].as_i64().unwrap();
    for n in 1..=trials {
        let (status, _) = post(a, &format!("/api/v1/sessions/{id}/trials"), &json!({}));
        assert_eq!(status, 202);
        assert_eq!(wait_trial(a, id, n)["status"], "completed");
    }
    let (status, accepted) = post(a, &format!("/api/v1/sessions/{id}/accept"), &json!({}));
    assert_eq!(status, 201, "{accepted}");
    accepted["id"].as_i64().unwrap()
}

pub(crate) fn delete(addr: &str, path: &str) -> u16 {
    let (status, _) = http(addr, "DELETE", path, &[], b"");
    status
}

/// Reads the live stream until the job (`kind`, whose `field` is `id`)
/// ends with `end`: its progress never falls, ends at 1, and it says
/// `running` until then.
pub(crate) fn heard_progress<S: std::io::Read + std::io::Write>(
    ws: &mut tungstenite::WebSocket<S>,
    (kind, field, id): (&str, &str, &Value),
    end: &str,
) {
    let mut last = 0.0;
    loop {
        let tungstenite::Message::Text(t) = ws.read().unwrap() else {
            continue;
        };
        let v: Value = serde_json::from_str(&t).unwrap();
        if v["type"] != kind {
            continue;
        }
        assert_eq!(&v[field], id, "{v}");
        let p = v["progress"].as_f64().unwrap();
        assert!((last..=1.0).contains(&p), "{v} after {last}");
        last = p;
        if v["status"] == end {
            assert_eq!(p, 1.0);
            break;
        }
        assert_eq!(v["status"], "running", "{v}");
    }
}
