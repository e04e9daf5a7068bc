//! Who may do what: the role each operation of the API needs (one table,
//! [`required`]), the person a request acts for ([`Principal`], found by the
//! gate in `lib.rs`), and the check between them ([`authorize`]): 403
//! naming the role needed.

use axum::extract::{MatchedPath, Request};
use axum::http::{Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
pub use silc_storage::Role;

use crate::error::ApiError;

/// Who asks where no person is named (no accounts, the server's token).
pub const ANONYMOUS_OPERATOR: &str = "the operator";

/// Who a request acts for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Principal {
    /// The person's name; `None` where nobody is named (an open station,
    /// the server's own token).
    pub name: Option<String>,
    pub role: Role,
    pub via: Via,
}

/// How a request said who it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Via {
    /// A station on loopback with no token and no accounts: open to all,
    /// as an admin.
    Open,
    /// The server's own token (`--token`): the admin's.
    ServerToken,
    /// A person's login (the UI's cookie).
    Login,
    /// A person's API token (`silc user token`).
    UserToken,
}

impl Principal {
    /// The open station's: anyone, as an admin.
    pub fn open() -> Self {
        Self {
            name: None,
            role: Role::Admin,
            via: Via::Open,
        }
    }

    /// The server token's: the admin.
    pub fn server_token() -> Self {
        Self {
            name: None,
            role: Role::Admin,
            via: Via::ServerToken,
        }
    }

    /// Who the audit and a stop name: the person, or `the operator`.
    pub fn who(&self) -> &str {
        self.name.as_deref().unwrap_or(ANONYMOUS_OPERATOR)
    }

    /// Refused unless this principal has `needed`: 403 naming it.
    ///
    /// # Errors
    /// The principal's role is below `needed`.
    pub fn require(&self, needed: Role, what: &str) -> Result<(), ApiError> {
        if self.role >= needed {
            return Ok(());
        }
        Err(ApiError::new(
            StatusCode::FORBIDDEN,
            "forbidden",
            format!(
                "{what} needs the {needed} role; {} is {} {}",
                self.who(),
                article(self.role),
                self.role
            ),
        ))
    }
}

fn article(role: Role) -> &'static str {
    if role == Role::Viewer { "a" } else { "an" }
}

/// The role operation `method route` (the route as the OpenAPI document
/// writes it, under `/api/v1`) needs; `None` for the routes anyone may
/// call (the login, the logout, the document). An operation this table
/// does not know needs the admin: a new route is closed until it is
/// placed here (a test holds every operation of the document to it).
pub fn required(method: &Method, route: &str) -> Option<Role> {
    let route = route.strip_prefix("/api/v1").unwrap_or(route);
    if matches!(route, "/login" | "/logout" | "/openapi.json" | "/me") {
        return None;
    }
    // Exports leave the station: an engineer's, though they are reads.
    if route.ends_with("/export") {
        return Some(Role::Engineer);
    }
    if matches!(*method, Method::GET | Method::HEAD) {
        return Some(Role::Viewer);
    }
    Some(match (method.as_str(), route) {
        ("POST", "/robots/{id}/stop")
        | ("POST", "/sessions/{id}/trials")
        | ("POST", "/sessions/{id}/trials/{n}/stop")
        | ("POST", "/sessions/{id}/trials/{n}/discard") => Role::Operator,
        ("POST", "/sessions")
        | ("PATCH" | "DELETE", "/sessions/{id}")
        | ("POST", "/sessions/{id}/accept")
        | ("POST", "/sessions/{id}/reset")
        | ("POST", "/sessions/{id}/undo")
        | ("POST", "/sessions/{id}/sweeps")
        | ("POST", "/sessions/{id}/tuning")
        | ("POST", "/sessions/{id}/tuning/apply")
        | ("POST", "/sessions/{id}/obstacles")
        | ("PATCH" | "DELETE", "/sessions/{id}/obstacles/{oid}") => Role::Engineer,
        _ => Role::Admin,
    })
}

/// What an operation is, for a refusal: `POST /sessions/{id}/accept`.
fn operation(method: &Method, route: &str) -> String {
    format!(
        "{method} {}",
        route.strip_prefix("/api/v1").unwrap_or(route)
    )
}

/// The check on every route of the API: the principal the gate found has
/// the role the route needs ([`required`]), or 403.
pub async fn authorize(route: MatchedPath, req: Request, next: Next) -> Response {
    let needed = required(req.method(), route.as_str());
    if let Some(needed) = needed {
        // The gate puts it in every request of the API; none: a viewer.
        let principal = req
            .extensions()
            .get::<Principal>()
            .cloned()
            .unwrap_or(Principal {
                name: None,
                role: Role::Viewer,
                via: Via::Open,
            });
        if let Err(e) = principal.require(needed, &operation(req.method(), route.as_str())) {
            return e.into_response();
        }
    }
    next.run(req).await
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_role_is_refused_what_the_next_may_do_naming_the_role() {
        let op = |role| Principal {
            name: Some("ana".into()),
            role,
            via: Via::Login,
        };
        let e = op(Role::Operator)
            .require(Role::Engineer, "POST /sessions/{id}/accept")
            .unwrap_err();
        assert_eq!(e.status, StatusCode::FORBIDDEN);
        assert!(
            e.message.contains("needs the engineer role"),
            "{}",
            e.message
        );
        assert!(e.message.contains("ana is an operator"), "{}", e.message);
        assert!(op(Role::Admin).require(Role::Engineer, "x").is_ok());
        assert!(
            op(Role::Viewer)
                .require(Role::Operator, "x")
                .unwrap_err()
                .message
                .contains("ana is a viewer")
        );
    }

    #[test]
    fn an_unknown_write_needs_the_admin_and_reads_the_viewer() {
        assert_eq!(
            required(&Method::POST, "/api/v1/somewhere"),
            Some(Role::Admin)
        );
        assert_eq!(
            required(&Method::GET, "/api/v1/sessions/{id}"),
            Some(Role::Viewer)
        );
        assert_eq!(
            required(&Method::GET, "/api/v1/accepted-paths/{pid}/export"),
            Some(Role::Engineer)
        );
        assert_eq!(required(&Method::POST, "/api/v1/login"), None);
    }
}
