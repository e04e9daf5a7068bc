//! The bounds the OpenAPI document states for a session's numbers are the
//! server's own: past one the server refuses the field, within one it does
//! not (the UI's forms check them from the document).

use super::*;

/// A JSON Schema of the document, its `$ref`s followed.
fn resolve<'a>(doc: &'a Value, schema: &'a Value) -> &'a Value {
    match schema.get("$ref").and_then(Value::as_str) {
        Some(r) => {
            let name = r.trim_start_matches("#/components/schemas/");
            resolve(doc, &doc["components"]["schemas"][name])
        }
        None => schema,
    }
}

/// The object schema that describes `value`: the schema itself, or of its
/// `oneOf` the one whose `kind` is the value's.
fn object_schema<'a>(doc: &'a Value, schema: &'a Value, value: &Value) -> Option<&'a Value> {
    let schema = resolve(doc, schema);
    if schema.get("properties").is_some() {
        return Some(schema);
    }
    let kind = value.get("kind")?;
    schema["oneOf"].as_array()?.iter().find_map(|s| {
        let s = object_schema(doc, s, value)?;
        (s["properties"]["kind"]["enum"].as_array()?.contains(kind)).then_some(s)
    })
}

/// A bound the document states for one number: the value just past it
/// (refused) and one within it that no other rule refuses — at an
/// inclusive bound the bound itself, past an exclusive one half-way to
/// the preset's value (a grid cell far smaller than the preset's is
/// refused by the path's length, a rule of two fields).
#[derive(Debug)]
struct Bound {
    field: String,
    outside: Value,
    inside: Value,
}

/// Every bound the schemas under `schema` state for the numbers of `value`
/// (an object of the document), by field path from `at`.
fn bounds(doc: &Value, schema: &Value, value: &Value, at: &str, out: &mut Vec<Bound>) {
    let Some(schema) = object_schema(doc, schema, value) else {
        return;
    };
    let Some(properties) = schema["properties"].as_object() else {
        return;
    };
    for (name, property) in properties {
        let field = if at.is_empty() {
            name.clone()
        } else {
            format!("{at}.{name}")
        };
        let property = resolve(doc, property);
        match value.get(name) {
            Some(inner @ Value::Object(_)) => {
                bounds(doc, property, inner, &field, out);
                continue;
            }
            Some(Value::Array(items)) => {
                let schema = resolve(doc, &property["items"]);
                for (i, item) in items.iter().enumerate().filter(|(_, v)| v.is_object()) {
                    bounds(doc, schema, item, &format!("{field}[{i}]"), out);
                }
                continue;
            }
            _ => {}
        }
        let integer = property["type"] == "integer";
        let step = |b: f64| {
            if integer {
                1.0
            } else {
                (b.abs() * 1e-6).max(1e-9)
            }
        };
        let number = |x: f64| if integer { json!(x as i64) } else { json!(x) };
        let mut add = |outside: f64, inside: f64| {
            out.push(Bound {
                field: field.clone(),
                outside: number(outside),
                inside: number(inside),
            });
        };
        if let Some(b) = property["exclusiveMinimum"].as_f64() {
            let given = value.get(name).and_then(Value::as_f64).filter(|v| *v > b);
            add(
                b,
                given.map_or(
                    b + step(b),
                    |v| if integer { b + 1.0 } else { 0.5 * (b + v) },
                ),
            );
        }
        if let Some(b) = property["minimum"].as_f64() {
            add(b - step(b), b);
        }
        if let Some(b) = property["maximum"].as_f64() {
            add(b + step(b), b);
        }
    }
}

/// `value` with the number at `field` (`a.b[2].c`) set to `x`.
fn with_number(value: &Value, field: &str, x: &Value) -> Value {
    let mut out = value.clone();
    let pointer: String = field
        .split('.')
        .map(|key| match key.split_once('[') {
            Some((key, index)) => format!("/{key}/{}", index.trim_end_matches(']')),
            None => format!("/{key}"),
        })
        .collect();
    let (parent, last) = pointer.rsplit_once('/').unwrap();
    out.pointer_mut(parent).unwrap()[last] = x.clone();
    out
}

#[tokio::test]
async fn every_bound_the_document_states_for_a_session_is_the_one_the_server_checks() {
    let app = app("bounds").await;
    let doc = silc_server::openapi::document();
    let schema = json!({"$ref": "#/components/schemas/ScenarioConfig"});
    let (_, _, presets) = send(&app, "GET", "/api/v1/presets", None).await;
    let mut checked = 0;
    for preset in presets.as_array().unwrap() {
        let scenario = &preset["scenario"];
        let mut found = Vec::new();
        bounds(&doc, &schema, scenario, "", &mut found);
        for b in &found {
            let create = |x: &Value, n: &str| {
                json!({"name": format!("{} {} {n}", preset["name"], b.field), "robot_id": 1,
                       "scenario": with_number(scenario, &b.field, x)})
            };
            let (status, _, body) = send(
                &app,
                "POST",
                "/api/v1/sessions",
                Some(create(&b.outside, "out")),
            )
            .await;
            assert_eq!(
                status,
                StatusCode::UNPROCESSABLE_ENTITY,
                "{} = {}: {body}",
                b.field,
                b.outside
            );
            assert_eq!(
                body["error"]["field"],
                format!("scenario.{}", b.field),
                "{} = {}: {body}",
                b.field,
                b.outside
            );
            let (status, _, body) = send(
                &app,
                "POST",
                "/api/v1/sessions",
                Some(create(&b.inside, "in")),
            )
            .await;
            assert!(
                status == StatusCode::CREATED
                    || body["error"]["field"] != format!("scenario.{}", b.field),
                "{} = {} is within the document's bound, yet refused: {body}",
                b.field,
                b.inside
            );
            checked += 1;
        }
    }
    // The learner's, the impedance's, the robustness tools', the run's.
    assert!(
        checked >= 20 * presets.as_array().unwrap().len(),
        "{checked} bounds checked"
    );
}
