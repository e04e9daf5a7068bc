//! `/login`, `/logout` and `/me`: how a person or a script says who it is.
//! A person logs in with a name and password (`silc user add`): the server
//! keeps the login in the database (so that every server of a fleet takes
//! it, and disabling the account ends it at once) and the browser its
//! random secret in an HttpOnly, SameSite=Strict cookie that page scripts
//! cannot read; a script sends a person's token (`silc user token`) as
//! `Authorization: Bearer …`. The server's own token (`--token`) stays the
//! admin's, for one station. Failed logins are limited per name and per
//! address.

use std::net::IpAddr;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::State;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Extension, Json};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use crate::accounts::{self, LOGIN_PREFIX};
use crate::error::{ApiError, ApiResult, Body, ErrorBody};
use crate::roles::{Principal, Role, Via};
use crate::state::{AppRef, AppState};
use crate::throttle::{FAILURES_PER_ADDRESS, FAILURES_PER_NAME};

/// The one route of the API that answers without a login or a token (a
/// logout needs the login it ends).
pub const LOGIN_PATH: &str = "/api/v1/login";
/// The cookie that carries the server's token for the browser.
pub const COOKIE: &str = "silc_token";
/// The cookie that carries a person's login.
pub const LOGIN_COOKIE: &str = "silc_login";
/// How long a login lasts (a shift and some): log in again after it.
pub const LOGIN_TTL: Duration = Duration::from_secs(12 * 3600);

/// Logging in: a person's name and password, or the server's token.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct LoginIn {
    /// The server's token (`--token`: the admin's).
    #[schema(max_length = 1024)]
    pub token: Option<String>,
    /// A person's name (`silc user add`), with `password`.
    #[schema(max_length = 64)]
    pub name: Option<String>,
    #[schema(max_length = 256)]
    pub password: Option<String>,
}

/// Who the request is.
#[derive(Debug, Serialize, ToSchema)]
pub struct MeOut {
    /// The person's name; null where nobody is named (an open station, the
    /// server's token).
    pub name: Option<String>,
    /// `viewer`, `operator`, `engineer` or `admin`.
    #[schema(value_type = String, pattern = "^(viewer|operator|engineer|admin)$")]
    pub role: Role,
    pub via: Via,
    /// Whether this server has accounts or a token (otherwise a station on
    /// loopback is open to whoever reaches it).
    pub guarded: bool,
}

/// The address a request came from (the gate puts it in the request).
#[derive(Debug, Clone, Copy)]
pub struct ClientAddr(pub Option<IpAddr>);

/// Whether `a` and `b` are equal, in time that does not depend on where
/// they differ.
fn same_secret(a: &[u8], b: &[u8]) -> bool {
    let mut diff = a.len() ^ b.len();
    for (i, x) in a.iter().enumerate() {
        diff |= usize::from(x ^ b.get(i % b.len().max(1)).copied().unwrap_or(0));
    }
    diff == 0
}

/// The values of cookie `name` the request carries.
fn cookies<'a>(headers: &'a HeaderMap, name: &'a str) -> impl Iterator<Item = &'a str> + 'a {
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(move |c| c.trim().strip_prefix(name)?.strip_prefix('='))
}

/// The bearer token the request carries, if any. The scheme's name is
/// case-insensitive (RFC 9110 §11.1: `bearer`, `BEARER`), the space after
/// it may be several.
fn bearer(headers: &HeaderMap) -> Option<&str> {
    let v = headers.get(header::AUTHORIZATION)?.to_str().ok()?;
    let (scheme, token) = v.split_once(' ')?;
    scheme
        .eq_ignore_ascii_case("bearer")
        .then(|| token.trim_start_matches(' '))
}

/// Whether the request carries `token`: as a bearer token or the cookie.
pub fn carries_token(headers: &HeaderMap, token: &str) -> bool {
    let cookie = cookies(headers, COOKIE).any(|v| same_secret(v.as_bytes(), token.as_bytes()));
    cookie || bearer(headers).is_some_and(|b| same_secret(b.as_bytes(), token.as_bytes()))
}

fn unauthorized(message: &str) -> ApiError {
    ApiError::new(StatusCode::UNAUTHORIZED, "unauthorized", message)
}

