//! `/login` and `/logout`: the browser's way to the token. With a token set,
//! every request of the API needs it; a script sends it as `Authorization:
//! Bearer TOKEN`, the UI logs in once and the server keeps it in an
//! HttpOnly, SameSite=Strict cookie that page scripts cannot read.

use std::sync::Arc;

use axum::extract::State;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::post;
use serde::Deserialize;
use utoipa::ToSchema;

use crate::error::{ApiError, ApiResult, Body, ErrorBody};
use crate::state::{AppRef, AppState};

/// The one route of the API that answers without the token.
pub const LOGIN_PATH: &str = "/api/v1/login";
/// The cookie that carries the token for the browser.
pub const COOKIE: &str = "silc_token";

/// Logging in: the server's token.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct LoginIn {
    pub token: String,
}

/// Whether `a` and `b` are equal, in time that does not depend on where
/// they differ.
fn same_secret(a: &[u8], b: &[u8]) -> bool {
    let mut diff = a.len() ^ b.len();
    for (i, x) in a.iter().enumerate() {
        diff |= usize::from(x ^ b.get(i % b.len().max(1)).copied().unwrap_or(0));
    }
    diff == 0
}

/// Whether the request carries `token`: as a bearer token or the cookie.
pub fn carries_token(headers: &HeaderMap, token: &str) -> bool {
    let bearer = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "));
    let cookie = headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|c| c.trim().strip_prefix(COOKIE)?.strip_prefix('='))
        .any(|v| same_secret(v.as_bytes(), token.as_bytes()));
    cookie || bearer.is_some_and(|b| same_secret(b.as_bytes(), token.as_bytes()))
}

fn cookie(value: &str, max_age_s: u64) -> ApiResult<HeaderValue> {
    HeaderValue::from_str(&format!(
        "{COOKIE}={value}; HttpOnly; SameSite=Strict; Path=/; Max-Age={max_age_s}"
    ))
    .map_err(|_| ApiError::invalid("token", "a token is printable ASCII"))
}

/// Logs the browser in: the token, once; afterwards its cookie carries it.
#[utoipa::path(post, path = "/api/v1/login", request_body = LoginIn,
    responses((status = 204, description = "logged in: the cookie is set"), (status = 401, body = ErrorBody),
              (status = 404, body = ErrorBody, description = "this server has no token"), (status = 422, body = ErrorBody)))]
pub async fn login(State(state): AppRef, Body(input): Body<LoginIn>) -> ApiResult<Response> {
    let Some(token) = &state.token else {
        return Err(ApiError::not_found(
            "this server has no token: nothing to log in to",
        ));
    };
    if !same_secret(input.token.as_bytes(), token.as_bytes()) {
        return Err(ApiError::new(
            StatusCode::UNAUTHORIZED,
            "unauthorized",
            "that is not the server's token",
        ));
    }
    let mut response = StatusCode::NO_CONTENT.into_response();
    response
        .headers_mut()
        .insert(header::SET_COOKIE, cookie(token, 7 * 24 * 3600)?);
    Ok(response)
}

/// Forgets the browser's login.
#[utoipa::path(post, path = "/api/v1/logout", responses((status = 204, description = "the cookie is cleared")))]
pub async fn logout() -> ApiResult<Response> {
    let mut response = StatusCode::NO_CONTENT.into_response();
    response
        .headers_mut()
        .insert(header::SET_COOKIE, cookie("", 0)?);
    Ok(response)
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    axum::Router::new()
        .route("/login", post(login))
        .route("/logout", post(logout))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn secrets_compare_whole() {
        assert!(same_secret(b"s3cret", b"s3cret"));
        assert!(!same_secret(b"s3cret", b"s3cre"));
        assert!(!same_secret(b"s3cre", b"s3cret"));
        assert!(!same_secret(b"", b"x"));
        assert!(same_secret(b"", b""));
        let mut h = HeaderMap::new();
        h.insert(header::COOKIE, "a=1; silc_token=s3cret".parse().unwrap());
        assert!(carries_token(&h, "s3cret"));
        assert!(!carries_token(&h, "other"));
    }
}
