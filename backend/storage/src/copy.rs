//! `silc db copy`: one database's history into another (a station's SQLite
//! file into the fleet's PostgreSQL), session by session, each in one
//! transaction of the target, each once: a copied session carries its
//! origin (the source database's identity and its id there), and a session
//! already copied is skipped. Robots are matched by name.

use std::collections::HashMap;

use sqlx::types::Json;

use crate::rows::{AcceptedPath, Event, Obstacle, Robot, Session, Trial};
use crate::{Result, Storage, StorageError};

/// What a copy did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CopyReport {
    /// Sessions copied now.
    pub sessions: usize,
    /// Sessions the target had already (copied before).
    pub skipped: usize,
    pub trials: usize,
    pub samples: u64,
    /// Robots the target did not know, created.
    pub robots_created: usize,
}

/// Everything of one session, read from the source.
struct SessionData {
    session: Session,
    obstacles: Vec<Obstacle>,
    /// Each trial with its sample batches and its profile (JSON).
    trials: Vec<(Trial, Vec<Batch>, Option<String>)>,
    accepted: Vec<AcceptedPath>,
    events: Vec<Event>,
    sweeps: Vec<SweepData>,
}

/// A stored batch of samples: `(first_seq, count, data)`.
type Batch = (i64, i64, Vec<u8>);

type SweepData = (
    String,
    String,
    Option<String>,
    Option<String>,
    Option<String>,
    Option<String>,
    Option<String>,
    Option<f64>,
    String,
    Option<String>,
);

/// Inserts one trial of a copied session (its row, its sample batches as
/// stored, its profile) into session `$sid`, inside the transaction `$tx`.
macro_rules! copy_trial {
    ($tx:ident, $sid:expr, $t:expr, $batches:expr, $profile:expr) => {{
        let (t, batches, profile) = ($t, $batches, $profile);
        let (tid,): (i64,) = sqlx::query_as(
            "INSERT INTO trials (session_id, number, kind, epoch, status, abort_reason, started_at,
                 ended_at, samples, speed_m_s, mean_abs_force_error_n, rms_force_error_n,
                 max_abs_force_error_n, rms_path_error_m, deadline_misses, live_dropped, discarded_at,
                 measured_mean_abs_force_error_n, true_mean_abs_force_error_n)
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16, $17, $18, $19)
             RETURNING id",
        )
        .bind($sid)
        .bind(t.number)
        .bind(t.kind.as_str())
        .bind(t.epoch)
        .bind(t.status.as_str())
        .bind(&t.abort_reason)
        .bind(&t.started_at)
        .bind(&t.ended_at)
        .bind(t.samples)
        .bind(t.speed_m_s)
        .bind(t.mean_abs_force_error_n)
        .bind(t.rms_force_error_n)
        .bind(t.max_abs_force_error_n)
        .bind(t.rms_path_error_m)
        .bind(t.deadline_misses)
        .bind(t.live_dropped)
        .bind(&t.discarded_at)
        .bind(t.measured_mean_abs_force_error_n)
        .bind(t.true_mean_abs_force_error_n)
        .fetch_one(&mut *$tx)
        .await?;
        for (first, count, data) in batches {
            sqlx::query("INSERT INTO sample_batches (trial_id, first_seq, count, data) VALUES ($1, $2, $3, $4)")
                .bind(tid)
                .bind(first)
                .bind(count)
                .bind(&data[..])
                .execute(&mut *$tx)
                .await?;
        }
        if let Some(p) = profile {
            let value: serde_json::Value = serde_json::from_str(p)
                .map_err(|_| StorageError::Corrupt { trial_id: t.id })?;
            sqlx::query("INSERT INTO profiles (trial_id, profile) VALUES ($1, $2)")
                .bind(tid)
                .bind(Json(value))
                .execute(&mut *$tx)
                .await?;
        }
    }};
}

impl Storage {
    /// Copies every session of this database (with its robot, obstacles,
    /// trials, samples, profiles, accepted paths, events and sweeps) into
    /// `target`, skipping those copied before. `progress` hears each
    /// session as it is done (its index from 0, and the count).
    ///
    /// # Errors
    /// A database error (the session being copied is not stored half-way:
    /// each goes in one transaction).
    pub async fn copy_into(
        &self,
        target: &Storage,
        mut progress: impl FnMut(usize, usize),
    ) -> Result<CopyReport> {
        let origin = self.identity().await?;
        let mut report = CopyReport::default();
        let mut robot_ids: HashMap<i64, i64> = HashMap::new();
        let target_robots = target.robots().await?;
        for r in self.robots().await? {
            let id = match target_robots.iter().find(|t| t.name == r.name) {
                Some(t) if t.kind == r.kind => t.id,
                Some(t) => {
                    return Err(StorageError::Conflict {
                        code: "kind_differs",
                        message: format!(
                            "robot {:?} is a {} here and a {} there: rename one first",
                            r.name, r.kind, t.kind
                        ),
                    });
                }
                None => {
                    report.robots_created += 1;
                    target.copy_robot(&r).await?
                }
            };
            robot_ids.insert(r.id, id);
        }
        let sessions = self.sessions().await?;
        let total = sessions.len();
        for (i, s) in sessions.into_iter().enumerate() {
            let key = format!("{origin}:{}", s.id);
            if target.has_origin(&key).await? {
                report.skipped += 1;
                progress(i, total);
                continue;
            }
            let data = self.session_data(s).await?;
            let robot = robot_ids[&data.session.robot_id];
            report.trials += data.trials.len();
            report.samples += data
                .trials
                .iter()
                .flat_map(|(_, b, _)| b.iter().map(|(_, n, _)| *n as u64))
                .sum::<u64>();
            target.copy_session(&data, robot, &key).await?;
            report.sessions += 1;
            progress(i, total);
        }
        Ok(report)
    }

