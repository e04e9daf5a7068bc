//! `GET /api/v1/sessions/{id}/live`: a WebSocket with the session's trials
//! as they happen, decimated to the rate the client asks for; and, for a
//! simulated robot, the operator's hand pushing it.

use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade, close_code};
use axum::extract::{Path, Query, State};
use axum::response::Response;
use serde::{Deserialize, Serialize};
use tokio::sync::broadcast::error::RecvError;

use silc_learner::TrialSample;

use crate::error::ApiError;
use crate::state::{AppState, Live};
use crate::trials::trial_out;

/// A client message may be at most this long (bytes): a longer one is
/// answered with a close frame 1009 (too big).
pub const MAX_MESSAGE: usize = 4096;
/// A message or frame longer than this is not even read: the connection is
/// dropped (no close frame), its bytes never buffered.
const MAX_READ: usize = 16 * MAX_MESSAGE;
/// At most this many pushes per second per connection.
const PUSHES_PER_SECOND: u32 = 200;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiveQuery {
    /// Samples per second to send (default 100; at most the robot's rate).
    pub rate_hz: Option<f64>,
}

/// A message of the live stream, client to server.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum LiveClientMessage {
    /// Push the simulated robot: force per normal axis (N), held for 250 ms.
    Push {
        /// One or two forces (N), finite; clamped to the session's force limit.
        #[schema(min_items = 1, max_items = 2)]
        force_n: Vec<f64>,
        /// `add` (on top of the simulated teacher, default) or `replace`.
        #[serde(default)]
        #[schema(pattern = "^(add|replace)$")]
        mode: Option<String>,
    },
}

/// A message of the live stream, server to client (JSON text, its `type`
/// saying which).
#[derive(Debug, Serialize, utoipa::ToSchema)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum LiveMessage {
    /// A trial of the session started: its number and kind (`learning`,
    /// `demonstration`, `identification`).
    TrialStarted {
        trial: i64,
        kind: silc_learner::TrialKind,
    },
    /// A batch of the trial's samples, at the rate the client asked for (a
    /// trial another server of the fleet drives: at most 100 a second of
    /// trial time, read from the batches it stores, about half a second
    /// behind the robot).
    Samples {
        trial: i64,
        /// When the batch left the control loop (ms since the Unix epoch);
        /// of another server's trial, when this server read it.
        sent_unix_ms: f64,
        #[schema(value_type = Vec<crate::samples::Sample>)]
        samples: Vec<TrialSample>,
    },
    /// A trial ended: as `GET …/trials/{n}` answers it.
    TrialEnded { trial: Box<crate::trials::TrialOut> },
    /// A sweep of the session runs (`running`, `completed`, `failed`).
    Sweep {
        sweep: i64,
        status: String,
        progress: f64,
    },
    /// An export of one of the session's accepted paths is computed
    /// (`running`, `done`, `failed`).
    Export {
        accepted_path: i64,
        status: String,
        progress: f64,
    },
    /// A path of the session was accepted.
    Accepted { version: i64 },
    /// The session changed (by any client, on any server of the fleet):
    /// read it again.
    Changed { kind: String, event: i64 },
    /// Any robot of the server (or the fleet) started or ended a trial.
    Robot {
        robot_id: i64,
        session_id: i64,
        trial: i64,
        running: bool,
    },
    /// The client fell behind: `dropped` messages lost, the samples between
    /// `after_t_s` and `before_t_s` (the robot's clock) in the stored trial.
    Lagged {
        dropped: u64,
        trial: i64,
        after_t_s: Option<f64>,
        before_t_s: f64,
        missed_samples: Option<f64>,
        samples_url: String,
    },
    /// A client message refused, in the API's error shape.
    Error { error: crate::error::ErrorDetail },
}

impl LiveMessage {
    /// As JSON text.
    pub fn text(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }
}

