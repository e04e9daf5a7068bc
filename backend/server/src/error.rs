//! One error shape for the whole API: `{"error": {"code", "message",
//! "field"}}` with the right status.

use axum::extract::rejection::{BytesRejection, JsonRejection};
use axum::extract::{FromRequest, Request};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use serde::de::DeserializeOwned;
use utoipa::ToSchema;

/// Every error code the API sends (`error.code`), with what it means.
pub const CODES: &[(&str, &str)] = &[
    (
        "bad_request",
        "400: the request itself is malformed (a path or query that does not parse)",
    ),
    ("malformed_json", "400: the body is not JSON"),
    ("malformed_body", "400: the body could not be read"),
    (
        "unauthorized",
        "401: no token or login, a wrong one, or one that ended (logged out, expired, revoked, its account disabled)",
    ),
    (
        "host",
        "421: the request names a host this server does not answer for",
    ),
    (
        "cross_origin",
        "403: a state-changing request from another origin",
    ),
    (
        "forbidden",
        "403: the person's role may not do this (the message names the role needed)",
    ),
    ("not_found", "404: no such resource"),
    (
        "method_not_allowed",
        "405: the route does not take this method",
    ),
    ("timeout", "408: the request took too long"),
    ("too_large", "413: the body is over the limit"),
    (
        "stale",
        "412: If-Match names another version of the session: read it again",
    ),
    ("unsupported_media_type", "415: send application/json"),
    ("upgrade_required", "426: the live stream is a WebSocket"),
    ("invalid", "422: a field is at fault (`field` names it)"),
    (
        "trial_running",
        "409: a trial runs: stop it, or wait for its end",
    ),
    (
        "robot_busy",
        "409: a trial of another session runs on the robot",
    ),
    ("archived", "409: the session is archived"),
    (
        "accepted_paths",
        "409: the session has accepted paths (the library's, kept for good): archive it instead of deleting it",
    ),
    (
        "speed_above_limit",
        "409: the next trial is planned at or above the speed limit that stops a trial: it would stop at its first tick",
    ),
    (
        "trial_not_running",
        "409: the trial no longer runs (another server took its robot over)",
    ),
    (
        "nothing_learned",
        "409: nothing learned since the last reset: run a trial first",
    ),
    (
        "sweep_running",
        "409: a sweep runs (one at a time), or has no variants yet",
    ),
    (
        "tuning_running",
        "409: the tuner is working on a trial's data (in `auto`, the next trial waits for it)",
    ),
    (
        "nothing_to_apply",
        "409: no tuning is ready to apply (none yet, one running, refused, no recommendation, applied already)",
    ),
    (
        "tuning_stale",
        "409: the parameters a tuning would change were changed since it ran: tune again",
    ),
    (
        "no_trial",
        "409: the tuner needs a completed trial to identify the robot from",
    ),
    ("already_discarded", "409: the trial is discarded already"),
    ("not_latest", "409: only the latest trial can be discarded"),
    (
        "earlier_epoch",
        "409: the trial belongs to an earlier epoch (before a reset)",
    ),
    (
        "nothing_to_undo",
        "409: no parameter or obstacle change is left to undo",
    ),
    (
        "not_undoable",
        "409: the change was recorded before undo existed",
    ),
    (
        "name_taken",
        "409: a robot of that name exists (names that differ only in case are one name)",
    ),
    (
        "too_many_robots",
        "409: the server drives as many robots as it may",
    ),
    (
        "same_device",
        "409: this server has the device already, by another name",
    ),
    (
        "not_registered",
        "409: the robot is not registered with this server",
    ),
    (
        "lease_pending",
        "409: the server is taking the robot's lease: try again in a second",
    ),
    (
        "driven_elsewhere",
        "409: another server of the fleet drives the robot",
    ),
    (
        "robot_unavailable",
        "409: the robot cannot now (no driver connected, an arm that does not answer)",
    ),
    (
        "no_world",
        "409: it needs a simulated world, and the session is on a real robot",
    ),
    ("not_running", "409: nothing runs to stop, or to push"),
    (
        "kind_differs",
        "409: a robot of that name is of another kind there",
    ),
    (
        "rate_limited",
        "429: too many failed logins for a name or from an address (Retry-After says when to try again); live stream: too many pushes a second",
    ),
    (
        "refused",
        "live stream: a real robot cannot be pushed from the browser",
    ),
    ("internal", "500: the server failed (its log says more)"),
    (
        "unavailable",
        "503: the database does not answer: the same request may succeed later",
    ),
    ("robot", "503: the robot failed"),
    (
        "busy",
        "503: as many exports as the server computes at once run now",
    ),
    ("error", "another status, said in the message"),
];

