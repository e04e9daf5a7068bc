//! The silc server: teaching sessions on robots, kept in SQLite, behind a
//! REST API (`/api/v1`, described by `/api/v1/openapi.json`) and a live
//! WebSocket per session.
//!
//! One module per resource, each with its own `router()`, merged here:
//! [`robots`] (and [`activity`]: what each runs, stopping it), [`sessions`], [`obstacles`], [`trials`], [`samples`],
//! [`accepted`] (profiles and accepted paths), [`export`], [`presets`],
//! [`live`], [`sweeps`], [`openapi`]. Below them: [`state`] (the shared
//! state), [`trial_run`] (a trial from its start to its storage), [`json`]
//! and [`error`] (bodies in, errors out), [`urdf`] (the URDF library).

pub mod accepted;
pub mod accounts;
pub mod activity;
pub mod changes;
mod claim;
pub mod edits;
pub mod error;
pub mod export;
mod field;
pub mod fleet;
pub mod identification;
pub mod json;
pub mod kinds;
pub mod library;
pub mod live;
pub mod login;
pub mod model;
pub mod obstacles;
pub mod openapi;
pub mod page;
mod persist;
pub mod presets;
mod query;
pub mod recordings;
mod relay;
pub mod robots;
pub mod roles;
pub mod samples;
mod schema_passes;
pub mod session_checks;
pub mod sessions;
pub mod state;
pub mod sweeps;
mod throttle;
pub mod trial_pipeline;
pub mod trial_run;
mod trial_store;
pub mod trials;
pub mod tuning;
pub mod tuning_report;
pub mod urdf;
pub mod version;

use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::Router;
use axum::extract::{Request, State};
use axum::http::{Method, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use silc_robot::Pace;
use silc_storage::{Address, Storage};
use tower_http::timeout::TimeoutLayer;

use error::ApiError;
pub use silc_robot::{Registry, RobotRequest};
pub use state::AppState;

/// The largest request body (bytes).
pub const BODY_LIMIT: usize = 1 << 20;
/// The longest a request may take.
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(30);

/// How the server runs.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    pub addr: SocketAddr,
    /// The database: a SQLite file, or a fleet's PostgreSQL.
    pub db: Address,
    /// The teaching cell this server is (`--cell`): its robots are named
    /// `CELL/sim`, `CELL/bridge-1`, …, so that a fleet's servers do not
    /// share them. None: `sim`, `bridge-1`, … (one station).
    pub cell: Option<String>,
    /// Robots to register at start (`--robot`), named after their kind
    /// (`sim`), or numbered where the command line gave an address
    /// (`bridge-1`).
    pub robots: Vec<RobotRequest>,
    /// Required on every state-changing request when set; must be set to
    /// bind anything but loopback.
    pub token: Option<String>,
    /// How fast simulated robots run.
    pub pace: Pace,
    /// How long a trial runs on while the database does not answer
    /// ([`trial_pipeline::STORAGE_OUTAGE_BOUND`] by default).
    pub storage_outage_bound: Duration,
    /// The operator's UI (the built `frontend/dist`), served at `/`.
    pub ui: Option<PathBuf>,
    /// Named URDFs for joint-space exports (`NAME.urdf` files).
    pub urdf_dir: Option<PathBuf>,
    /// The robot kinds it knows ([`kinds::registry`]).
    pub kinds: Registry,
}

/// Why the server cannot start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    #[error(
        "refusing to listen on {0} without a token or accounts: set --token or SILC_TOKEN, or add a user (silc user add NAME --role admin)"
    )]
    NoToken(SocketAddr),
    #[error("{0}")]
    Storage(#[from] silc_storage::StorageError),
    #[error("cannot listen at {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        source: std::io::Error,
    },
    #[error("robot {name}: {message}")]
    Robot { name: String, message: String },
}

/// A started server: where it listens, and how to run it.
pub struct Server {
    pub addr: SocketAddr,
    pub state: Arc<AppState>,
    listener: tokio::net::TcpListener,
    router: Router,
}

