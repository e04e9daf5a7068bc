//! The server's figures: a 10-minute 1 kHz trial (600 000 samples) stored
//! and loaded through the API; 100 live WebSocket clients on one session at
//! full rate. `cargo bench -p silc-server --bench server [storage|live]`.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use silc_robot::{Pace, TrialSample};
use silc_server::{Server, ServerConfig};
use silc_storage::{NewSession, TrialEnd};

fn http(addr: &str, method: &str, path: &str, body: &str) -> (u16, Vec<u8>) {
    let mut s = TcpStream::connect(addr).unwrap();
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    let split = raw.windows(4).position(|w| w == b"\r\n\r\n").unwrap();
    let status = String::from_utf8_lossy(&raw[9..12]).parse().unwrap();
    (status, raw[split + 4..].to_vec())
}

async fn start(
    dir: &std::path::Path,
    pace: Pace,
) -> (String, std::sync::Arc<silc_server::AppState>) {
    std::fs::create_dir_all(dir).unwrap();
    let kinds = silc_server::kinds::registry(silc_franka::FrankaOptions::default());
    let server = Server::start(ServerConfig {
        addr: "127.0.0.1:0".parse().unwrap(),
        db: silc_storage::Address::Sqlite(dir.join("bench.db")),
        cell: None,
        storage_outage_bound: silc_server::trial_pipeline::STORAGE_OUTAGE_BOUND,
        robots: vec![kinds.parse_cli("sim").expect("the simulated robot")],
        token: None,
        pace,
        ui: None,
        urdf_dir: None,
        kinds,
    })
    .await
    .unwrap();
    let addr = server.addr.to_string();
    let state = std::sync::Arc::clone(&server.state);
    tokio::spawn(server.run(std::future::pending()));
    (addr, state)
}

async fn storage(dir: &std::path::Path) {
    let (addr, state) = start(dir, Pace::AsFastAsPossible).await;
    let db = &state.storage;
    let scenario = silc_sim::built_in("teach-one-obstacle").unwrap();
    let (config, world) = (
        scenario.session(),
        serde_json::to_value(scenario.world_spec()).unwrap(),
    );
    let s = db
        .insert_session(
            &NewSession {
                name: "bench",
                robot_id: 1,
                config: &config,
                world: Some(&world),
                safety: &silc_learner::SafetyConfig::simulation(),
                accept_threshold_n: 0.05,
            },
            &[],
        )
        .await
        .unwrap();
    let n = 600_000;
    let samples: Vec<TrialSample> = (0..n)
        .map(|i| {
            let t = i as f64 * 1e-3;
            TrialSample {
                t_s: t,
                s_m: t * 0.1,
                speed_m_s: 0.1,
                position_m: [t.sin() * 0.01, 0.0],
                velocity_m_s: [t.cos() * 0.01, 0.0],
                force_n: [0.1 * t.cos(), 0.0],
                reference_m: [t.sin() * 0.011, 0.0],
                force_error_n: [0.0; 2],
            }
        })
        .collect();
    // As the live writer stores it: one commit per 250-sample batch.
    let live = db
        .begin_trial(s.id, silc_learner::TrialKind::Learning)
        .await
        .unwrap();
    let t0 = Instant::now();
    for (k, chunk) in samples[..60_000].chunks(250).enumerate() {
        db.append_samples(live.id, (k * 250) as i64, chunk)
            .await
            .unwrap();
    }
    let per_batch = t0.elapsed() / 240;
    // The whole trial in one transaction.
    let trial = db
        .begin_trial(s.id, silc_learner::TrialKind::Learning)
        .await
        .unwrap();
    let t0 = Instant::now();
    db.append_all_samples(trial.id, &samples, 250)
        .await
        .unwrap();
    let end = TrialEnd {
        status: silc_learner::TrialState::Completed,
        abort_reason: None,
        speed_m_s: Some(0.1),
        mean_abs_force_error_n: Some(0.1),
        rms_force_error_n: Some(0.1),
        max_abs_force_error_n: Some(0.1),
        measured_mean_abs_force_error_n: Some(0.1),
        true_mean_abs_force_error_n: None,
        rms_path_error_m: None,
        deadline_misses: 0,
        live_dropped: 0,
        profile: None,
    };
    db.finish_trial(trial.id, &end).await.unwrap();
    let store = t0.elapsed();
    let t0 = Instant::now();
    let read = db.samples(trial.id).await.unwrap();
    println!(
        "(read and decode from SQLite: {:.0} ms, {} samples)",
        t0.elapsed().as_secs_f64() * 1e3,
        read.len()
    );
    let path = format!("/api/v1/sessions/{}/trials/{}/samples", s.id, trial.number);
    let load = tokio::task::spawn_blocking(move || {
        let t0 = Instant::now();
        let (status, body) = http(&addr, "GET", &path, "");
        let took = t0.elapsed();
        assert_eq!(status, 200);
        let v: Value = serde_json::from_slice(&body).unwrap();
        assert_eq!(v["count"].as_u64(), Some(n as u64));
        (took, body.len())
    })
    .await
    .unwrap();
    println!(
        "store 600 000 samples in one transaction: {:.0} ms",
        store.as_secs_f64() * 1e3
    );
    println!(
        "store as the live writer does, per 250-sample batch (one durable commit): {:.2} ms",
        per_batch.as_secs_f64() * 1e3
    );
    println!(
        "load them through GET …/samples (JSON, {:.0} MB): {:.0} ms",
        load.1 as f64 / 1e6,
        load.0.as_secs_f64() * 1e3
    );
}