/// Who a request is: the server's token, a person's token or login, or
/// (a station on loopback with neither a token nor accounts) anyone.
///
/// # Errors
/// 401: a token or login that is not (or no longer) valid, or none where
/// one is needed; 503: the database does not answer.
pub async fn principal(
    state: &AppState,
    token: Option<&str>,
    headers: &HeaderMap,
) -> Result<Principal, ApiError> {
    if let Some(b) = bearer(headers) {
        if token.is_some_and(|t| same_secret(b.as_bytes(), t.as_bytes())) {
            return Ok(Principal::server_token());
        }
        return match state.storage.token_user(&accounts::secret_hash(b)).await? {
            Some(u) => Ok(person(u, Via::UserToken)),
            None => {
                let mut e = unauthorized(
                    "that token is not valid: not this server's, revoked, or its account disabled",
                );
                e.field = Some("token".into());
                Err(e)
            }
        };
    }
    let mut ended = false;
    for secret in cookies(headers, LOGIN_COOKIE) {
        match state
            .storage
            .login_user(&accounts::secret_hash(secret), LOGIN_TTL)
            .await?
        {
            Some(u) => return Ok(person(u, Via::Login)),
            None => ended = true,
        }
    }
    if token.is_some_and(|t| carries_token(headers, t)) {
        return Ok(Principal::server_token());
    }
    if ended {
        let mut e = unauthorized(
            "your login ended (logged out, expired, or the account disabled): log in again",
        );
        e.field = Some("name".into());
        return Err(e);
    }
    let accounts = state.storage.any_users().await?;
    if token.is_some() || accounts {
        // The field says what a login takes here: a name (and password),
        // or only the server's token.
        let mut e = unauthorized(if accounts {
            "this request needs a login or a token (log in with a name and password at POST /api/v1/login, or send Authorization: Bearer …)"
        } else {
            "this request needs the server's token (Authorization: Bearer …, or log in at POST /api/v1/login)"
        });
        e.field = Some(if accounts { "name" } else { "token" }.into());
        return Err(e);
    }
    Ok(Principal::open())
}

fn person(u: silc_storage::User, via: Via) -> Principal {
    Principal {
        name: Some(u.name),
        role: u.role,
        via,
    }
}

fn cookie(name: &str, value: &str, max_age_s: u64) -> ApiResult<HeaderValue> {
    HeaderValue::from_str(&format!(
        "{name}={value}; HttpOnly; SameSite=Strict; Path=/; Max-Age={max_age_s}"
    ))
    .map_err(|_| ApiError::invalid("token", "a token is printable ASCII"))
}

/// 429 for `key` while it waits, saying how long.
fn throttled(state: &AppState, key: &str, allowed: u32, what: &str) -> ApiResult<()> {
    let Some(wait) = state.throttle.wait(key, allowed) else {
        return Ok(());
    };
    let secs = wait.as_secs() + 1;
    let mut e = ApiError::new(
        StatusCode::TOO_MANY_REQUESTS,
        "rate_limited",
        format!("too many failed logins {what}: try again in {secs} s"),
    );
    e.retry_after_s = Some(secs);
    Err(e)
}

/// Logs the browser in: a person's name and password (a login kept on the
/// server, its secret in a cookie), or the server's token (the cookie
/// carries it). After 5 failures for a name, or 20 from an address, within
/// a minute: 429 until the minute is over.
#[utoipa::path(post, path = "/api/v1/login", request_body = LoginIn,
    responses((status = 204, description = "logged in: the cookie is set"), (status = 401, body = ErrorBody),
              (status = 404, body = ErrorBody, description = "a token was given and this server has none"),
              (status = 422, body = ErrorBody), (status = 429, body = ErrorBody, description = "too many failed logins: `Retry-After` says when to try again")))]
pub async fn login(
    State(state): AppRef,
    Extension(ClientAddr(addr)): Extension<ClientAddr>,
    Body(input): Body<LoginIn>,
) -> ApiResult<Response> {
    // A malformed login is told so, whatever the limiter says.
    let credentials = input.credentials()?;
    let addr_key = format!(
        "addr:{}",
        addr.map_or_else(|| "-".into(), |a| a.to_string())
    );
    throttled(&state, &addr_key, FAILURES_PER_ADDRESS, "from this address")?;
    let set = match credentials {
        Credentials::Token(given) => token_login(&state, given, addr_key)?,
        Credentials::Person { name, password } => {
            person_login(&state, name, password, addr_key).await?
        }
    };
    let mut response = StatusCode::NO_CONTENT.into_response();
    response.headers_mut().insert(header::SET_COOKIE, set);
    Ok(response)
}

/// What a login gives: the server's token, or a person's name and
/// password.
enum Credentials<'a> {
    Token(&'a str),
    Person { name: &'a str, password: &'a str },
}

