//! Trials as recordings for the tools robotics people use: `GET
//! …/trials/{n}/export?format=…` and `GET …/sessions/{id}/export?format=…`,
//! as MCAP with Protobuf messages (`mcap`: Foxglove, rerun; written by
//! `silc_export::mcap`) or as a ROS 2 bag (`rosbag2`: a tar of the bag's
//! folder, CDR messages of standard ROS types, for `ros2 bag play` and the
//! `rosbags` reader; written by `silc_export::rosbag`).

use std::sync::Arc;

use axum::extract::{Path, Query, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use serde::Deserialize;
use silc_export::mcap::{EventRecord, Recording, Solid, TrialRecord, write_mcap};
use silc_export::rosbag::{tar, write_rosbag2};
use silc_learner::Profile;
use silc_sim::{Obstacle, Shape};
use silc_storage::Storage;

use crate::error::{ApiError, ApiResult, ErrorBody};
use crate::state::{AppRef, AppState};

/// The most samples one recording holds (an hour at 1 kHz), so that its
/// size is bounded.
pub const MAX_RECORDED_SAMPLES: i64 = 3_600_000;

/// `?format=mcap` or `?format=rosbag2`.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct RecordingQuery {
    /// `mcap` (Protobuf messages: Foxglove, rerun) or `rosbag2` (a tar of a
    /// rosbag2 folder: `metadata.yaml` and an MCAP file of CDR-encoded ROS 2
    /// messages, for `ros2 bag play`).
    #[param(pattern = "^(mcap|rosbag2)$")]
    pub format: String,
}

/// The media type of MCAP files.
pub const MCAP_MEDIA_TYPE: &str = "application/x-mcap";
/// The media type of a rosbag2 folder in a tar archive.
pub const TAR_MEDIA_TYPE: &str = "application/x-tar";

/// A recording's format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecordingFormat {
    Mcap,
    Rosbag2,
}

impl RecordingFormat {
    /// # Errors
    /// A name that is neither (422 naming `format`).
    pub fn parse(name: &str) -> ApiResult<Self> {
        match name {
            "mcap" => Ok(Self::Mcap),
            "rosbag2" => Ok(Self::Rosbag2),
            other => Err(ApiError::invalid(
                "format",
                format!("{other:?}: a recording is written as mcap or rosbag2"),
            )),
        }
    }

    /// The file's name for `stem`, and its media type.
    pub fn file(self, stem: &str) -> (String, &'static str) {
        match self {
            Self::Mcap => (format!("{stem}.mcap"), MCAP_MEDIA_TYPE),
            Self::Rosbag2 => (format!("{stem}.tar"), TAR_MEDIA_TYPE),
        }
    }
}

