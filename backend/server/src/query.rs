//! One rule for query parameters, from one source: a request may carry
//! only the query parameters its operation documents (the OpenAPI
//! document's); any other is refused, 422 naming it, before the handler
//! runs — on every route alike (a `?limit=1` where there is none is not
//! silently ignored).

use std::collections::HashMap;
use std::sync::LazyLock;

use axum::extract::{MatchedPath, Request};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use crate::error::ApiError;

/// Per method and path (as the document writes it, `/api/v1/sessions/{id}`),
/// the query parameters the operation takes.
static DOCUMENTED: LazyLock<HashMap<(String, String), Vec<String>>> = LazyLock::new(|| {
    let doc = crate::openapi::document();
    let mut out = HashMap::new();
    for (path, item) in doc["paths"].as_object().into_iter().flatten() {
        for (method, op) in item.as_object().into_iter().flatten() {
            let names = op["parameters"]
                .as_array()
                .into_iter()
                .flatten()
                .filter(|p| p["in"] == "query")
                .filter_map(|p| p["name"].as_str().map(str::to_owned))
                .collect();
            out.insert((method.to_uppercase(), path.clone()), names);
        }
    }
    out
});

/// The first query parameter of `query` (its keys, percent-decoded) that
/// the operation at `method` `path` does not document, and those it does.
fn unknown(method: &str, path: &str, query: &str) -> Option<(String, &'static [String])> {
    let allowed = DOCUMENTED.get(&(method.to_owned(), path.to_owned()))?;
    form_urlencoded::parse(query.as_bytes())
        .map(|(k, _)| k.into_owned())
        .find(|k| !allowed.contains(k))
        .map(|k| (k, allowed.as_slice()))
}

/// The middleware: refuses a documented operation's request with a query
/// parameter it does not take.
pub async fn known_query(matched: Option<MatchedPath>, request: Request, next: Next) -> Response {
    if let (Some(path), Some(query)) = (matched.as_ref(), request.uri().query())
        && let Some((key, allowed)) = unknown(request.method().as_str(), path.as_str(), query)
    {
        let allowed = if allowed.is_empty() {
            "none".to_owned()
        } else {
            allowed.join(", ")
        };
        return ApiError::invalid(
            key.clone(),
            format!("unknown query parameter {key:?}: this route takes {allowed}"),
        )
        .into_response();
    }
    next.run(request).await
}

#[cfg(test)]
mod tests {
    #[test]
    fn only_the_documented_query_parameters_pass() {
        assert_eq!(
            super::unknown("GET", "/api/v1/sessions", "limit=1&after=2"),
            None
        );
        assert_eq!(
            super::unknown("GET", "/api/v1/robots", "limit=1")
                .map(|u| u.0)
                .as_deref(),
            Some("limit")
        );
        assert_eq!(
            super::unknown("GET", "/api/v1/sessions/{id}/live", "rate_hz=10"),
            None
        );
        assert_eq!(
            super::unknown("GET", "/api/v1/sessions/{id}/live", "rate=10")
                .map(|u| u.0)
                .as_deref(),
            Some("rate")
        );
        assert_eq!(
            super::unknown("GET", "/api/v1/robots", "x%20y=1")
                .map(|u| u.0)
                .as_deref(),
            Some("x y")
        );
        assert_eq!(super::unknown("GET", "/no/such/route", "x=1"), None);
    }
}
