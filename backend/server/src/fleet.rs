//! Several servers on one database (a fleet of teaching cells): each robot
//! is driven by the one server holding its lease, renewed every second
//! while the server lives ([`LEASE_RENEW`]) and valid for [`LEASE_TTL`];
//! what other servers do reaches this server's live clients by polling the
//! session events ([`EVENT_POLL`]): their trial starts and ends, and every
//! accepted path. A trial is stopped from any station: a server that does
//! not drive its robot asks through the database, and the server that does
//! looks for such requests every [`STOP_POLL`] while it runs a trial.

use std::sync::Arc;
use std::time::Duration;

use silc_storage::{Engine, Lease, StopRequest};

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
/// How often a server running a trial looks for requests to stop it made
/// at other stations: a stop from another cell holds the robot within this,
/// the database's answer and a control tick.
pub const STOP_POLL: Duration = Duration::from_millis(50);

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

    /// Asks the server driving the robot of session `session_id` to stop
    /// its trial `n`, through the database: a person at this station
    /// stopping a trial another server drives.
    ///
    /// # Errors
    /// No such trial, 409 `not_running` where it does not run, the
    /// database.
    pub async fn request_remote_stop(
        &self,
        session_id: i64,
        n: i64,
    ) -> Result<StopRequest, crate::error::ApiError> {
        let request = self
            .storage
            .request_stop(
                session_id,
                n,
                silc_storage::person()
                    .as_deref()
                    .unwrap_or(crate::roles::ANONYMOUS_OPERATOR),
                self.station(),
            )
            .await?;
        tracing::info!(
            session = session_id,
            trial = n,
            robot = request.robot_id,
            "stop asked of the server driving the robot (through the database)"
        );
        Ok(request)
    }

    /// Gives every lease back (a clean stop).
    pub async fn release_leases(&self) {
        let ids = self.robot_ids();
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
    every(state, LEASE_RENEW, |state| async move {
        let ids = state.robot_ids();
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
    });
}

/// Runs `work` every `period` (a late turn delays the next), for as long
/// as the state lives.
fn every<F, Fut>(state: &Arc<AppState>, period: Duration, work: F)
where
    F: Fn(Arc<AppState>) -> Fut + Send + 'static,
    Fut: std::future::Future<Output = ()> + Send,
{
    let weak = Arc::downgrade(state);
    tokio::spawn(async move {
        let mut tick = tokio::time::interval(period);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tick.tick().await;
            let Some(state) = weak.upgrade() else { return };
            work(state).await;
        }
    });
}

/// Looks every [`STOP_POLL`], while this server runs a trial (on
/// PostgreSQL), for requests made at other stations to stop it, and acts
/// on them: the robot holds at its next tick and the trial ends `stopped by
/// {who} at {station}`. One station's file has one server: it stops its
/// trials itself.
pub fn spawn_stop_watcher(state: &Arc<AppState>) {
    if state.storage.engine() == Engine::Sqlite {
        return;
    }
    every(state, STOP_POLL, |state| async move {
        let robots = state.running_robot_ids();
        if robots.is_empty() {
            return;
        }
        match state.storage.pending_stops(&robots).await {
            Ok(requests) => {
                for r in &requests {
                    act_on_stop(&state, r).await;
                }
            }
            Err(e) => tracing::debug!("stop requests not looked for: {e}"),
        }
    });
}

/// Stops the trial a request names if it runs here, and settles the
/// request (again, where the database missed the first answer). A request
/// for a trial not yet numbered here waits for the next look.
async fn act_on_stop(state: &AppState, r: &StopRequest) {
    let by = format!("{} at {}", r.by_whom, r.station);
    if !state.stop_for(r.robot_id, r.session_id, r.trial, by) {
        return;
    }
    tracing::warn!(
        robot = r.robot_id,
        session = r.session_id,
        trial = r.trial,
        "stopped by {} at {} (asked at {})",
        r.by_whom,
        r.station,
        r.requested_at
    );
    if let Err(e) = state.storage.settle_stop(r.id, "stopped").await {
        tracing::debug!("stop request {} not settled yet: {e}", r.id);
    }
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
        let mut watched = crate::relay::Watched::default();
        let mut tick = tokio::time::interval(EVENT_POLL);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tick.tick().await;
            let Some(state) = weak.upgrade() else { return };
            let Ok(events) = state.storage.events_after(last, 500).await else {
                continue;
            };
            // The samples stored so far of the trials followed: before the
            // events, so that an end among them comes after its samples.
            watched.poll(&state).await;
            for e in events {
                last = last.max(e.id);
                relay(&state, &e, &mut watched).await;
            }
        }
    });
}

async fn relay(state: &AppState, e: &silc_storage::Event, watched: &mut crate::relay::Watched) {
    if matches!(e.kind.as_str(), "trial_started" | "trial_ended") {
        return relay_trial(state, e, watched).await;
    }
    if !state.has_live_clients(e.session_id) {
        return;
    }
    let msg = match e.kind.as_str() {
        // Every change to the session, whoever made it where: each client
        // shows the session as it is now (two tabs, one truth).
        "parameters" | "obstacle" | "reset" | "undo" | "trial_discarded" | "demonstration"
        | "tuning" => Live::Changed {
            kind: e.kind.clone(),
            event: e.id,
        },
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
/// session's clients get the trial's start, its samples as its server
/// stores them ([`crate::relay`]) and its end. This server tells its own
/// trials as they run.
async fn relay_trial(
    state: &AppState,
    e: &silc_storage::Event,
    watched: &mut crate::relay::Watched,
) {
    let started = e.kind == "trial_started";
    let detail: serde_json::Value = serde_json::from_str(&e.detail).unwrap_or_default();
    let Some(n) = detail["trial"].as_i64() else {
        return;
    };
    if !started {
        watched.end(e.session_id, n);
    }
    // A start is followed (its samples) even with nobody watching yet.
    if !started && state.live.lock().expect("live lock").is_empty() {
        return;
    }
    let Ok(session) = state.storage.session(e.session_id).await else {
        return;
    };
    if state.drives(session.robot_id) {
        return;
    }
    state.tell_robot(session.robot_id, e.session_id, n, started);
    if started {
        watched.start(state, e.session_id, n).await;
        if state.has_live_clients(e.session_id)
            && let Ok(trial) = state.storage.trial(e.session_id, n).await
        {
            let _ = state.live(e.session_id).send(Arc::new(Live::Started {
                trial: n,
                kind: trial.kind,
            }));
        }
        return;
    }
    if !state.has_live_clients(e.session_id) {
        return;
    }
    let msg = {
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