impl LoginIn {
    /// The credentials it gives, checked.
    ///
    /// # Errors
    /// Neither or both kinds, a name without its password or a password
    /// without its name, a name that is not plain: 422 naming the field.
    fn credentials(&self) -> ApiResult<Credentials<'_>> {
        match (&self.token, &self.name, &self.password) {
            (Some(token), None, None) => Ok(Credentials::Token(token)),
            (None, Some(name), Some(password)) => {
                accounts::check_name(name).map_err(|e| ApiError::invalid("name", e.to_string()))?;
                Ok(Credentials::Person { name, password })
            }
            (None, None, Some(_)) => Err(ApiError::invalid("name", "a password goes with a name")),
            (None, Some(_), None) => Err(ApiError::invalid(
                "password",
                "a name goes with its password",
            )),
            _ => Err(ApiError::invalid(
                "token",
                "either a name and password, or the server's token",
            )),
        }
    }
}

/// The server's token: its cookie, or 401 (a failure from `addr_key`).
fn token_login(state: &AppState, given: &str, addr_key: String) -> ApiResult<HeaderValue> {
    let Some(token) = &state.token else {
        return Err(ApiError::not_found(
            "this server has no token: log in with a name and password",
        ));
    };
    if !same_secret(given.as_bytes(), token.as_bytes()) {
        state.throttle.fail(addr_key);
        return Err(unauthorized("that is not the server's token"));
    }
    cookie(COOKIE, token, 7 * 24 * 3600)
}

/// A person's name and password: a new login and its cookie, or 401 (a
/// failure for the name and from `addr_key`).
async fn person_login(
    state: &AppState,
    name: &str,
    password: &str,
    addr_key: String,
) -> ApiResult<HeaderValue> {
    let name_key = format!("name:{name}");
    throttled(state, &name_key, FAILURES_PER_NAME, "for this name")?;
    let found = state.storage.password_hash(name).await?;
    // The hash is checked even for no such account: the answer's time
    // does not say which names exist.
    let (user, hash) = match found {
        Some((u, h)) => (Some(u), h),
        None => (None, dummy_hash().to_owned()),
    };
    let password = password.to_owned();
    let matches = tokio::task::spawn_blocking(move || accounts::verify_password(&password, &hash))
        .await
        .unwrap_or(false);
    let Some(user) = user.filter(|_| matches) else {
        state.throttle.fail(name_key);
        state.throttle.fail(addr_key);
        return Err(unauthorized(
            "wrong name or password (or the account is disabled)",
        ));
    };
    let secret = accounts::new_secret(LOGIN_PREFIX);
    state
        .storage
        .begin_login(user.id, &accounts::secret_hash(&secret), LOGIN_TTL)
        .await?;
    tracing::info!(user = user.name, role = %user.role, "logged in");
    state.throttle.clear(&name_key);
    cookie(LOGIN_COOKIE, &secret, LOGIN_TTL.as_secs())
}

/// An Argon2id hash of nothing anyone's password is: what a login for a
/// name that does not exist is checked against.
fn dummy_hash() -> &'static str {
    static HASH: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    HASH.get_or_init(|| accounts::hash_password(&accounts::new_secret("")).unwrap_or_default())
}

/// Ends the browser's login (on every server: it is in the database) and
/// clears its cookies.
#[utoipa::path(post, path = "/api/v1/logout", responses((status = 204, description = "the login ended, the cookies cleared")))]
pub async fn logout(State(state): AppRef, headers: HeaderMap) -> ApiResult<Response> {
    for secret in cookies(&headers, LOGIN_COOKIE) {
        state
            .storage
            .end_login(&accounts::secret_hash(secret))
            .await?;
    }
    let mut response = StatusCode::NO_CONTENT.into_response();
    let h = response.headers_mut();
    h.append(header::SET_COOKIE, cookie(COOKIE, "", 0)?);
    h.append(header::SET_COOKIE, cookie(LOGIN_COOKIE, "", 0)?);
    Ok(response)
}

/// Who the request is: the person's name and role, and how they said it
/// (what the UI shows, and what it hides or disables for the role).
#[utoipa::path(get, path = "/api/v1/me", responses((status = 200, body = MeOut), (status = 401, body = ErrorBody)))]
pub async fn me(
    State(state): AppRef,
    Extension(principal): Extension<Principal>,
) -> ApiResult<Json<MeOut>> {
    let guarded = state.token.is_some() || state.storage.any_users().await?;
    Ok(Json(MeOut {
        name: principal.name,
        role: principal.role,
        via: principal.via,
        guarded,
    }))
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    axum::Router::new()
        .route("/login", post(login))
        .route("/logout", post(logout))
        .route("/me", get(me))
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