/// The live stream of a session.
///
/// Server messages (JSON text): `{"type": "trial_started", "trial": n,
/// "kind": "learning"|"demonstration"|"identification"}`,
/// `{"type": "samples", "trial": n, "sent_unix_ms": when the batch left the
/// control loop, "samples": [Sample, …]}` (of a trial another server of the
/// fleet drives: relayed from the database, at most 100 a second) (the `Sample` schema: `t_s`,
/// `s_m`, `speed_m_s`, `x_m`, `x2_m`, `v_m_s`, `v2_m_s`, `f_n`, `f2_n`,
/// `reference_m`, `reference2_m`, the names of the samples route),
/// `{"type": "trial_ended", "trial": {…as GET trials/{n}…}}`, `{"type":
/// "sweep", "sweep": id, "status": "running"|"completed"|"failed",
/// "progress": 0–1}` while a sweep of the session runs, the same with
/// `"type": "export", "accepted_path": id` (`running`, `done`, `failed`)
/// while an export of its accepted paths is computed, `{"type":
/// "changed", "kind": k, "event": id}` within about 250 ms of any change
/// to the session (its parameters, obstacles, a discard, a reset, an undo,
/// a demonstration kept; by any client, on any server of the fleet: read
/// it again), `{"type": "robot",
/// "robot_id": r, "session_id": s, "trial": n, "running": true|false}`
/// when any robot of the server (or, in a fleet, of another server) starts
/// or ends a trial, whatever session this stream is of (the live view
/// follows the robot: a page showing another session learns its robot is
/// busy, and where), `{"type":
/// "lagged", "dropped": k, "trial": n, "after_t_s": t0, "before_t_s": t1,
/// "missed_samples": m, "samples_url": "…/trials/{n}/samples"}` before the
/// next batch of a client that fell behind (k messages lost; the samples
/// between t0 and t1 on the robot's clock are in the stored trial: fetch
/// them there), `{"type": "error", "error": {"code", "message", "field"}}`
/// (the API's error shape) for a refused client message (`not_running`: a
/// push after the trial's end). No sample is dropped for a client that
/// keeps up, or for a trial without clients. Client messages: `{"type": "push",
/// "force_n": [f], "mode": "add"|"replace"}` (simulated robots only).
#[utoipa::path(get, path = "/api/v1/sessions/{id}/live", params(("id" = i64, Path), ("rate_hz" = Option<f64>, Query)),
    responses((status = 101, description = "WebSocket"), (status = 404, body = crate::error::ErrorBody), (status = 422, body = crate::error::ErrorBody), (status = 426, description = "not a WebSocket request", body = crate::error::ErrorBody)))]
pub async fn live(
    State(state): State<Arc<AppState>>,
    Path(id): Path<i64>,
    q: Result<Query<LiveQuery>, axum::extract::rejection::QueryRejection>,
    ws: Result<WebSocketUpgrade, axum::extract::ws::rejection::WebSocketUpgradeRejection>,
    axum::Extension(principal): axum::Extension<crate::roles::Principal>,
    headers: axum::http::HeaderMap,
) -> Result<Response, ApiError> {
    let Query(q) = q.map_err(|e| ApiError::from_query(&e))?;
    // A plain GET (no Upgrade, no key): the stream is a WebSocket, 426
    // as the document says, whichever header is missing.
    let ws = ws.map_err(|e| {
        ApiError::new(
            axum::http::StatusCode::UPGRADE_REQUIRED,
            "upgrade_required",
            format!(
                "the live stream is a WebSocket: connect with `Upgrade: websocket` ({})",
                e.body_text()
            ),
        )
    })?;
    let who = Who::of(principal, &headers);
    let session = state.storage.session(id).await?;
    let rate = q.rate_hz.unwrap_or(100.0);
    if !(rate.is_finite() && rate > 0.0 && rate <= 100_000.0) {
        return Err(ApiError::invalid("rate_hz", "must be in (0, 100000]"));
    }
    let rx = state.live(id).subscribe();
    let threshold = session.accept_threshold_n;
    Ok(ws
        .max_message_size(MAX_READ)
        .max_frame_size(MAX_READ)
        .on_upgrade(move |socket| run(socket, state, id, (rate, threshold), who, rx)))
}