/// An API error.
#[derive(Debug, Clone)]
pub struct ApiError {
    pub status: StatusCode,
    pub code: &'static str,
    pub message: String,
    pub field: Option<String>,
    /// Every point at fault by `s` (m), where the error is about points.
    pub points_s_m: Option<Vec<f64>>,
    /// When to try again (s), sent as `Retry-After` (a 429).
    pub retry_after_s: Option<u64>,
}

/// The body of every error response.
#[derive(Debug, Serialize, ToSchema)]
pub struct ErrorBody {
    pub error: ErrorDetail,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct ErrorDetail {
    /// Machine-readable, one of the codes listed (each said in the
    /// document's `x-codes`): a 409's says which state refuses it.
    pub code: String,
    pub message: String,
    /// The field at fault, where there is one (`scenario.learning_rate_m_n`).
    pub field: Option<String>,
    /// An export's points at fault (out of the target's reach, or of its
    /// arm's), every one by `s` (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub points_s_m: Option<Vec<f64>>,
}

impl ApiError {
    pub fn new(status: StatusCode, code: &'static str, message: impl Into<String>) -> Self {
        debug_assert!(
            CODES.iter().any(|(c, _)| *c == code),
            "error code {code:?} is not in CODES"
        );
        Self {
            status,
            code,
            message: message.into(),
            field: None,
            points_s_m: None,
            retry_after_s: None,
        }
    }

    /// A query string that does not parse (axum's rejection): 422 naming
    /// the parameter at fault where the parser says which (`tilt: invalid
    /// float literal`, ``duplicate field `tilt` ``), else `query`.
    pub fn from_query(e: &axum::extract::rejection::QueryRejection) -> Self {
        let text = e.body_text();
        let detail = text
            .strip_prefix("Failed to deserialize query string: ")
            .unwrap_or(&text);
        let is_name =
            |f: &&str| !f.is_empty() && f.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        let field = detail
            .split_once(": ")
            .map(|(f, _)| f)
            .filter(is_name)
            .or_else(|| detail.split('`').nth(1).filter(is_name))
            .unwrap_or("query")
            .to_owned();
        Self::invalid(field, text)
    }

    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: Some(field.into()),
            ..Self::new(StatusCode::UNPROCESSABLE_ENTITY, "invalid", message)
        }
    }

    pub fn not_found(message: impl Into<String>) -> Self {
        Self::new(StatusCode::NOT_FOUND, "not_found", message)
    }

    /// 409: the stored state refuses the request; `code` says why (one of
    /// [`CODES`]: `trial_running`, `archived`, `nothing_learned`, …).
    pub fn conflict(code: &'static str, message: impl Into<String>) -> Self {
        Self::new(StatusCode::CONFLICT, code, message)
    }

    /// 503: a resource the request needs (the database) does not answer
    /// now; the same request may succeed later.
    /// 503 `unavailable` (the database, the robot's link): asked again
    /// after a few seconds (`Retry-After`), it may answer.
    pub fn unavailable(message: impl Into<String>) -> Self {
        let mut e = Self::new(StatusCode::SERVICE_UNAVAILABLE, "unavailable", message);
        e.retry_after_s = Some(5);
        e
    }

    pub fn internal(message: impl Into<String>) -> Self {
        Self::new(StatusCode::INTERNAL_SERVER_ERROR, "internal", message)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        if self.status.is_server_error() {
            tracing::error!("{}: {}", self.code, self.message);
        }
        // An internal error's details (a query, a path on the server) stay
        // in the log; the client is told only that it happened.
        let message = if self.status == StatusCode::INTERNAL_SERVER_ERROR {
            "internal error: the server's log has the details".to_owned()
        } else {
            self.message
        };
        let body = ErrorBody {
            error: ErrorDetail {
                code: self.code.into(),
                message,
                field: self.field,
                points_s_m: self.points_s_m,
            },
        };
        let mut response = (self.status, axum::Json(body)).into_response();
        if let Some(s) = self.retry_after_s {
            response.headers_mut().insert(
                axum::http::header::RETRY_AFTER,
                axum::http::HeaderValue::from(s),
            );
        }
        response
    }
}

