//! The silc server: teaching sessions on robots, kept in SQLite, behind a
//! REST API (`/api/v1`, described by `/api/v1/openapi.json`) and a live
//! WebSocket per session.

pub mod api;
pub mod app;
pub mod error;
pub mod live;
pub mod sweeps;
pub mod urdf;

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
use axum::routing::{get, post};
use silc_robot::Pace;
use silc_storage::Storage;
use tower_http::timeout::TimeoutLayer;

pub use app::{AppState, RobotSpec};
use error::ApiError;

/// The largest request body (bytes).
pub const BODY_LIMIT: usize = 1 << 20;
/// The longest a request may take.
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(30);

/// How the server runs.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    pub addr: SocketAddr,
    pub db: PathBuf,
    /// Robots to register at start (`--robot`), named `sim`, `arm`,
    /// `bridge-1`, …
    pub robots: Vec<RobotSpec>,
    /// Required on every state-changing request when set; must be set to
    /// bind anything but loopback.
    pub token: Option<String>,
    /// How fast simulated robots run.
    pub pace: Pace,
    /// The operator's UI (the built `frontend/dist`), served at `/`.
    pub ui: Option<PathBuf>,
    /// Named URDFs for joint-space exports (`NAME.urdf` files).
    pub urdf_dir: Option<PathBuf>,
}

/// Why the server cannot start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    #[error("refusing to listen on {0} without a token: set --token or SILC_TOKEN")]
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
        if !config.addr.ip().is_loopback() && config.token.is_none() {
            return Err(StartError::NoToken(config.addr));
        }
        let storage = Storage::open(&config.db).await?;
        let state = Arc::new(AppState {
            storage,
            robots: Mutex::new(HashMap::new()),
            running: Mutex::new(HashMap::new()),
            live: Mutex::new(HashMap::new()),
            pace: config.pace,
            runtime: tokio::runtime::Handle::current(),
            urdfs: urdf::UrdfLibrary::new(config.urdf_dir.clone()),
            sweep: sweeps::SweepSlot::default(),
        });
        let mut bridges = 0;
        for spec in &config.robots {
            let name = match spec {
                RobotSpec::Bridge(_) => {
                    bridges += 1;
                    format!("bridge-{bridges}")
                }
                other => other.kind().to_owned(),
            };
            state
                .register_robot(&name, spec)
                .await
                .map_err(|e| StartError::Robot {
                    name: name.clone(),
                    message: e.message,
                })?;
        }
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
        let router = router(Arc::clone(&state), config.token, config.ui.as_deref());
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
        axum::serve(self.listener, self.router)
            .with_graceful_shutdown(shutdown)
            .await
    }
}

/// The whole HTTP surface: the API under `/api/v1`, the UI at `/`.
pub fn router(state: Arc<AppState>, token: Option<String>, ui: Option<&std::path::Path>) -> Router {
    use api::*;
    let api = Router::new()
        .route("/robots", get(list_robots).post(create_robot))
        .route("/sessions", get(list_sessions).post(create_session))
        .route(
            "/sessions/{id}",
            get(get_session).patch(patch_session).delete(delete_session),
        )
        .route(
            "/sessions/{id}/obstacles",
            get(list_obstacles).post(create_obstacle),
        )
        .route(
            "/sessions/{id}/obstacles/{oid}",
            axum::routing::patch(patch_obstacle).delete(delete_obstacle),
        )
        .route("/sessions/{id}/trials", get(list_trials).post(create_trial))
        .route("/sessions/{id}/trials/{n}", get(get_trial))
        .route("/sessions/{id}/trials/{n}/samples", get(trial_samples))
        .route("/sessions/{id}/trials/{n}/stop", post(stop_trial))
        .route("/sessions/{id}/profiles/{n}", get(get_profile))
        .route("/sessions/{id}/accept", post(accept))
        .route("/sessions/{id}/reset", post(reset))
        .route("/sessions/{id}/accepted-paths", get(list_accepted))
        .route("/accepted-paths/{pid}", get(get_accepted))
        .route(
            "/accepted-paths/{pid}/export",
            get(export).post(export_post),
        )
        .route("/sessions/{id}/live", get(live::live))
        .route(
            "/sessions/{id}/sweeps",
            get(sweeps::list_sweeps).post(sweeps::create_sweep),
        )
        .route("/sessions/{id}/sweeps/{sid}", get(sweeps::get_sweep))
        .route("/urdfs", get(list_urdfs))
        .route("/openapi.json", get(openapi))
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
    Router::new()
        .nest("/api/v1", api)
        .merge(ui_service)
        .layer(middleware::from_fn_with_state(Arc::new(token), auth))
        .layer(axum::extract::DefaultBodyLimit::max(BODY_LIMIT))
        .layer(TimeoutLayer::with_status_code(
            StatusCode::REQUEST_TIMEOUT,
            REQUEST_TIMEOUT,
        ))
        .with_state(state)
}

/// With a token set, every state-changing request must carry it, as
/// `Authorization: Bearer TOKEN`.
async fn auth(State(token): State<Arc<Option<String>>>, req: Request, next: Next) -> Response {
    let changes = !matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS);
    if let (true, Some(token)) = (changes, token.as_ref()) {
        let given = req
            .headers()
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "));
        if given != Some(token.as_str()) {
            return ApiError::new(
                StatusCode::UNAUTHORIZED,
                "unauthorized",
                "this request needs the server's token (Authorization: Bearer …)",
            )
            .into_response();
        }
    }
    let response = next.run(req).await;
    // The body limit answers 413 with a plain body: give it our shape.
    if response.status() == StatusCode::PAYLOAD_TOO_LARGE
        && response
            .headers()
            .get(header::CONTENT_TYPE)
            .is_none_or(|c| c != "application/json")
    {
        return ApiError::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            "too_large",
            format!("the body is over {BODY_LIMIT} bytes"),
        )
        .into_response();
    }
    response
}