/// How often a stream opened by a person's login or token asks whether it
/// still holds (disabled, logged out, revoked: the stream ends).
const LOGIN_RECHECK: Duration = Duration::from_secs(2);

/// Who opened a stream: whether they may push, and the login or token to
/// check again while it lasts.
struct Who {
    /// Why a push is refused (watching is a viewer's, pushing an
    /// operator's).
    refused_push: Option<String>,
    /// The credentials a person opened it with, and their name.
    person: Option<(axum::http::HeaderMap, Option<String>)>,
}

impl Who {
    fn of(principal: crate::roles::Principal, headers: &axum::http::HeaderMap) -> Self {
        use crate::roles::Via;
        let refused_push = principal
            .require(crate::roles::Role::Operator, "pushing the robot")
            .err()
            .map(|e| e.message);
        let person = matches!(principal.via, Via::Login | Via::UserToken).then(|| {
            let mut kept = axum::http::HeaderMap::new();
            for name in [
                axum::http::header::AUTHORIZATION,
                axum::http::header::COOKIE,
            ] {
                for v in headers.get_all(&name) {
                    kept.append(name.clone(), v.clone());
                }
            }
            (kept, principal.name)
        });
        Self {
            refused_push,
            person,
        }
    }

    /// Why the stream must end now, if it must: the person's login or
    /// token no longer holds (a database that does not answer ends
    /// nothing).
    async fn ended(&self, state: &AppState) -> Option<String> {
        let (headers, name) = self.person.as_ref()?;
        match crate::login::principal(state, state.token.as_deref(), headers).await {
            Ok(p) if &p.name == name => None,
            Err(e) if e.status == axum::http::StatusCode::SERVICE_UNAVAILABLE => None,
            Ok(_) => Some("the login changed: open the live view again".into()),
            Err(e) => Some(e.message),
        }
    }
}

async fn run(
    mut socket: WebSocket,
    state: Arc<AppState>,
    session_id: i64,
    (rate_hz, threshold): (f64, f64),
    who: Who,
    mut rx: tokio::sync::broadcast::Receiver<Arc<Live>>,
) {
    let mut follower = Follower {
        session_id,
        every: 1.0 / rate_hz,
        threshold,
        next_t: f64::NEG_INFINITY,
        last_sent: None,
        lagged: None,
    };
    let mut pushes = 0u32;
    let mut window = Instant::now();
    let mut recheck = tokio::time::interval(LOGIN_RECHECK);
    recheck.tick().await;
    // A message taken from the stream while gathering sample batches.
    let mut pending: Option<Result<Arc<Live>, RecvError>> = None;
    loop {
        tokio::select! {
            msg = next_message(&mut pending, &mut rx) => {
                let texts = match msg {
                    Ok(m) => follower.texts(&m, &mut rx, &mut pending),
                    Err(RecvError::Lagged(n)) => {
                        // Said with the next batch, which shows what was missed.
                        *follower.lagged.get_or_insert(0) += n;
                        continue;
                    }
                    Err(RecvError::Closed) => return,
                };
                for text in texts {
                    // A client that cannot take it within a second is dropped.
                    match tokio::time::timeout(Duration::from_secs(1), socket.send(Message::Text(text.into()))).await {
                        Ok(Ok(())) => {}
                        _ => return,
                    }
                }
            }
            _ = recheck.tick(), if who.person.is_some() => {
                if let Some(why) = who.ended(&state).await {
                    let _ = socket.send(Message::Text(error_message("unauthorized", None, &why).into())).await;
                    let _ = socket.send(Message::Close(None)).await;
                    return;
                }
            }
            incoming = socket.recv() => {
                let Some(Ok(msg)) = incoming else { return };
                let len = match &msg {
                    Message::Text(t) => t.len(),
                    Message::Binary(b) => b.len(),
                    _ => 0,
                };
                if len > MAX_MESSAGE {
                    let _ = socket.send(Message::Close(Some(CloseFrame {
                        code: close_code::SIZE,
                        reason: format!("a message is at most {MAX_MESSAGE} bytes, this one {len}").into(),
                    }))).await;
                    return;
                }
                let reply = match msg {
                    Message::Text(t) => {
                        if window.elapsed() >= Duration::from_secs(1) {
                            window = Instant::now();
                            pushes = 0;
                        }
                        pushes += 1;
                        if pushes > PUSHES_PER_SECOND {
                            Some(error_message("rate_limited", None, &format!("at most {PUSHES_PER_SECOND} pushes a second")))
                        } else {
                            handle(&state, session_id, t.as_str(), who.refused_push.as_deref()).err()
                        }
                    }
                    Message::Binary(_) => Some(error_message("invalid", None, "send JSON text")),
                    Message::Close(_) => return,
                    _ => None,
                };
                if let Some(r) = reply
                    && socket.send(Message::Text(r.into())).await.is_err()
                {
                    return;
                }
            }
        }
    }
}