impl Server {
    /// Opens the database, registers the robots, binds the address.
    ///
    /// # Errors
    /// No token for a non-loopback address, the database, the address, a robot.
    pub async fn start(config: ServerConfig) -> Result<Self, StartError> {
        let holder = format!(
            "{} (host {}, pid {})",
            config.cell.as_deref().unwrap_or("silc"),
            hostname(),
            std::process::id()
        );
        let storage = Storage::connect(&config.db)
            .await?
            .with_actor(holder.clone());
        if !config.addr.ip().is_loopback() && config.token.is_none() && !storage.any_users().await?
        {
            return Err(StartError::NoToken(config.addr));
        }
        let state = Arc::new(AppState {
            storage,
            robots: Mutex::new(HashMap::new()),
            running: Mutex::new(HashMap::new()),
            live: Mutex::new(HashMap::new()),
            pace: config.pace,
            runtime: tokio::runtime::Handle::current(),
            urdfs: urdf::UrdfLibrary::new(config.urdf_dir.clone()),
            sweep: state::SweepSlot::default(),
            exports: Arc::new(tokio::sync::Semaphore::new(export::EXPORTS_AT_ONCE)),
            token: config.token.clone(),
            kinds: config.kinds.clone(),
            holder,
            cell: config.cell.clone(),
            database_reachable: std::sync::atomic::AtomicBool::new(true),
            storage_outage_bound: config.storage_outage_bound,
            throttle: throttle::Throttle::default(),
            edits: edits::Edits::default(),
        });
        let mut numbered: HashMap<&str, usize> = HashMap::new();
        for request in &config.robots {
            let name = if request.numbered {
                let n = numbered.entry(request.kind.as_str()).or_default();
                *n += 1;
                format!("{}-{n}", request.kind)
            } else {
                request.kind.clone()
            };
            let name = match &config.cell {
                Some(cell) => format!("{cell}/{name}"),
                None => name,
            };
            let refused = |message: String| StartError::Robot {
                name: name.clone(),
                message,
            };
            let kind = state
                .kinds
                .kind(&request.kind, "kind")
                .map_err(|e| refused(e.to_string()))?;
            state
                .register_robot(&name, Arc::clone(kind), request.options.clone(), false)
                .await
                .map_err(|e| refused(e.message))?;
        }
        state.restore_robots().await;
        let listener = tokio::net::TcpListener::bind(config.addr)
            .await
            .map_err(|source| StartError::Bind {
                addr: config.addr,
                source,
            })?;
        let addr = listener.local_addr().map_err(|source| StartError::Bind {
            addr: config.addr,
            source,
        })?;
        let access = Access {
            token: config.token,
            loopback_only: config.addr.ip().is_loopback(),
        };
        fleet::spawn_lease_keeper(&state);
        fleet::spawn_event_relay(&state);
        fleet::spawn_stop_watcher(&state);
        let router = router(Arc::clone(&state), access, config.ui.as_deref());
        Ok(Self {
            addr,
            state,
            listener,
            router,
        })
    }

    /// Serves until `shutdown` completes.
    ///
    /// # Errors
    /// The listener failed.
    pub async fn run(
        self,
        shutdown: impl std::future::Future<Output = ()> + Send + 'static,
    ) -> std::io::Result<()> {
        let served = axum::serve(
            self.listener,
            self.router
                .into_make_service_with_connect_info::<SocketAddr>(),
        )
        .with_graceful_shutdown(shutdown)
        .await;
        self.state.release_leases().await;
        served
    }
}

/// The whole HTTP surface: the API under `/api/v1`, the UI at `/`.
/// Who may use the server: the token, and whether it listens on loopback
/// only (then a request must name a loopback host).
#[derive(Debug, Clone, Default)]
pub struct Access {
    pub token: Option<String>,
    pub loopback_only: bool,
}