impl From<silc_storage::StorageError> for ApiError {
    fn from(e: silc_storage::StorageError) -> Self {
        match e {
            silc_storage::StorageError::NotFound { .. } => Self::not_found(e.to_string()),
            silc_storage::StorageError::Conflict { code, message } => Self::conflict(code, message),
            e if e.is_unavailable() => Self::unavailable(format!("storage unavailable: {e}")),
            e => Self::internal(e.to_string()),
        }
    }
}

impl From<silc_sim::SimError> for ApiError {
    fn from(e: silc_sim::SimError) -> Self {
        let field = e
            .field()
            .map_or_else(|| "scenario".to_owned(), |f| format!("scenario.{f}"));
        Self::invalid(field, e.to_string())
    }
}

impl From<silc_learner::LearnerError> for ApiError {
    fn from(e: silc_learner::LearnerError) -> Self {
        Self::invalid(e.field().to_owned(), e.to_string())
    }
}

impl From<silc_robot::RobotError> for ApiError {
    fn from(e: silc_robot::RobotError) -> Self {
        match &e {
            silc_robot::RobotError::Invalid { field, .. } => {
                Self::invalid(field.clone(), e.to_string())
            }
            _ => Self::new(StatusCode::SERVICE_UNAVAILABLE, "robot", e.to_string()),
        }
    }
}

/// What a handler answers.
pub type ApiResult<T> = Result<T, ApiError>;

/// Whether the body is declared `application/json` (the media type in any
/// case, as media types are; parameters such as `charset` allowed): the
/// one test of every body the API reads.
pub fn is_json(headers: &axum::http::HeaderMap) -> bool {
    headers
        .get(axum::http::header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.split(';').next())
        .is_some_and(|t| t.trim().eq_ignore_ascii_case("application/json"))
}

/// A JSON body, read strictly: `Content-Type: application/json` (else 415),
/// well-formed (else 400), of the right shape (else 422, naming the field).
#[derive(Debug)]
pub struct Body<T>(pub T);

impl<S, T> FromRequest<S> for Body<T>
where
    S: Send + Sync,
    T: DeserializeOwned,
{
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        if !is_json(req.headers()) {
            return Err(ApiError::new(
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                "unsupported_media_type",
                "send the body as Content-Type: application/json",
            ));
        }
        let bytes = axum::body::Bytes::from_request(req, state)
            .await
            .map_err(body_rejection)?;
        parse(&bytes).map(Body)
    }
}

/// A body that could not be read: over the limit (413) or broken (400).
pub fn body_rejection(e: BytesRejection) -> ApiError {
    if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
        ApiError::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            "too_large",
            format!("the body is over {} bytes", crate::BODY_LIMIT),
        )
    } else {
        ApiError::new(StatusCode::BAD_REQUEST, "malformed_body", e.body_text())
    }
}