/// One client's view of the stream: the rate it asked for, the last sample
/// it was sent (its trial and time), and the messages it missed since.
struct Follower {
    session_id: i64,
    /// The spacing of the samples it asked for (s).
    every: f64,
    threshold: f64,
    /// The robot's time from which the next sample is sent.
    next_t: f64,
    last_sent: Option<(i64, f64)>,
    lagged: Option<u64>,
}

impl Follower {
    /// What the client is sent for `m`: nothing (no sample due), one
    /// message, or after a lag what it missed first.
    fn texts(
        &mut self,
        m: &Live,
        rx: &mut tokio::sync::broadcast::Receiver<Arc<Live>>,
        pending: &mut Option<Result<Arc<Live>, RecvError>>,
    ) -> Vec<String> {
        let message = match m {
            Live::Started { trial, kind } => {
                self.next_t = f64::NEG_INFINITY;
                self.last_sent = None;
                LiveMessage::TrialStarted {
                    trial: *trial,
                    kind: *kind,
                }
            }
            Live::Samples {
                trial,
                samples,
                full_rate,
                sent_unix_ms,
            } => {
                // What else waits of this trial goes in the same message.
                let batches = coalesce(rx, pending, *trial, samples);
                return if batches.len() == 1 {
                    self.samples(*trial, samples, Some(full_rate), *sent_unix_ms)
                } else {
                    let merged: Vec<TrialSample> =
                        batches.iter().flat_map(|b| b.iter().copied()).collect();
                    self.samples(*trial, &merged, None, *sent_unix_ms)
                };
            }
            Live::Ended { trial, .. } => LiveMessage::TrialEnded {
                trial: Box::new(trial_out((**trial).clone(), self.threshold)),
            },
            Live::Sweep {
                sweep,
                status,
                progress,
            } => LiveMessage::Sweep {
                sweep: *sweep,
                status: (*status).to_owned(),
                progress: *progress,
            },
            Live::Accepted { version } => LiveMessage::Accepted { version: *version },
            Live::Changed { kind, event } => LiveMessage::Changed {
                kind: kind.to_string(),
                event: *event,
            },
            Live::Robot {
                robot_id,
                session_id,
                trial,
                running,
            } => LiveMessage::Robot {
                robot_id: *robot_id,
                session_id: *session_id,
                trial: *trial,
                running: *running,
            },
            Live::Export {
                accepted_path,
                status,
                progress,
            } => LiveMessage::Export {
                accepted_path: *accepted_path,
                status: (*status).to_owned(),
                progress: *progress,
            },
        };
        let text = message.text();
        vec![text]
    }