    async fn copy_robot(&self, r: &Robot) -> Result<i64> {
        let (id,): (i64,) = crate::on!(self, pool => sqlx::query_as(
            "INSERT INTO robots (name, kind, address, options, created_at) VALUES ($1, $2, $3, $4, $5) RETURNING id",
        )
        .bind(&r.name)
        .bind(&r.kind)
        .bind(&r.address)
        .bind(r.options.as_ref().map(Json))
        .bind(&r.created_at)
        .fetch_one(pool)
        .await?);
        Ok(id)
    }

    async fn has_origin(&self, key: &str) -> Result<bool> {
        let row: Option<(i64,)> = crate::on!(self, pool => sqlx::query_as("SELECT id FROM sessions WHERE origin = $1")
            .bind(key)
            .fetch_optional(pool)
            .await?);
        Ok(row.is_some())
    }

    async fn session_data(&self, session: Session) -> Result<SessionData> {
        let id = session.id;
        let mut trials = Vec::new();
        for t in self.trials(id).await? {
            let (batches, profile): (Vec<Batch>, Option<(String,)>) = crate::on!(self, pool => {
                let b = sqlx::query_as(
                    "SELECT first_seq, count, data FROM sample_batches WHERE trial_id = $1 ORDER BY first_seq",
                )
                .bind(t.id)
                .fetch_all(pool)
                .await?;
                let p = sqlx::query_as("SELECT CAST(profile AS TEXT) FROM profiles WHERE trial_id = $1")
                    .bind(t.id)
                    .fetch_optional(pool)
                    .await?;
                (b, p)
            });
            trials.push((t, batches, profile.map(|p| p.0)));
        }
        let sweeps: Vec<SweepData> = crate::on!(self, pool => sqlx::query_as(
            "SELECT status, request, backend, device, error, report, variants_csv, seconds, created_at, finished_at
             FROM sweeps WHERE session_id = $1 ORDER BY id",
        )
        .bind(id)
        .fetch_all(pool)
        .await?);
        Ok(SessionData {
            obstacles: self.obstacles(id).await?,
            accepted: self.accepted_paths(id).await?,
            events: self.events(id).await?,
            trials,
            sweeps,
            session,
        })
    }

    async fn copy_session(&self, d: &SessionData, robot_id: i64, origin: &str) -> Result<()> {
        let s = &d.session;
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            let (sid,): (i64,) = sqlx::query_as(
                "INSERT INTO sessions (name, robot_id, status, config, world, safety, accept_threshold_n,
                     epoch, created_at, updated_at, origin)
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11) RETURNING id",
            )
            .bind(&s.name)
            .bind(robot_id)
            .bind(s.status.as_str())
            .bind(Json(&s.config))
            .bind(s.world.as_ref().map(Json))
            .bind(Json(&s.safety))
            .bind(s.accept_threshold_n)
            .bind(s.epoch)
            .bind(&s.created_at)
            .bind(&s.updated_at)
            .bind(origin)
            .fetch_one(&mut *tx)
            .await?;
            for o in &d.obstacles {
                sqlx::query("INSERT INTO obstacles (session_id, obstacle, created_at) VALUES ($1, $2, $3)")
                    .bind(sid)
                    .bind(Json(&o.obstacle))
                    .bind(&o.created_at)
                    .execute(&mut *tx)
                    .await?;
            }
            for (t, batches, profile) in &d.trials {
                copy_trial!(tx, sid, t, batches, profile);
            }
            for a in &d.accepted {
                sqlx::query(
                    "INSERT INTO accepted_paths (session_id, version, trial_number, path, created_at, name, comment)
                     VALUES ($1, $2, $3, $4, $5, $6, $7)",
                )
                .bind(sid)
                .bind(a.version)
                .bind(a.trial_number)
                .bind(Json(&a.path))
                .bind(&a.created_at)
                .bind(&a.name)
                .bind(&a.comment)
                .execute(&mut *tx)
                .await?;
            }
            for e in &d.events {
                sqlx::query(
                    "INSERT INTO session_events (session_id, kind, detail, at, by_whom, person) VALUES ($1, $2, $3, $4, $5, $6)",
                )
                    .bind(sid)
                    .bind(&e.kind)
                    .bind(&e.detail)
                    .bind(&e.at)
                    .bind(&e.by_whom)
                    .bind(&e.person)
                    .execute(&mut *tx)
                    .await?;
            }
            for w in &d.sweeps {
                sqlx::query(
                    "INSERT INTO sweeps (session_id, status, request, backend, device, error, report,
                         variants_csv, seconds, created_at, finished_at)
                     VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11)",
                )
                .bind(sid)
                .bind(&w.0)
                .bind(&w.1)
                .bind(&w.2)
                .bind(&w.3)
                .bind(&w.4)
                .bind(&w.5)
                .bind(&w.6)
                .bind(w.7)
                .bind(&w.8)
                .bind(&w.9)
                .execute(&mut *tx)
                .await?;
            }
            tx.commit().await?;
            Ok(())
        })
    }
}
