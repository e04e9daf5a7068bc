//! Several servers on one database (a fleet of teaching cells): each robot
//! is driven by the one server holding its lease, renewed every second
//! while the server lives ([`LEASE_RENEW`]) and valid for [`LEASE_TTL`];
//! what other servers do reaches this server's live clients by polling the
//! session events ([`EVENT_POLL`]): their trial starts and ends, and every
//! accepted path.

use std::sync::Arc;
use std::time::Duration;

use silc_storage::{Engine, Lease};

use crate::state::{AppState, Live};

/// How long a lease lasts unless renewed.
pub const LEASE_TTL: Duration = Duration::from_secs(10);
/// How often a server renews its leases (and retries those it waits for).
pub const LEASE_RENEW: Duration = Duration::from_secs(1);
/// How long a sweep's heartbeat holds unless renewed (every
/// [`LEASE_RENEW`] while it runs): a sweep whose server died is marked
/// interrupted by any server of the fleet within this and a renewal,
/// inside a robot's lease time.
pub const SWEEP_TTL: Duration = Duration::from_secs(5);
/// How often a server reads the events other servers wrote.
pub const EVENT_POLL: Duration = Duration::from_millis(250);

impl AppState {
    /// Takes or renews robot `robot_id`'s lease; records whether this server
    /// holds it. On one station's SQLite file the lease is always this
    /// server's (one server per file).
    pub async fn renew_lease(&self, robot_id: i64) -> Result<Lease, silc_storage::StorageError> {
        let one_station = self.storage.engine() == Engine::Sqlite;
        // The lease counts from before it was asked for: the database may
        // answer late, never the lease last longer here than there.
        let asked_ms = silc_robot::unix_ms();
        let lease = self
            .storage
            .take_lease(robot_id, &self.holder, LEASE_TTL, one_station)
            .await?;
        let held = matches!(lease, Lease::Held { .. });
        if let Some(slot) = self.robots.lock().expect("robots lock").get_mut(&robot_id) {
            let until = match (held, one_station) {
                (false, _) => 0,
                // One station's file: the lease is always its own.
                (true, true) => u64::MAX,
                (true, false) => asked_ms + LEASE_TTL.as_millis() as u64,
            };
            slot.lease_until_ms
                .store(until, std::sync::atomic::Ordering::Relaxed);
            if slot.held != held {
                match &lease {
                    Lease::Held { taken_over } => tracing::info!(
                        robot = robot_id,
                        "driving the robot (lease taken; {} trial(s) left running by its last server interrupted)",
                        taken_over.unwrap_or(0)
                    ),
                    Lease::Elsewhere { holder, .. } => {
                        tracing::warn!(
                            robot = robot_id,
                            "the robot is driven by {holder}: waiting for its lease"
                        );
                    }
                }
            }
            slot.held = held;
        }
        Ok(lease)
    }

    /// Why this server cannot drive robot `robot_id` now, if it cannot: not
    /// registered here, or its lease another server's (409, naming it).
    pub async fn refuse_undriven(&self, robot_id: i64) -> Option<crate::error::ApiError> {
        let (registered, held) = {
            let robots = self.robots.lock().expect("robots lock");
            robots
                .get(&robot_id)
                .map_or((false, false), |s| (true, s.held))
        };
        if held {
            return None;
        }
        let holder = self.storage.lease_holder(robot_id).await.ok().flatten();
        let code = match (registered, &holder) {
            (_, Some(_)) => "driven_elsewhere",
            (true, None) => "lease_pending",
            (false, None) => "not_registered",
        };
        Some(crate::error::ApiError::conflict(
            code,
            match (registered, holder) {
                (_, Some((holder, until))) => {
                    format!("the robot is driven by {holder} (its lease runs until {until})")
                }
                (true, None) => {
                    "this server is taking the robot's lease: try again in a second".into()
                }
                (false, None) => "the session's robot is not registered with this server".into(),
            },
        ))
    }

    /// Gives every lease back (a clean stop).
    pub async fn release_leases(&self) {
        let ids: Vec<i64> = self
            .robots
            .lock()
            .expect("robots lock")
            .keys()
            .copied()
            .collect();
        for id in ids {
            if let Err(e) = self.storage.release_lease(id, &self.holder).await {
                tracing::warn!(robot = id, "could not give the robot's lease back: {e}");
            }
        }
    }
}

