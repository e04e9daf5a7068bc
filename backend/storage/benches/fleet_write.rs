//! Samples at fleet rate: `ROBOTS` trials at 1 kHz, each stored as the
//! server stores it (a batch every 250 ms, each batch one durable commit),
//! for `SILC_BENCH_SECONDS` (default 60) on the PostgreSQL of
//! `SILC_PG_URL` (`bash scripts/pg.sh cargo bench -p silc-storage --bench
//! fleet_write`), and one trial on a SQLite file beside it. Prints samples
//! per second sustained, the batch commit's p50 and p99, and how far the
//! writers were behind at the end.

use std::time::{Duration, Instant};

use silc_learner::{Impedance, PathSpec, SafetyConfig, TeachingSession, TrialKind, TrialSample};
use silc_storage::{Address, NewSession, Storage};

const RATE_HZ: f64 = 1000.0;
const BATCH: Duration = Duration::from_millis(250);

struct Figures {
    samples: u64,
    commits_ms: Vec<f64>,
    lag_s: f64,
}

async fn writer(db: Storage, robot: usize, seconds: f64, t0: Instant) -> Figures {
    let r = db
        .insert_robot(&format!("bench-{robot}/sim"), "sim", None, None)
        .await
        .unwrap();
    let model = TeachingSession::new(
        PathSpec::line(&[0.0, 0.0], &[0.4, 0.0]),
        Impedance::PAPER_TEACHING,
        0.08,
    );
    let s = db
        .insert_session(
            &NewSession {
                name: "bench",
                robot_id: r.id,
                config: &model,
                world: None,
                safety: &SafetyConfig::simulation(),
                accept_threshold_n: 0.05,
            },
            &[],
        )
        .await
        .unwrap();
    let trial = db.begin_trial(s.id, TrialKind::Learning).await.unwrap();
    let per_batch = (RATE_HZ * BATCH.as_secs_f64()) as usize;
    let batches = (seconds / BATCH.as_secs_f64()) as usize;
    let mut f = Figures {
        samples: 0,
        commits_ms: Vec::with_capacity(batches),
        lag_s: 0.0,
    };
    for b in 0..batches {
        // The batch is due when its last sample was taken.
        let due = t0 + BATCH * (b as u32 + 1);
        tokio::time::sleep_until(due.into()).await;
        let samples: Vec<TrialSample> = (0..per_batch)
            .map(|k| {
                let i = b * per_batch + k;
                TrialSample {
                    t_s: i as f64 / RATE_HZ,
                    s_m: i as f64 * 1e-4,
                    force_n: [0.1 * (i as f64).sin(), 0.0],
                    ..TrialSample::default()
                }
            })
            .collect();
        let start = Instant::now();
        db.append_samples(trial.id, (b * per_batch) as i64, &samples)
            .await
            .unwrap();
        f.commits_ms.push(start.elapsed().as_secs_f64() * 1e3);
        f.samples += per_batch as u64;
        f.lag_s = Instant::now().saturating_duration_since(due).as_secs_f64();
    }
    f
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

async fn run(label: &str, db: Storage, robots: usize, seconds: f64) {
    let t0 = Instant::now() + Duration::from_millis(500);
    let tasks: Vec<_> = (0..robots)
        .map(|r| tokio::spawn(writer(db.clone(), r, seconds, t0)))
        .collect();
    let mut all = Vec::new();
    let mut samples = 0;
    let mut lag: f64 = 0.0;
    for t in tasks {
        let f = t.await.unwrap();
        samples += f.samples;
        all.extend(f.commits_ms);
        lag = lag.max(f.lag_s);
    }
    let wall = t0.elapsed().as_secs_f64();
    all.sort_by(f64::total_cmp);
    println!(
        "{label:<12} {robots:>2} robot(s) at 1 kHz for {seconds:.0} s: {:>7.0} samples/s sustained, \
         batch commit p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms; writers behind at the end by {:.3} s",
        samples as f64 / wall,
        percentile(&all, 0.5),
        percentile(&all, 0.99),
        all.last().copied().unwrap_or(0.0),
        lag
    );
}

fn main() {
    let seconds: f64 = std::env::var("SILC_BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60.0);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        match std::env::var("SILC_PG_URL") {
            Ok(url) if !url.is_empty() => {
                let address = Address::Postgres(format!("{url}/silc_bench_{}", std::process::id()));
                let db = Storage::connect(&address).await.unwrap();
                run("postgresql", db, 10, seconds).await;
            }
            _ => println!("postgresql: no SILC_PG_URL (run under scripts/pg.sh)"),
        }
        let dir = std::env::temp_dir().join(format!("silc-bench-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let db = Storage::open(&dir.join("bench.db")).await.unwrap();
        run("sqlite", db, 1, seconds).await;
        let _ = std::fs::remove_dir_all(&dir);
    });
}