/// A trial as an MCAP file: its samples, its learned profile, the session's
/// paths and obstacles and events up to it.
#[utoipa::path(get, path = "/api/v1/sessions/{id}/trials/{n}/export",
    params(("id" = i64, Path), ("n" = i64, Path), RecordingQuery),
    responses((status = 200, description = "the MCAP file, or the rosbag2 folder as a tar", content((Vec<u8> = "application/x-mcap"), (Vec<u8> = "application/x-tar"))),
              (status = 404, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn trial_recording(
    State(state): AppRef,
    Path((id, n)): Path<(i64, i64)>,
    q: Result<Query<RecordingQuery>, axum::extract::rejection::QueryRejection>,
) -> ApiResult<Response> {
    let format = check_format(q)?;
    let stem = format!("silc-session{id}-trial{n}");
    let c = recording(&state.storage, id, Some(n)).await?;
    recording_response(c, format, stem).await
}

/// A whole session as an MCAP file: every trial (history too), each on
/// the robot's clock from its start.
#[utoipa::path(get, path = "/api/v1/sessions/{id}/export",
    params(("id" = i64, Path), RecordingQuery),
    responses((status = 200, description = "the MCAP file, or the rosbag2 folder as a tar", content((Vec<u8> = "application/x-mcap"), (Vec<u8> = "application/x-tar"))),
              (status = 404, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub async fn session_recording(
    State(state): AppRef,
    Path(id): Path<i64>,
    q: Result<Query<RecordingQuery>, axum::extract::rejection::QueryRejection>,
) -> ApiResult<Response> {
    let format = check_format(q)?;
    let c = recording(&state.storage, id, None).await?;
    recording_response(c, format, format!("silc-session{id}")).await
}

fn check_format(
    q: Result<Query<RecordingQuery>, axum::extract::rejection::QueryRejection>,
) -> ApiResult<RecordingFormat> {
    let Query(q) = q.map_err(|e| ApiError::from_query(&e))?;
    RecordingFormat::parse(&q.format)
}

/// The recording as a download: encoded on the blocking pool (a long
/// session is work), named `stem` with the format's extension.
async fn recording_response(
    c: Collected,
    format: RecordingFormat,
    stem: String,
) -> ApiResult<Response> {
    let (name, media) = format.file(&stem);
    let bytes = tokio::task::spawn_blocking(move || c.encode(format, &stem))
        .await
        .map_err(|e| ApiError::internal(e.to_string()))??;
    Ok((
        [
            (header::CONTENT_TYPE, media.to_owned()),
            (
                header::CONTENT_DISPOSITION,
                format!("attachment; filename=\"{name}\""),
            ),
        ],
        bytes,
    )
        .into_response())
}

/// What a recording is written from, read from the storage.
pub struct Collected {
    session: silc_storage::Session,
    trials: Vec<silc_storage::Trial>,
    samples: Vec<Vec<silc_learner::TrialSample>>,
    profiles: Vec<Option<Vec<Profile>>>,
    accepted: Vec<(i64, Vec<Profile>)>,
    events: Vec<EventRecord>,
    obstacles: Vec<Solid>,
    initial: Option<Vec<Profile>>,
}

/// Session `id` (only trial `only`, if given), ready to be written.
///
/// # Errors
/// No such session or trial; more samples than a recording holds; stored
/// data that cannot be read.
pub async fn recording(storage: &Storage, id: i64, only: Option<i64>) -> ApiResult<Collected> {
    let session = storage.session(id).await?;
    let mut trials = storage.trials(id).await?;
    if let Some(n) = only {
        trials.retain(|t| t.number == n);
        if trials.is_empty() {
            return Err(ApiError::not_found(format!(
                "session {id} has no trial {n}"
            )));
        }
    }
    let total: i64 = trials.iter().map(|t| t.samples).sum();
    if total > MAX_RECORDED_SAMPLES {
        return Err(ApiError::invalid(
            "n",
            format!(
                "{total} samples; a recording holds at most {MAX_RECORDED_SAMPLES}: export trial by trial"
            ),
        ));
    }
    let until = trials.last().and_then(|t| t.ended_at.clone());
    let mut samples = Vec::with_capacity(trials.len());
    let mut profiles = Vec::with_capacity(trials.len());
    for t in &trials {
        samples.push(storage.samples(t.id).await?);
        profiles.push(storage.profile(id, t.number).await.ok());
    }
    let accepted = storage
        .accepted_paths(id)
        .await?
        .into_iter()
        .filter_map(|a| {
            let offsets: Vec<Profile> = serde_json::from_value(a.path["profiles"].clone()).ok()?;
            Some((a.version, offsets))
        })
        .collect();
    let events = storage
        .events(id)
        .await?
        .into_iter()
        // A trial's recording has the events up to its end.
        .filter(|e| until.as_ref().is_none_or(|u| only.is_none() || e.at <= *u))
        .map(|e| EventRecord {
            unix_ns: unix_ns(&e.at),
            text: if e.detail == "{}" {
                e.kind
            } else {
                format!("{}: {}", e.kind, e.detail)
            },
        })
        .collect();
    let obstacles = storage
        .obstacles(id)
        .await?
        .into_iter()
        .filter_map(|o| serde_json::from_value::<Obstacle>(o.obstacle).ok())
        .map(|o| solid(&o.shape))
        .collect();
    let initial = match &session.config.initial_path_m {
        Some(functions) => {
            let path = silc_learner::NominalPath::new(&session.config.path)?;
            let grid = session.config.space_grid(&path)?;
            Some(
                functions
                    .iter()
                    .map(|f| Profile::from_fn(grid, |s| f.eval(s)))
                    .collect(),
            )
        }
        None => None,
    };
    Ok(Collected {
        session,
        trials,
        samples,
        profiles,
        accepted,
        events,
        obstacles,
        initial,
    })
}

impl Collected {
    /// The recording's file in `format`: the MCAP file, or the rosbag2
    /// folder `stem` as a tar.
    ///
    /// # Errors
    /// A stored path that cannot be built, the writer failing.
    pub fn encode(self, format: RecordingFormat, stem: &str) -> ApiResult<Vec<u8>> {
        self.written(|r| match format {
            RecordingFormat::Mcap => write_mcap(r),
            RecordingFormat::Rosbag2 => write_rosbag2(r, stem).and_then(|bag| tar(&bag)),
        })
    }

    /// What `write` makes of the recording (a writer of `silc_export`).
    ///
    /// # Errors
    /// As [`Self::encode`].
    pub fn written<T>(
        self,
        write: impl FnOnce(&Recording<'_>) -> Result<T, silc_export::ExportError>,
    ) -> ApiResult<T> {
        let Self {
            session,
            trials,
            samples,
            profiles,
            accepted,
            events,
            obstacles,
            initial,
        } = self;
        let records = trials
            .iter()
            .zip(&samples)
            .zip(&profiles)
            .map(|((t, s), p)| TrialRecord {
                number: u32::try_from(t.number).unwrap_or(u32::MAX),
                started_unix_ns: unix_ns(&t.started_at),
                outcome: match &t.abort_reason {
                    Some(r) => format!("{} ({}), {r}", t.status.as_str(), t.kind.as_str()),
                    None => format!("{} ({})", t.status.as_str(), t.kind.as_str()),
                },
                samples: s,
                profile: p.as_deref(),
            })
            .collect();
        let r = Recording {
            session_id: session.id,
            session_name: &session.name,
            path: &session.config.path,
            initial,
            accepted,
            obstacles,
            trials: records,
            events,
        };
        write(&r).map_err(|e| ApiError::internal(e.to_string()))
    }
}

/// An obstacle as a solid in the session's plane (z = 0), 5 cm thick.
fn solid(shape: &Shape) -> Solid {
    match *shape {
        Shape::Rectangle { center_m, size_m } => Solid::Box {
            center_m: [center_m[0], center_m[1], 0.0],
            size_m: [size_m[0], size_m[1], 0.05],
        },
        Shape::Circle { center_m, radius_m } => Solid::Cylinder {
            center_m: [center_m[0], center_m[1], 0.0],
            radius_m,
        },
    }
}

/// `YYYY-MM-DDTHH:MM:SS.mmmZ` (the storage's times) in ns since the Unix
/// epoch; 0 for anything else.
pub fn unix_ns(at: &str) -> u64 {
    let num = |r: std::ops::Range<usize>| at.get(r).and_then(|s| s.parse::<i64>().ok());
    let (Some(y), Some(mo), Some(d), Some(h), Some(mi)) =
        (num(0..4), num(5..7), num(8..10), num(11..13), num(14..16))
    else {
        return 0;
    };
    let secs: f64 = at
        .get(17..)
        .map(|s| s.trim_end_matches('Z'))
        .and_then(|s| s.parse().ok())
        .unwrap_or(0.0);
    // Days from the civil date (Howard Hinnant's algorithm).
    let y = if mo <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (mo + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    let whole = days * 86_400 + h * 3600 + mi * 60;
    u64::try_from(whole).map_or(0, |w| w * 1_000_000_000 + (secs * 1e9).round() as u64)
}

/// The routes of this resource, under `/api/v1`.
pub fn router() -> axum::Router<Arc<AppState>> {
    axum::Router::new()
        .route("/sessions/{id}/trials/{n}/export", get(trial_recording))
        .route("/sessions/{id}/export", get(session_recording))
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_storages_times_are_read_as_unix_time() {
        assert_eq!(super::unix_ns("1970-01-01T00:00:00.000Z"), 0);
        assert_eq!(
            super::unix_ns("2026-12-18T00:04:32.013Z"),
            1_797_552_272_013_000_000
        );
        assert_eq!(super::unix_ns("garbage"), 0);
    }
}
