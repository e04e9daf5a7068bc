//! A session's parameters: the teaching model every robot runs, and the
//! world a simulated robot adds to it — stored apart, read and changed by
//! clients as one flat document (the scenario's field names, as `silc
//! simulate --print-config` prints them). A session on a real robot has no
//! world: its document is the model alone.

use serde::Deserialize;
use serde_json::Value;
use silc_learner::TeachingSession;
use silc_sim::{
    EnvironmentSpec, Method, Obstacle, RunOptions, ScenarioConfig, WORLD_FIELDS, WorldSpec,
};

use crate::error::{ApiError, ApiResult};

/// A session's parameters as one flat document, as the OpenAPI document
/// describes it: a simulated robot's scenario (the model and its world),
/// or a real robot's model alone. Its serde form is the two types'; this
/// type is the schema only.
pub struct SessionDocument;

impl utoipa::PartialSchema for SessionDocument {
    fn schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
        use utoipa::ToSchema;
        use utoipa::openapi::{Ref, schema::OneOfBuilder};
        OneOfBuilder::new()
            .item(Ref::from_schema_name(ScenarioConfig::name()))
            .item(Ref::from_schema_name(TeachingSession::name()))
            .description(Some(
                "A session's parameters, flat: on a simulated robot its scenario (the model and \
                 its world), on a real robot the model alone.",
            ))
            .into()
    }
}

impl utoipa::ToSchema for SessionDocument {
    fn schemas(
        schemas: &mut Vec<(
            String,
            utoipa::openapi::RefOr<utoipa::openapi::schema::Schema>,
        )>,
    ) {
        use utoipa::PartialSchema;
        schemas.push((ScenarioConfig::name().into(), ScenarioConfig::schema()));
        ScenarioConfig::schemas(schemas);
        schemas.push((TeachingSession::name().into(), TeachingSession::schema()));
        TeachingSession::schemas(schemas);
    }
}

/// A session's parameters, checked: its model, a simulated robot's world,
/// the obstacles the document carried in its teacher.
#[derive(Debug)]
pub struct Checked {
    pub session: TeachingSession,
    pub world: Option<WorldSpec>,
    pub obstacles: Vec<Obstacle>,
}

impl Checked {
    /// The world as the storage keeps it.
    ///
    /// # Errors
    /// Never in practice (a world always serialises).
    pub fn world_value(&self) -> ApiResult<Option<Value>> {
        self.world
            .as_ref()
            .map(|w| serde_json::to_value(w).map_err(|e| ApiError::internal(e.to_string())))
            .transpose()
    }
}

/// Prefixes the field of an error with `field` (`scenario`, `overrides`).
pub(crate) fn under(field: &str) -> impl Fn(ApiError) -> ApiError + '_ {
    move |mut e| {
        e.field = Some(match e.field.as_deref() {
            None | Some("") => field.to_owned(),
            Some(f) => match f.strip_prefix("scenario") {
                // The simulator names its own fields `scenario.…`.
                Some(rest) => format!("{field}{rest}"),
                None => format!("{field}.{f}"),
            },
        });
        e
    }
}

/// Reads and checks a whole document for a robot that is `simulated` or
/// not. For a real robot the world's fields are dropped (a preset's or a
/// whole scenario's world simulates the preset, not this robot), a
/// person's pace with them; everything a trial would refuse is refused
/// now, named `field.…` as the client sent it.
///
/// # Errors
/// The first field at fault, 422.
pub fn check_document(mut doc: Value, simulated: bool, field: &str) -> ApiResult<Checked> {
    if !doc.is_object() {
        return Err(ApiError::invalid(
            field,
            "must be an object of scenario fields",
        ));
    }
    if simulated {
        let mut scenario: ScenarioConfig = crate::error::parse_value(doc).map_err(under(field))?;
        scenario
            .prepare(Method::Silc, RunOptions::default())
            .and_then(|p| p.world())
            .map_err(|e| under(field)(ApiError::from(e)))?;
        let obstacles = match &mut scenario.environment {
            EnvironmentSpec::Teacher(t) => std::mem::take(&mut t.obstacles),
            EnvironmentSpec::Surface { .. } => Vec::new(),
        };
        return Ok(Checked {
            session: scenario.session(),
            world: Some(scenario.world_spec()),
            obstacles,
        });
    }
    if let Some(map) = doc.as_object_mut() {
        for key in WORLD_FIELDS {
            map.remove(*key);
        }
        if is_persons_pace(map.get("speed")) {
            map.remove("speed");
        }
    }
    let session: TeachingSession = crate::error::parse_value(doc).map_err(under(field))?;
    session
        .validate()
        .map_err(|e| under(field)(ApiError::from(e)))?;
    Ok(Checked {
        session,
        world: None,
        obstacles: Vec::new(),
    })
}