pub fn router(state: Arc<AppState>, access: Access, ui: Option<&std::path::Path>) -> Router {
    let api = Router::new()
        .merge(robots::router())
        .merge(activity::router())
        .merge(sessions::router())
        .merge(changes::router())
        .merge(obstacles::router())
        .merge(trials::router())
        .merge(samples::router())
        .merge(accepted::router())
        .merge(library::router())
        .merge(export::router())
        .merge(presets::router())
        .merge(live::router())
        .merge(sweeps::router())
        .merge(tuning::router())
        .merge(identification::router())
        .merge(recordings::router())
        .merge(openapi::router())
        .merge(login::router())
        .route_layer(middleware::from_fn(query::known_query))
        .route_layer(middleware::from_fn(roles::authorize))
        .fallback(|| async { ApiError::not_found("no such route") });
    let ui_service = match ui {
        Some(dir) if dir.join("index.html").is_file() => {
            let index = dir.join("index.html");
            Router::new().fallback_service(
                tower_http::services::ServeDir::new(dir)
                    .fallback(tower_http::services::ServeFile::new(index)),
            )
        }
        other => {
            let shown =
                other.map_or_else(|| "frontend/dist".to_owned(), |d| d.display().to_string());
            Router::new().fallback(move || {
                let shown = shown.clone();
                async move {
                    (
                        StatusCode::NOT_FOUND,
                        [(header::CONTENT_TYPE, "text/plain; charset=utf-8")],
                        format!(
                            "silc's UI is not built ({shown}/index.html is missing). Start with `bash scripts/start.sh`, \
                             or build it: npm --prefix frontend ci && npm --prefix frontend run build. The API is at /api/v1.\n"
                        ),
                    )
                }
            })
        }
    };
    // A path under /api that is no route of this version is the API's 404
    // (JSON), not the UI's page (a script asking /api/v2/… got HTML, 200).
    let no_route = || async { ApiError::not_found("no such route: this server's API is /api/v1") };
    Router::new()
        .nest("/api/v1", api)
        .route("/api", axum::routing::any(no_route))
        .route("/api/", axum::routing::any(no_route))
        .route("/api/{*rest}", axum::routing::any(no_route))
        .merge(ui_service)
        .layer(middleware::from_fn_with_state(
            Arc::new(Gate {
                access,
                state: Arc::clone(&state),
            }),
            auth,
        ))
        .layer(axum::extract::DefaultBodyLimit::max(BODY_LIMIT))
        .layer(TimeoutLayer::with_status_code(
            StatusCode::REQUEST_TIMEOUT,
            REQUEST_TIMEOUT,
        ))
        .with_state(state)
}

/// What the gate needs: who may use the server, and its state (the
/// accounts).
struct Gate {
    access: Access,
    state: Arc<AppState>,
}

/// The API's gate: loopback hosts only where the server listens there, no
/// change from a page of another origin, JSON bodies only, and who the
/// request is ([`login::principal`]: the server's token, a person's token
/// or login, or anyone on an open station), put in the request for the
/// role's check ([`roles::authorize`]) and the audit (every event the
/// request records names the person).
async fn auth(State(gate): State<Arc<Gate>>, req: Request, next: Next) -> Response {
    let api = req.uri().path().starts_with("/api/");
    harden(check(&gate, req, next).await, api)
}

/// What every answer says to the browser: never framed by another page
/// (a page of another site cannot overlay this one and steer a click on
/// Start), its type taken as sent, and the API's answers (sessions,
/// samples, exports) not kept in a shared tablet's cache.
fn harden(mut response: Response, api: bool) -> Response {
    use axum::http::HeaderValue;
    let h = response.headers_mut();
    h.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static("frame-ancestors 'none'"),
    );
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    if api && !h.contains_key(header::CACHE_CONTROL) {
        h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    }
    response
}

/// The gate's checks, in order (see [`auth`]).
async fn check(gate: &Gate, mut req: Request, next: Next) -> Response {
    let access = &gate.access;
    if access.loopback_only && !loopback_host(req.headers()) {
        // A name that resolves here by DNS rebinding is not this server's.
        return ApiError::new(
            StatusCode::MISDIRECTED_REQUEST,
            "host",
            "this server listens on loopback: address it as localhost, 127.0.0.1 or [::1]",
        )
        .into_response();
    }
    let changes = !matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS);
    let upgrade = req.headers().contains_key(header::UPGRADE);
    if (changes || upgrade) && !same_origin(req.headers()) {
        return ApiError::new(
            StatusCode::FORBIDDEN,
            "cross_origin",
            "a page of another origin may not change anything here or open the live stream",
        )
        .into_response();
    }
    let api = req.uri().path().starts_with("/api/");
    // A body the API gets is JSON, on every route (those that take none
    // too): the bodies a page of any origin may send without asking first
    // (text/plain, forms) are refused before any route sees them. But a
    // stop, which reads none: it is taken whatever comes with it (its
    // origin checked above).
    let stop = api && req.uri().path().ends_with("/stop");
    if api && changes && !stop && has_body(req.headers()) && !error::is_json(req.headers()) {
        return ApiError::new(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "unsupported_media_type",
            "send the body as Content-Type: application/json",
        )
        .into_response();
    }
    let addr = req
        .extensions()
        .get::<axum::extract::ConnectInfo<SocketAddr>>()
        .map(|c| c.0.ip());
    req.extensions_mut().insert(login::ClientAddr(addr));
    // Every request of the API says who it is (reads and the live stream
    // too) but the login itself; the UI's files (which show the login) go
    // without.
    if !api || req.uri().path() == login::LOGIN_PATH {
        let response = next.run(req).await;
        return if api {
            json_error(response).await
        } else {
            response
        };
    }
    let principal =
        match login::principal(&gate.state, access.token.as_deref(), req.headers()).await {
            Ok(p) => p,
            Err(e) => return json_error(e.into_response()).await,
        };
    let person = principal.name.clone();
    req.extensions_mut().insert(principal);
    json_error(silc_storage::as_person(person, next.run(req)).await).await
}