    /// A batch of `trial`'s samples at the client's rate (every sample: the
    /// message shared by every client at full rate, `cache`), told first
    /// what it missed after a lag.
    fn samples(
        &mut self,
        trial: i64,
        samples: &[TrialSample],
        cache: Option<&std::sync::OnceLock<Arc<str>>>,
        sent_unix_ms: f64,
    ) -> Vec<String> {
        let Some(last) = samples.last() else {
            return Vec::new();
        };
        let first = samples[0].t_s;
        let spacing = if samples.len() > 1 {
            (last.t_s - first) / (samples.len() - 1) as f64
        } else {
            f64::INFINITY
        };
        let mut out = Vec::with_capacity(2);
        if let Some(dropped) = self.lagged.take() {
            let after = self.last_sent.filter(|(t, _)| *t == trial).map(|(_, t)| t);
            let spacing = if spacing.is_finite() {
                self.every.max(spacing)
            } else {
                self.every
            };
            out.push(lagged_message(
                self.session_id,
                trial,
                dropped,
                after,
                &samples[0],
                spacing,
            ));
        }
        self.last_sent = Some((trial, last.t_s));
        if self.every <= spacing + 1e-12 && first + 1e-9 >= self.next_t {
            // Every sample: the shared message, where it is one batch.
            self.next_t = last.t_s + self.every;
            out.push(match cache {
                Some(c) => c
                    .get_or_init(|| samples_message(trial, sent_unix_ms, samples.iter()).into())
                    .to_string(),
                None => samples_message(trial, sent_unix_ms, samples.iter()),
            });
            return out;
        }
        let every = self.every;
        let next_t = &mut self.next_t;
        let picked: Vec<_> = samples
            .iter()
            .filter(|s| {
                if s.t_s + 1e-9 >= *next_t {
                    *next_t = s.t_s + every;
                    true
                } else {
                    false
                }
            })
            .collect();
        if !picked.is_empty() {
            out.push(samples_message(trial, sent_unix_ms, picked.into_iter()));
        }
        out
    }
}

/// The most samples one message gathers.
const COALESCE_SAMPLES: usize = 5000;

/// The next message: one taken aside while gathering batches, else the
/// stream's next.
async fn next_message(
    pending: &mut Option<Result<Arc<Live>, RecvError>>,
    rx: &mut tokio::sync::broadcast::Receiver<Arc<Live>>,
) -> Result<Arc<Live>, RecvError> {
    match pending.take() {
        Some(m) => m,
        None => rx.recv().await,
    }
}

/// `first` and the batches of `trial` already waiting behind it (up to
/// [`COALESCE_SAMPLES`]): a client a little behind catches up in one
/// message instead of one per 10 ms batch, so a fast reader keeps up with a
/// simulation at full speed. A message of another kind, or a lag, is kept
/// in `pending` for the next turn.
fn coalesce(
    rx: &mut tokio::sync::broadcast::Receiver<Arc<Live>>,
    pending: &mut Option<Result<Arc<Live>, RecvError>>,
    trial: i64,
    first: &Arc<Vec<TrialSample>>,
) -> Vec<Arc<Vec<TrialSample>>> {
    use tokio::sync::broadcast::error::TryRecvError;
    let mut batches = vec![Arc::clone(first)];
    let mut count = first.len();
    while count < COALESCE_SAMPLES && pending.is_none() {
        match rx.try_recv() {
            Ok(m) => match &*m {
                Live::Samples {
                    trial: t, samples, ..
                } if *t == trial => {
                    count += samples.len();
                    batches.push(Arc::clone(samples));
                }
                _ => *pending = Some(Ok(m)),
            },
            Err(TryRecvError::Lagged(n)) => *pending = Some(Err(RecvError::Lagged(n))),
            Err(_) => break,
        }
    }
    batches
}

/// An error on the stream, in the API's one shape: `{"type": "error",
/// "error": {"code", "message", "field"}}`.
fn error_message(code: &str, field: Option<&str>, message: &str) -> String {
    LiveMessage::Error {
        error: crate::error::ErrorDetail {
            code: code.to_owned(),
            message: message.to_owned(),
            field: field.map(str::to_owned),
            points_s_m: None,
        },
    }
    .text()
}

