//! Request bodies beyond the strict JSON extractor: optional bodies, and
//! merging a partial object into a stored one.

use axum::http::{HeaderMap, StatusCode, header};
use serde_json::Value;

use crate::error::{ApiError, ApiResult};

/// Merges `over` into `base`: objects field by field, anything else
/// replaced; an object whose `kind` changes (a speed profile, a shape, a
/// function) is replaced whole.
pub fn merge(base: &mut Value, over: &Value) {
    match (base, over) {
        (Value::Object(b), Value::Object(o))
            if o.get("kind").is_none_or(|k| b.get("kind") == Some(k)) =>
        {
            for (k, v) in o {
                match b.get_mut(k) {
                    Some(slot) if slot.is_object() && v.is_object() => merge(slot, v),
                    _ => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (b, o) => *b = o.clone(),
    }
}

/// A body that may be empty or `null` (the defaults) or JSON, read strictly.
pub fn optional_body<T: serde::de::DeserializeOwned + Default>(
    headers: &HeaderMap,
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
) -> ApiResult<T> {
    let body = body.map_err(crate::error::body_rejection)?;
    if body.is_empty() {
        return Ok(T::default());
    }
    let json = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/json"));
    if !json {
        return Err(ApiError::new(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "unsupported_media_type",
            "send the body as Content-Type: application/json",
        ));
    }
    // `null` is what the document allows for "no body" (the defaults).
    let value: Option<serde_json::Value> = crate::error::parse(&body)?;
    match value {
        None => Ok(T::default()),
        Some(v) => crate::error::parse_value(v),
    }
}

/// A name a person gives (a robot's, a session's): trimmed, 1 to `max`
/// characters, no control characters (they would reach logs, thread names
/// and exported files' comments).
///
/// # Errors
/// 422 naming `name`.
pub fn check_name(raw: &str, max: usize) -> ApiResult<&str> {
    let name = raw.trim();
    if name.is_empty() || name.chars().count() > max {
        return Err(ApiError::invalid(
            "name",
            format!("1 to {max} characters, not only spaces"),
        ));
    }
    if name.chars().any(char::is_control) {
        return Err(ApiError::invalid("name", "no control characters"));
    }
    Ok(name)
}