/// Parses JSON strictly (see [`Body`]).
///
/// # Errors
/// 400 for JSON that is not well-formed, 422 naming the field otherwise.
pub fn parse<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    // JSON is UTF-8 (RFC 8259): other bytes are no JSON at all, wherever
    // they are (serde skips an unread string's bytes unchecked).
    if let Err(e) = std::str::from_utf8(bytes) {
        return Err(ApiError::new(
            StatusCode::BAD_REQUEST,
            "malformed_json",
            format!("the body is not UTF-8: {e}"),
        ));
    }
    // Well-formed at all? (NaN, Infinity and trailing garbage are not.)
    // Each key once in each object?
    let shape = match serde_json::from_slice::<Document>(bytes) {
        Ok(shape) => shape,
        Err(e) if e.is_data() => {
            // A key twice in one object: which one was meant is not told.
            let (field, message) = e.to_string().split_once(" at line ").map_or_else(
                || (None, e.to_string()),
                |(m, _)| (m.strip_prefix(DUPLICATE).map(str::to_owned), m.to_owned()),
            );
            let mut err = ApiError::new(StatusCode::UNPROCESSABLE_ENTITY, "invalid", message);
            err.field = field;
            return Err(err);
        }
        // Not well-formed, or a number past f64 (which the field it is in
        // is refused for below, naming it).
        Err(e) => match serde_json::from_slice::<serde::de::IgnoredAny>(bytes) {
            Ok(_) => Document::Other,
            Err(_) => {
                return Err(ApiError::new(
                    StatusCode::BAD_REQUEST,
                    "malformed_json",
                    e.to_string(),
                ));
            }
        },
    };
    // Every body is an object of named fields (or `null` where there may
    // be none): a list would fill a struct's fields by their order.
    if shape == Document::List {
        return Err(ApiError::invalid(
            "body",
            "a JSON object, its fields by name, not a list",
        ));
    }
    let de = &mut serde_json::Deserializer::from_slice(bytes);
    serde_path_to_error::deserialize(de).or_else(|e| {
        // Only on the way out: the body again, as a value, to name the
        // field from (it is well-formed: checked above).
        let body = serde_json::from_slice(bytes).unwrap_or(serde_json::Value::Null);
        integral_retry(body, &e)
    })
}

/// What a well-formed JSON document is at its top: a list or anything
/// else. Read, it refuses a key given twice in any object of it (the
/// message [`DUPLICATE`] then the key's path).
#[derive(Debug, PartialEq)]
enum Document {
    List,
    Other,
}

/// How the refusal of a key given twice begins.
const DUPLICATE: &str = "a field given twice: ";

impl<'de> serde::Deserialize<'de> for Document {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(Walk {
            path: String::new(),
        })
    }
}

/// Walks a value, `path` the dotted path to it.
struct Walk {
    path: String,
}

impl Walk {
    fn at(&self, key: &str) -> Self {
        Self {
            path: if self.path.is_empty() {
                key.to_owned()
            } else {
                format!("{}.{key}", self.path)
            },
        }
    }
}

impl<'de> serde::de::DeserializeSeed<'de> for Walk {
    type Value = Document;
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Document, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> serde::de::Visitor<'de> for Walk {
    type Value = Document;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("any JSON value")
    }

    fn visit_bool<E>(self, _: bool) -> Result<Document, E> {
        Ok(Document::Other)
    }
    fn visit_i64<E>(self, _: i64) -> Result<Document, E> {
        Ok(Document::Other)
    }
    fn visit_u64<E>(self, _: u64) -> Result<Document, E> {
        Ok(Document::Other)
    }
    fn visit_f64<E>(self, _: f64) -> Result<Document, E> {
        Ok(Document::Other)
    }
    fn visit_str<E>(self, _: &str) -> Result<Document, E> {
        Ok(Document::Other)
    }
    fn visit_unit<E>(self) -> Result<Document, E> {
        Ok(Document::Other)
    }

    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Document, A::Error> {
        let mut k = 0usize;
        while seq.next_element_seed(self.at(&k.to_string()))?.is_some() {
            k += 1;
        }
        Ok(Document::List)
    }

    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Document, A::Error> {
        let mut seen = std::collections::HashSet::new();
        while let Some(key) = map.next_key::<String>()? {
            let inner = self.at(&key);
            if !seen.insert(key) {
                return Err(serde::de::Error::custom(format!(
                    "{DUPLICATE}{}",
                    inner.path
                )));
            }
            map.next_value_seed(inner)?;
        }
        Ok(Document::Other)
    }
}