/// What a client that fell behind is told, at the next batch it gets: how
/// many messages it missed, which samples (by time on the robot's clock,
/// and about how many) and where to fetch them.
fn lagged_message(
    session_id: i64,
    trial: i64,
    dropped: u64,
    after_t_s: Option<f64>,
    first: &TrialSample,
    spacing_s: f64,
) -> String {
    let missed = after_t_s.map(|a| {
        let gap = first.t_s - a;
        if spacing_s.is_finite() && spacing_s > 0.0 {
            (gap / spacing_s).round().max(1.0) - 1.0
        } else {
            0.0
        }
    });
    LiveMessage::Lagged {
        dropped,
        trial,
        after_t_s,
        before_t_s: first.t_s,
        missed_samples: missed,
        samples_url: format!("/api/v1/sessions/{session_id}/trials/{trial}/samples"),
    }
    .text()
}

/// A `samples` message: each sample with the fields of
/// [`TrialSample::COLUMNS`], the names the samples route and storage use.
fn samples_message<'a>(
    trial: i64,
    sent_unix_ms: f64,
    samples: impl Iterator<Item = &'a TrialSample>,
) -> String {
    LiveMessage::Samples {
        trial,
        sent_unix_ms,
        samples: samples.copied().collect(),
    }
    .text()
}

/// Applies one client message, or says why not (`refused`: why this
/// client may not push, said once its message is read as a push).
fn handle(
    state: &AppState,
    session_id: i64,
    text: &str,
    refused: Option<&str>,
) -> Result<(), String> {
    let err =
        |code: &str, field: Option<&str>, message: String| error_message(code, field, &message);
    let msg: LiveClientMessage = crate::error::parse(text.as_bytes())
        .map_err(|e| err(e.code, e.field.as_deref(), e.message))?;
    let LiveClientMessage::Push { force_n, mode } = msg;
    let replace = match mode.as_deref() {
        None | Some("add") => false,
        Some("replace") => true,
        Some(other) => {
            return Err(err(
                "invalid",
                Some("mode"),
                format!("{other:?} is neither add nor replace"),
            ));
        }
    };
    if force_n.is_empty() || force_n.len() > silc_robot::MAX_AXES {
        return Err(err(
            "invalid",
            Some("force_n"),
            "one or two forces (N), one per normal axis".into(),
        ));
    }
    if force_n.iter().any(|f| !f.is_finite()) {
        return Err(err(
            "invalid",
            Some("force_n"),
            "forces must be finite".into(),
        ));
    }
    if let Some(why) = refused {
        return Err(err("forbidden", None, why.to_owned()));
    }
    let running = state.running.lock().expect("running lock");
    let Some(r) = running.values().find(|r| r.session_id == session_id) else {
        // A push that outlasts its trial: the client lets go quietly.
        return Err(err(
            "not_running",
            None,
            "no trial is running on this session".into(),
        ));
    };
    let Some(hand) = &r.hand else {
        return Err(err(
            "refused",
            None,
            "a real robot cannot be pushed from the browser".into(),
        ));
    };
    // Clamp to the force limit, keeping the direction.
    // hypot: no overflow for huge (finite) pushes.
    let norm = force_n.iter().fold(0.0_f64, |a, &f| a.hypot(f));
    let k = if norm > r.force_limit_n {
        r.force_limit_n / norm
    } else {
        1.0
    };
    let mut f = [0.0; silc_robot::MAX_AXES];
    for (o, v) in f.iter_mut().zip(&force_n) {
        // Scaling can round an ulp past the limit: clamp too.
        *o = (v * k).clamp(-r.force_limit_n, r.force_limit_n);
    }
    hand.push(f, replace);
    Ok(())
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    axum::Router::new().route("/sessions/{id}/live", axum::routing::get(live))
}
