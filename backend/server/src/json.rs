//! Request bodies beyond the strict JSON extractor: optional bodies, and
//! merging a partial object into a stored one.

use axum::http::{HeaderMap, StatusCode};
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
    if !crate::error::is_json(headers) {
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

/// A body that must be empty, `null` or `{}` (an object without fields:
/// not a list, nor anything else a field-less struct would take), for a
/// request that takes none (read with [`optional_body`]).
#[derive(Debug, Default)]
pub struct NoFields;

impl<'de> serde::Deserialize<'de> for NoFields {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match <Value as serde::Deserialize>::deserialize(d)? {
            Value::Null => Ok(Self),
            Value::Object(fields) => match fields.keys().next() {
                Some(k) => Err(serde::de::Error::custom(format!(
                    "unknown field `{k}`: this request takes no fields"
                ))),
                None => Ok(Self),
            },
            other => Err(serde::de::Error::custom(format!(
                "this request takes no fields: send no body, `null` or `{{}}`, not {}",
                match other {
                    Value::Array(_) => "a list",
                    Value::String(_) => "a string",
                    Value::Number(_) => "a number",
                    _ => "a boolean",
                }
            ))),
        }
    }
}

/// `Location: path`, for a response that created what is at `path`.
pub fn location(path: String) -> [(axum::http::HeaderName, String); 1] {
    [(axum::http::header::LOCATION, path)]
}

/// A name's rule ([`check_name`]) as a JSON Schema pattern: not only spaces,
/// no control characters.
pub const NAME_PATTERN: &str =
    r"^[^\u0000-\u001F\u007F]*[^\s\u0000-\u001F\u007F][^\u0000-\u001F\u007F]*$";

/// A name a person gives (a robot's, a session's): trimmed, 1 to `max`
/// characters, no control characters (they would reach logs, thread names
/// and exported files' comments).
///
/// # Errors
/// 422 naming `name`.
///
/// The same rule as a JSON Schema pattern: [`NAME_PATTERN`].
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

/// One field a change made to a session's parameters, old → new.
#[derive(Debug, Clone, PartialEq, serde::Serialize, utoipa::ToSchema)]
pub struct FieldChange {
    /// Its path in the session's document, dotted
    /// (`robustness.force_deadband_n`).
    pub field: String,
    /// Its value before (`null`: none); any JSON value.
    pub from: Value,
    /// Its value after (`null`: none); any JSON value.
    pub to: Value,
}

/// The most fields one change lists (a whole new path is one field).
const MAX_FIELDS: usize = 64;

/// Appends to `out` every field where `old` and `new` differ, by its path
/// under `at` (`robustness.force_deadband_n`), old → new: objects field by
/// field, anything else (numbers, arrays, text) whole.
pub fn diff(at: &str, old: &Value, new: &Value, out: &mut Vec<FieldChange>) {
    if out.len() >= MAX_FIELDS || old == new {
        return;
    }
    match (old, new) {
        (Value::Object(a), Value::Object(b)) => {
            let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let path = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                diff(
                    &path,
                    a.get(k).unwrap_or(&Value::Null),
                    b.get(k).unwrap_or(&Value::Null),
                    out,
                );
            }
        }
        _ => out.push(FieldChange {
            field: at.to_owned(),
            from: old.clone(),
            to: new.clone(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::{FieldChange, diff};
    use serde_json::json;

    #[test]
    fn a_change_lists_every_field_old_to_new() {
        let old = json!({"learning_rate_m_n": 0.08, "robustness": {"force_deadband_n": 0.02, "q_filter_m": null}, "path": [1, 2]});
        let new = json!({"learning_rate_m_n": 0.12, "robustness": {"force_deadband_n": 0.02, "q_filter_m": 0.01}, "path": [1, 3]});
        let mut out = Vec::new();
        diff("", &old, &new, &mut out);
        let out: Vec<_> = out.iter().map(|c: &FieldChange| json!(c)).collect();
        assert_eq!(
            out,
            vec![
                json!({"field": "learning_rate_m_n", "from": 0.08, "to": 0.12}),
                json!({"field": "path", "from": [1, 2], "to": [1, 3]}),
                json!({"field": "robustness.q_filter_m", "from": null, "to": 0.01}),
            ]
        );
        let mut none = Vec::new();
        diff("", &old, &old, &mut none);
        assert!(none.is_empty());
    }
}