/// JSON Schema's integers include `36172.0`: a body refused only for an
/// integral float where an integer belongs is read again with such floats
/// as integers; else the first error stands.
fn integral_retry<T: DeserializeOwned>(
    mut body: serde_json::Value,
    e: &serde_path_to_error::Error<serde_json::Error>,
) -> Result<T, ApiError> {
    if e.inner()
        .to_string()
        .starts_with("invalid type: floating point")
        && integral_floats(&mut body)
        && let Ok(v) = serde_json::from_value(body.clone())
    {
        return Ok(v);
    }
    Err(shape_error::<T>(&body, e))
}

/// Every float in `v` with no fraction (within ±2^53) as an integer;
/// whether there was one.
fn integral_floats(v: &mut serde_json::Value) -> bool {
    match v {
        serde_json::Value::Number(n) if n.is_f64() => {
            let x = n.as_f64().unwrap_or(f64::NAN);
            if x.fract() == 0.0 && x.abs() <= 9_007_199_254_740_992.0 {
                *v = (x as i64).into();
                true
            } else {
                false
            }
        }
        serde_json::Value::Array(items) => items
            .iter_mut()
            .fold(false, |any, i| integral_floats(i) | any),
        serde_json::Value::Object(map) => map
            .values_mut()
            .fold(false, |any, i| integral_floats(i) | any),
        _ => false,
    }
}

/// A JSON value already parsed, as `T`: a wrong shape answers 422 naming the
/// field (as [`parse`] does for bytes).
pub fn parse_value<T: DeserializeOwned>(value: serde_json::Value) -> Result<T, ApiError> {
    serde_path_to_error::deserialize(&value).or_else(|e| integral_retry(value.clone(), &e))
}

/// 422 for a body of the wrong shape, naming the field down to the leaf
/// (see [`crate::field`]).
fn shape_error<T: DeserializeOwned>(
    body: &serde_json::Value,
    e: &serde_path_to_error::Error<serde_json::Error>,
) -> ApiError {
    let message = e.inner().to_string();
    let mut err = ApiError::new(StatusCode::UNPROCESSABLE_ENTITY, "invalid", &message);
    let probe = |v: &serde_json::Value| {
        serde_json::from_value::<T>(v.clone())
            .err()
            .map(|e| e.to_string())
    };
    err.field = crate::field::at_fault(body, e.path(), &message, &probe);
    err
}

/// A robot kind's refusal as the API says it: a field at fault 422, a robot
/// that cannot now 409.
impl From<silc_robot::KindError> for ApiError {
    fn from(e: silc_robot::KindError) -> Self {
        match e {
            silc_robot::KindError::Invalid { field, message } => Self::invalid(field, message),
            silc_robot::KindError::Refused(message) => Self::conflict("robot_unavailable", message),
            silc_robot::KindError::Failed(message) => Self::internal(message),
        }
    }
}

/// Axum's own JSON rejections in the same shape (for extractors not ours).
impl From<JsonRejection> for ApiError {
    fn from(e: JsonRejection) -> Self {
        Self::new(e.status(), "invalid", e.body_text())
    }
}

#[cfg(test)]
mod integral_tests {
    #[test]
    fn an_integral_float_is_an_integer_where_one_belongs() {
        #[derive(serde::Deserialize, Debug)]
        #[allow(dead_code)]
        struct S {
            variants: usize,
            rate: f64,
        }
        let s: S = super::parse(br#"{"variants": 36172.0, "rate": 2.5}"#).unwrap();
        assert_eq!(s.variants, 36172);
        let e = super::parse::<S>(br#"{"variants": 36172.5, "rate": 2.5}"#).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("variants"), "{e:?}");
        let e = super::parse::<S>(br#"{"variants": -1.0, "rate": 2.5}"#).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("variants"), "{e:?}");
    }
}