/// Renews this server's leases every [`LEASE_RENEW`], for as long as the
/// state lives (on PostgreSQL), and marks interrupted the sweeps whose
/// server's heartbeat lapsed; a database that does not answer is noted
/// (new trials are refused meanwhile) and tried again.
pub fn spawn_lease_keeper(state: &Arc<AppState>) {
    // One station's file has one server: its leases were taken at
    // registration, and nobody else asks (no write a second for nothing).
    if state.storage.engine() == Engine::Sqlite {
        return;
    }
    let weak = Arc::downgrade(state);
    tokio::spawn(async move {
        let mut tick = tokio::time::interval(LEASE_RENEW);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tick.tick().await;
            let Some(state) = weak.upgrade() else { return };
            let ids: Vec<i64> = state
                .robots
                .lock()
                .expect("robots lock")
                .keys()
                .copied()
                .collect();
            let mut reachable = true;
            for id in ids {
                if let Err(e) = state.renew_lease(id).await {
                    tracing::debug!(robot = id, "lease not renewed: {e}");
                    reachable = false;
                }
            }
            // Any server's sweep whose heartbeat lapsed: its server died.
            match state.storage.interrupt_lapsed_sweeps().await {
                Ok(0) => {}
                Ok(n) => tracing::warn!(
                    "{n} sweep(s) of a server that stopped (heartbeat lapsed): marked interrupted"
                ),
                // The leases say whether the database answers.
                Err(e) => tracing::debug!("lapsed sweeps not looked for: {e}"),
            }
            state.set_database_reachable(reachable);
        }
    });
}

/// Relays to this server's live clients what other servers wrote: the
/// trial starts and ends of sessions whose robot another server drives,
/// and every accepted path and change to a session (this server's too:
/// the handlers leave it to the relay, so that every server tells it the
/// same way).
pub fn spawn_event_relay(state: &Arc<AppState>) {
    let weak = Arc::downgrade(state);
    tokio::spawn(async move {
        let mut last = match weak.upgrade() {
            Some(s) => s.storage.last_event_id().await.unwrap_or(0),
            None => return,
        };
        let mut tick = tokio::time::interval(EVENT_POLL);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tick.tick().await;
            let Some(state) = weak.upgrade() else { return };
            let Ok(events) = state.storage.events_after(last, 500).await else {
                continue;
            };
            for e in events {
                last = last.max(e.id);
                relay(&state, &e).await;
            }
        }
    });
}

async fn relay(state: &AppState, e: &silc_storage::Event) {
    if matches!(e.kind.as_str(), "trial_started" | "trial_ended") {
        return relay_trial(state, e).await;
    }
    if !state.has_live_clients(e.session_id) {
        return;
    }
    let msg = match e.kind.as_str() {
        // Every change to the session, whoever made it where: each client
        // shows the session as it is now (two tabs, one truth).
        "parameters" | "obstacle" | "reset" | "undo" | "trial_discarded" | "demonstration" => {
            Live::Changed {
                kind: e.kind.clone(),
                event: e.id,
            }
        }
        "accept" => {
            let detail: serde_json::Value = serde_json::from_str(&e.detail).unwrap_or_default();
            let Some(version) = detail["version"].as_i64() else {
                return;
            };
            Live::Accepted { version }
        }
        _ => return,
    };
    let _ = state.live(e.session_id).send(Arc::new(msg));
}

/// Another server's trial started or ended: every live client here learns
/// what that robot does (the live view follows the robot), and the
/// session's clients get the trial's start or end. This server tells its
/// own trials as they run.
async fn relay_trial(state: &AppState, e: &silc_storage::Event) {
    if state.live.lock().expect("live lock").is_empty() {
        return;
    }
    let Ok(session) = state.storage.session(e.session_id).await else {
        return;
    };
    if state.drives(session.robot_id) {
        return;
    }
    let detail: serde_json::Value = serde_json::from_str(&e.detail).unwrap_or_default();
    let Some(n) = detail["trial"].as_i64() else {
        return;
    };
    let started = e.kind == "trial_started";
    state.tell_robot(session.robot_id, e.session_id, n, started);
    if !state.has_live_clients(e.session_id) {
        return;
    }
    let msg = if started {
        Live::Started { trial: n }
    } else {
        let Ok(trial) = state.storage.trial(e.session_id, n).await else {
            return;
        };
        let suggest_accept = trial.discarded_at.is_none()
            && silc_learner::suggest_accept(
                trial.kind,
                trial.status,
                trial.mean_abs_force_error_n,
                session.accept_threshold_n,
            );
        Live::Ended {
            trial: Box::new(trial),
            suggest_accept,
        }
    };
    let _ = state.live(e.session_id).send(Arc::new(msg));
}