async fn live(dir: &std::path::Path, clients: usize) {
    let (addr, state) = start(dir, Pace::Scaled(1.0)).await;
    // A 20 s trial: the teacher walking at 2 cm/s.
    let body = json!({"name": "live", "robot_id": 1, "preset": "teach-one-obstacle",
                      "overrides": {"speed": {"kind": "constant", "speed_m_s": 0.02}}})
    .to_string();
    let a = addr.clone();
    let id = tokio::task::spawn_blocking(move || {
        let (_, b) = http(&a, "POST", "/api/v1/sessions", &body);
        serde_json::from_slice::<Value>(&b).unwrap()["id"]
            .as_i64()
            .unwrap()
    })
    .await
    .unwrap();
    let mut handles = Vec::new();
    for _ in 0..clients {
        let url = format!("ws://{addr}/api/v1/sessions/{id}/live?rate_hz=1000");
        handles.push(std::thread::spawn(move || {
            let (mut ws, _) = tungstenite::connect(url).unwrap();
            // Each message's age at the client: from leaving the control
            // loop (up to 10 ms after its oldest sample) to arriving.
            let mut ages = Vec::new();
            loop {
                let msg = ws.read().unwrap();
                let tungstenite::Message::Text(t) = msg else {
                    continue;
                };
                let received = silc_server::state::unix_ms();
                // Cheap on the client: the batch's send time by search.
                if let Some(at) = t.find("\"sent_unix_ms\":") {
                    let at = at + 15;
                    let end = t[at..].find([',', '}']).unwrap() + at;
                    let sent: f64 = t[at..end].parse().unwrap();
                    ages.push(received - sent);
                } else if t.contains("\"type\":\"trial_ended\"") {
                    return ages;
                }
            }
        }));
    }
    std::thread::sleep(Duration::from_millis(500));
    let a = addr.clone();
    let path = format!("/api/v1/sessions/{id}/trials");
    tokio::task::spawn_blocking(move || assert_eq!(http(&a, "POST", &path, "{}").0, 202))
        .await
        .unwrap();
    let mut ages = Vec::new();
    for h in handles {
        ages.extend(h.join().unwrap());
    }
    while state.storage.trial(id, 1).await.unwrap().status == silc_learner::TrialState::Running {
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    if ages.is_empty() {
        ages.push(0.0);
    }
    ages.sort_by(f64::total_cmp);
    let q = |p: f64| ages[((ages.len() - 1) as f64 * p) as usize];
    let trial = state.storage.trial(id, 1).await.unwrap();
    println!(
        "{clients} live clients at full rate, a {:.1} s trial: {} messages, message age at the client p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms; deadline misses {}, live batches dropped {}",
        trial.samples as f64 / 1000.0,
        ages.len(),
        q(0.5),
        q(0.99),
        q(1.0),
        trial.deadline_misses.unwrap_or(-1),
        trial.live_dropped.unwrap_or(-1)
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "--list") {
        return;
    }
    let quick = args.iter().any(|a| a == "--test");
    let only = args.iter().skip(1).find(|a| !a.starts_with('-')).cloned();
    let dir = std::env::temp_dir().join(format!("silc-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        if only.as_deref().is_none_or(|o| o == "storage") && !quick {
            storage(&dir.join("a")).await;
        }
        if only.as_deref().is_none_or(|o| o == "live") {
            let clients = std::env::var("SILC_BENCH_CLIENTS")
                .ok()
                .and_then(|c| c.parse().ok())
                .unwrap_or(100);
            live(&dir.join("b"), if quick { 2 } else { clients }).await;
        }
    });
    let _ = std::fs::remove_dir_all(&dir);
}
