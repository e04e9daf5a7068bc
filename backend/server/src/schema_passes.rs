//! Passes over the OpenAPI document where its derives say less than the
//! server reads: an internally tagged variant's struct inlined, every
//! object a client sends closed.

/// An internally tagged enum's variant that holds a struct (serde's
/// `Teacher(TeacherSpec)` under `"kind": "teacher"`) is derived as
/// `allOf: [$ref, {kind}]`: a contradiction where the struct refuses
/// unknown fields (its `additionalProperties: false` refuses the `kind`),
/// and a union that client generators do not read. Each becomes the
/// struct's own object with the `kind` in it, as serde reads it.
pub(crate) fn inline_tagged_variants(doc: &mut serde_json::Value) {
    use serde_json::Value;
    let schemas = doc["components"]["schemas"].clone();
    fn walk(v: &mut Value, schemas: &Value) {
        match v {
            Value::Object(map) => {
                if let Some(inlined) = map.get("allOf").and_then(|all| tagged(all, schemas)) {
                    let description = map.get("description").cloned();
                    *v = inlined;
                    if let (Some(d), Value::Object(o)) = (description, &mut *v) {
                        o.insert("description".into(), d);
                    }
                    return;
                }
                map.values_mut().for_each(|x| walk(x, schemas));
            }
            Value::Array(items) => items.iter_mut().for_each(|x| walk(x, schemas)),
            _ => {}
        }
    }
    /// `[{$ref}, {properties: {kind}, required: [kind]}]` as one object.
    fn tagged(all: &Value, schemas: &Value) -> Option<Value> {
        let [a, b] = all.as_array()?.as_slice() else {
            return None;
        };
        let name = a["$ref"].as_str()?.strip_prefix("#/components/schemas/")?;
        let tag = b["properties"].as_object().filter(|p| p.len() == 1)?;
        let mut out = schemas.get(name)?.clone();
        let out_map = out.as_object_mut()?;
        out_map.get("properties")?;
        for (key, schema) in tag {
            out_map["properties"][key.as_str()] = schema.clone();
            match out_map.get_mut("required").and_then(Value::as_array_mut) {
                Some(required) => required.insert(0, Value::from(key.as_str())),
                None => {
                    out_map.insert("required".into(), Value::from(vec![key.as_str()]));
                }
            }
        }
        Some(out)
    }
    walk(doc, &schemas);
}

/// The schemas a client sends: every request body's, and the live
/// stream's message (not a body: a WebSocket's text).
fn request_schemas(doc: &serde_json::Value) -> std::collections::BTreeSet<String> {
    use serde_json::Value;
    fn refs(v: &Value, out: &mut Vec<String>) {
        match v {
            Value::Object(map) => {
                if let Some(r) = map.get("$ref").and_then(Value::as_str)
                    && let Some(name) = r.strip_prefix("#/components/schemas/")
                {
                    out.push(name.to_owned());
                }
                map.values().for_each(|x| refs(x, out));
            }
            Value::Array(items) => items.iter().for_each(|x| refs(x, out)),
            _ => {}
        }
    }
    let mut todo = vec!["LiveClientMessage".to_owned()];
    for item in doc["paths"]
        .as_object()
        .into_iter()
        .flat_map(|p| p.values())
    {
        for op in item.as_object().into_iter().flat_map(|o| o.values()) {
            refs(&op["requestBody"], &mut todo);
        }
    }
    let mut seen = std::collections::BTreeSet::new();
    while let Some(name) = todo.pop() {
        if seen.insert(name.clone()) {
            refs(&doc["components"]["schemas"][&name], &mut todo);
        }
    }
    seen
}

/// Every object a client sends is read by a type that refuses unknown
/// fields (`deny_unknown_fields`, the server's rule for every input): the
/// derive says so of a struct, not of an internally tagged enum's struct
/// variants (`{"kind": "sines", …}`), which a generator of schema-valid
/// bodies then fills with extra properties the server refuses. Each such
/// object says it is closed. A `not` is left as it is (closing it would
/// widen what it refuses).
pub(crate) fn close_request_objects(doc: &mut serde_json::Value) {
    use serde_json::Value;
    fn close(v: &mut Value) {
        match v {
            Value::Object(map) => {
                if map.contains_key("properties") && !map.contains_key("additionalProperties") {
                    map.insert("additionalProperties".into(), false.into());
                }
                for (key, x) in map.iter_mut() {
                    if key != "not" {
                        close(x);
                    }
                }
            }
            Value::Array(items) => items.iter_mut().for_each(close),
            _ => {}
        }
    }
    for name in request_schemas(doc) {
        close(&mut doc["components"]["schemas"][&name]);
    }
}

#[cfg(test)]
mod tests {
    /// Every object a client sends is closed (`additionalProperties`
    /// said), as the server reads it: a tagged variant's extra field is
    /// refused, so the document must not allow it.
    #[test]
    fn every_object_a_client_sends_is_closed() {
        let doc = crate::openapi::document();
        let names = super::request_schemas(&doc);
        for name in [
            "SpatialFunction",
            "Shape",
            "PlannedSpeed",
            "EnvironmentSpec",
            "LiveClientMessage",
        ] {
            assert!(names.contains(name), "{name} is sent");
        }
        fn open(v: &serde_json::Value, at: String, out: &mut Vec<String>) {
            match v {
                serde_json::Value::Object(map) => {
                    if map.contains_key("properties") && !map.contains_key("additionalProperties") {
                        out.push(at.clone());
                    }
                    for (k, x) in map.iter().filter(|(k, _)| *k != "not") {
                        open(x, format!("{at}/{k}"), out);
                    }
                }
                serde_json::Value::Array(items) => {
                    for (i, x) in items.iter().enumerate() {
                        open(x, format!("{at}[{i}]"), out);
                    }
                }
                _ => {}
            }
        }
        let mut found = Vec::new();
        for name in &names {
            open(
                &doc["components"]["schemas"][name],
                name.clone(),
                &mut found,
            );
        }
        assert!(found.is_empty(), "open objects: {found:?}");
        let sines = &doc["components"]["schemas"]["SpatialFunction"]["oneOf"];
        assert!(
            sines
                .as_array()
                .unwrap()
                .iter()
                .all(|v| v["additionalProperties"] == false),
            "{sines}"
        );
    }
}