/// Whether a request carries a body (a length above zero, or chunked).
fn has_body(headers: &axum::http::HeaderMap) -> bool {
    headers.contains_key(header::TRANSFER_ENCODING)
        || headers
            .get(header::CONTENT_LENGTH)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.trim().parse::<u64>().ok())
            .is_some_and(|n| n > 0)
}

/// Whether the request's `Host` names this machine's loopback (or is
/// absent: HTTP/1.0 clients).
fn loopback_host(headers: &axum::http::HeaderMap) -> bool {
    let Some(host) = headers.get(header::HOST) else {
        return true;
    };
    let Ok(host) = host.to_str() else {
        return false;
    };
    let name = match host.strip_prefix('[') {
        Some(v6) => v6.split(']').next().unwrap_or(""),
        None => host.rsplit_once(':').map_or(host, |(n, _)| n),
    };
    name.eq_ignore_ascii_case("localhost")
        || name
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

/// Whether a request comes from a page of this server's own origin, or not
/// from a page at all (no `Origin`: a script, curl). Browsers send `Origin`
/// with every cross-origin request that changes state and with every
/// WebSocket handshake, so a page elsewhere cannot drive the robot through
/// the operator's browser.
fn same_origin(headers: &axum::http::HeaderMap) -> bool {
    let Some(origin) = headers.get(header::ORIGIN) else {
        return true;
    };
    let (Ok(origin), Some(host)) = (
        origin.to_str(),
        headers.get(header::HOST).and_then(|h| h.to_str().ok()),
    ) else {
        return false;
    };
    let authority = origin
        .strip_prefix("http://")
        .or_else(|| origin.strip_prefix("https://"));
    authority.is_some_and(|a| a.eq_ignore_ascii_case(host))
}

/// Every error the API answers is in the one JSON shape, also those that
/// axum or tower answer before a handler runs (a path segment that does not
/// parse, 405, a WebSocket route asked without the upgrade, the body
/// limit's 413): their plain text becomes the message; the other headers
/// (`Allow`) stay.
async fn json_error(response: Response) -> Response {
    let status = response.status();
    let json = response
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|c| c.to_str().ok())
        .is_some_and(|c| c.starts_with("application/json"));
    if json || !(status.is_client_error() || status.is_server_error()) {
        return response;
    }
    let (mut parts, body) = response.into_parts();
    let text = axum::body::to_bytes(body, 2048).await.unwrap_or_default();
    let text = String::from_utf8_lossy(&text).trim().to_owned();
    let (code, message) = match status {
        StatusCode::PAYLOAD_TOO_LARGE => {
            ("too_large", format!("the body is over {BODY_LIMIT} bytes"))
        }
        StatusCode::METHOD_NOT_ALLOWED => (
            "method_not_allowed",
            "this route does not take that method (see the Allow header)".to_owned(),
        ),
        s if s.is_server_error() => ("internal", "internal error".to_owned()),
        s => (
            match s {
                StatusCode::BAD_REQUEST => "bad_request",
                StatusCode::NOT_FOUND => "not_found",
                StatusCode::REQUEST_TIMEOUT => "timeout",
                StatusCode::UNSUPPORTED_MEDIA_TYPE => "unsupported_media_type",
                StatusCode::UPGRADE_REQUIRED => "upgrade_required",
                _ => "error",
            },
            if text.is_empty() {
                s.canonical_reason().unwrap_or("error").to_owned()
            } else {
                text
            },
        ),
    };
    parts.headers.remove(header::CONTENT_TYPE);
    parts.headers.remove(header::CONTENT_LENGTH);
    let mut answer = ApiError::new(status, code, message).into_response();
    for (name, value) in &parts.headers {
        answer.headers_mut().insert(name.clone(), value.clone());
    }
    answer
}

/// This machine's name, for the leases (who drives a robot).
fn hostname() -> String {
    std::fs::read_to_string("/etc/hostname")
        .ok()
        .map(|h| h.trim().to_owned())
        .filter(|h| !h.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "localhost".into())
}
