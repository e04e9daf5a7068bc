//! `/sessions/{id}/trials/{n}/samples`: every sample of a trial, as JSON
//! columns named as [`TrialSample::COLUMNS`](silc_learner::TrialSample::COLUMNS), or CSV.

use std::sync::Arc;

use axum::Router;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use silc_learner::TrialSample;

use crate::error::{ApiError, ApiResult, ErrorBody};
use crate::state::{AppRef, AppState};

/// One control tick of a trial, as the live stream sends it: the fields of
/// the one sample vocabulary ([`TrialSample::COLUMNS`]), units in the names.
/// The second normal axis (`…2…`) is 0 on a 2-D path.
// The document's description of `TrialSample`'s serialised form; a test
// holds the two to the same names.
#[derive(utoipa::ToSchema)]
#[allow(dead_code)]
pub struct Sample {
    /// Time since the trial began (s).
    t_s: f64,
    /// Progress along the path (m).
    s_m: f64,
    /// Speed along the path (m/s).
    speed_m_s: f64,
    /// Offset from the nominal path along the first normal (m), and the second.
    x_m: f64,
    x2_m: f64,
    /// Its rate (m/s).
    v_m_s: f64,
    v2_m_s: f64,
    /// Measured force along each normal (N).
    f_n: f64,
    f2_n: f64,
    /// Reference offset commanded along each normal (m).
    reference_m: f64,
    reference2_m: f64,
    /// The force error along each normal as the learner acted on it (N):
    /// `f − fd` less the tare's bias, within the dead band, 0 while taring
    /// (eq. (21)'s `ef`). Null for samples stored before silc kept it.
    ef_n: Option<f64>,
    ef2_n: Option<f64>,
}

/// Every sample of a trial as columns: `count`, then one array per field of
/// [`Sample`].
#[derive(utoipa::ToSchema)]
#[allow(dead_code)]
pub struct SampleColumns {
    count: usize,
    t_s: Vec<f64>,
    s_m: Vec<f64>,
    speed_m_s: Vec<f64>,
    x_m: Vec<f64>,
    x2_m: Vec<f64>,
    v_m_s: Vec<f64>,
    v2_m_s: Vec<f64>,
    f_n: Vec<f64>,
    f2_n: Vec<f64>,
    reference_m: Vec<f64>,
    reference2_m: Vec<f64>,
    /// Null entries: not recorded (samples stored before silc kept it).
    ef_n: Vec<Option<f64>>,
    ef2_n: Vec<Option<f64>>,
}

/// Every sample of a trial, by columns: `{"count": n, "t_s": […], "s_m":
/// […], …}` (JSON, the default), or CSV with a header row (`Accept:
/// text/csv`). Columns: time, progress, speed, offset, its rate, force,
/// reference and force error as the learner acted on it per normal axis (the second axis is 0 on a 2-D path).
#[utoipa::path(get, path = "/api/v1/sessions/{id}/trials/{n}/samples", params(("id" = i64, Path), ("n" = i64, Path)),
    responses((status = 200, description = "JSON columns, or CSV with a header row (`Accept: text/csv`)", content((SampleColumns = "application/json"), (String = "text/csv"))), (status = 404, body = ErrorBody)))]
pub async fn trial_samples(
    State(state): AppRef,
    Path((id, n)): Path<(i64, i64)>,
    headers: HeaderMap,
) -> ApiResult<Response> {
    state.storage.session(id).await?;
    let t = state.storage.trial(id, n).await?;
    let samples = state.storage.samples(t.id).await?;
    let csv = headers
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|a| a.contains("text/csv"));
    // Formatting 6 million numbers: off the async workers.
    let body = tokio::task::spawn_blocking(move || {
        if csv {
            samples_csv(&samples)
        } else {
            samples_json(&samples)
        }
    })
    .await
    .map_err(|e| ApiError::internal(e.to_string()))?;
    let kind = if csv {
        "text/csv; charset=utf-8"
    } else {
        "application/json"
    };
    Ok(([(header::CONTENT_TYPE, kind)], body).into_response())
}

fn samples_csv(samples: &[TrialSample]) -> Vec<u8> {
    let mut out = Vec::with_capacity(samples.len() * 120 + 128);
    out.extend_from_slice(TrialSample::COLUMNS.join(",").as_bytes());
    out.push(b'\n');
    let mut buf = ryu::Buffer::new();
    for s in samples {
        for (k, v) in s.to_array().iter().enumerate() {
            if k > 0 {
                out.push(b',');
            }
            // Not recorded (a sample stored before `ef_n` was): empty.
            if v.is_finite() {
                out.extend_from_slice(buf.format(*v).as_bytes());
            }
        }
        out.push(b'\n');
    }
    out
}

/// One column as `,"name":[…]`.
fn json_column(samples: &[TrialSample], k: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(samples.len() * 20 + 32);
    out.extend_from_slice(format!(",\"{}\":[", TrialSample::COLUMNS[k]).as_bytes());
    let mut buf = ryu::Buffer::new();
    for (i, s) in samples.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        // Stored samples are finite (the runner refuses others), but for
        // what was not recorded then (`ef_n` before silc kept it): null.
        let v = s.to_array()[k];
        if v.is_finite() {
            out.extend_from_slice(buf.format(v).as_bytes());
        } else {
            out.extend_from_slice(b"null");
        }
    }
    out.push(b']');
    out
}

fn samples_json(samples: &[TrialSample]) -> Vec<u8> {
    // The columns formatted on every core.
    let threads = std::thread::available_parallelism()
        .map_or(1, std::num::NonZero::get)
        .clamp(1, 4);
    let mut columns: Vec<Vec<u8>> = vec![Vec::new(); TrialSample::COLUMNS.len()];
    std::thread::scope(|scope| {
        let chunk = TrialSample::COLUMNS.len().div_ceil(threads);
        for (t, slots) in columns.chunks_mut(chunk).enumerate() {
            let fill = move |slots: &mut [Vec<u8>]| {
                for (j, slot) in slots.iter_mut().enumerate() {
                    *slot = json_column(samples, t * chunk + j);
                }
            };
            // No thread to be had: this one formats them.
            let (tx, rx) = std::sync::mpsc::channel();
            let spawned = std::thread::Builder::new().spawn_scoped(scope, move || {
                let slots = rx.recv().unwrap_or_default();
                fill(slots);
            });
            match spawned {
                Ok(_) => {
                    let _ = tx.send(slots);
                }
                Err(_) => fill(slots),
            }
        }
    });
    let total: usize = columns.iter().map(Vec::len).sum();
    let mut out = Vec::with_capacity(total + 32);
    out.extend_from_slice(format!("{{\"count\":{}", samples.len()).as_bytes());
    for c in &columns {
        out.extend_from_slice(c);
    }
    out.push(b'}');
    out
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    Router::new().route("/sessions/{id}/trials/{n}/samples", get(trial_samples))
}