/// A pace that only a simulated person walks.
fn is_persons_pace(speed: Option<&Value>) -> bool {
    speed.and_then(|s| s.get("kind")).and_then(Value::as_str) == Some(silc_sim::speed::HUMAN_LIKE)
}

/// Checks the overrides a client gives for a robot of `kind` (`simulated`
/// or not): an object, and on a robot with no simulated world none of the
/// world's fields.
///
/// # Errors
/// 422 naming the field.
pub fn check_overrides(overrides: &Value, kind: &str, simulated: bool) -> ApiResult<()> {
    let Some(map) = overrides.as_object() else {
        return Err(ApiError::invalid(
            "overrides",
            "must be an object of scenario fields",
        ));
    };
    if simulated {
        return Ok(());
    }
    if let Some(key) = WORLD_FIELDS.iter().find(|k| map.contains_key(**k)) {
        return Err(ApiError::invalid(
            format!("overrides.{key}"),
            format!(
                "{} has no simulated world: this field is the simulator's",
                silc_robot::a_robot_of(kind)
            ),
        ));
    }
    if is_persons_pace(map.get("speed")) {
        return Err(ApiError::invalid(
            "overrides.speed",
            format!(
                "a person's pace is simulated; {} is told a planned pace (linear, constant or table)",
                silc_robot::a_robot_of(kind)
            ),
        ));
    }
    Ok(())
}

/// The scenario of a stored session on a simulated robot, its obstacles in
/// its teacher; `None` for a session with no world.
///
/// # Errors
/// A stored world that cannot be read (500).
pub fn scenario_of(
    s: &silc_storage::Session,
    obstacles: &[Obstacle],
) -> ApiResult<Option<ScenarioConfig>> {
    let Some(world) = &s.world else {
        return Ok(None);
    };
    let world = WorldSpec::deserialize(world)
        .map_err(|e| ApiError::internal(format!("stored world unreadable: {e}")))?;
    let mut scenario = ScenarioConfig::from_parts(s.config.clone(), world)
        .map_err(|e| ApiError::internal(format!("stored session unreadable: {e}")))?;
    if let EnvironmentSpec::Teacher(t) = &mut scenario.environment {
        t.obstacles = obstacles.to_vec();
    }
    Ok(Some(scenario))
}

/// The scenario of a session that must have a world (a simulated robot's).
///
/// # Errors
/// A session with no world: 409 with `what` needs one.
pub fn simulated_scenario(
    s: &silc_storage::Session,
    obstacles: &[Obstacle],
    what: &str,
) -> ApiResult<ScenarioConfig> {
    scenario_of(s, obstacles)?.ok_or_else(|| {
        ApiError::conflict(
            "no_world",
            format!(
                "{what} needs a simulated world, and session {} is on a real robot",
                s.id
            ),
        )
    })
}

/// The flat document of a stored session: its scenario on a simulated
/// robot, its model alone on a real one.
///
/// # Errors
/// A stored world that cannot be read (500).
pub fn document(s: &silc_storage::Session, obstacles: &[Obstacle]) -> ApiResult<Value> {
    let value = match scenario_of(s, obstacles)? {
        Some(scenario) => serde_json::to_value(&scenario),
        None => serde_json::to_value(&s.config),
    };
    value.map_err(|e| ApiError::internal(e.to_string()))
}

/// [`document`] of a stored session with its stored obstacles.
///
/// # Errors
/// A database error, a stored obstacle or world that cannot be read.
pub async fn stored_document(
    storage: &silc_storage::Storage,
    s: &silc_storage::Session,
) -> ApiResult<Value> {
    let obstacles = storage
        .obstacles(s.id)
        .await?
        .into_iter()
        .map(|o| {
            serde_json::from_value(o.obstacle)
                .map_err(|e| ApiError::internal(format!("stored obstacle unreadable: {e}")))
        })
        .collect::<ApiResult<Vec<Obstacle>>>()?;
    document(s, &obstacles)
}
