//! The field a JSON body's shape error is about, down to the leaf.
//!
//! `serde_path_to_error` follows a body into structs, lists and maps, but
//! not into an internally tagged enum (`{"kind": "surface", …}`: a robot,
//! a speed profile, an environment, a function): serde buffers the enum's
//! object before it knows the variant, and what fails inside is reported
//! at the enum's path, without the field (an upstream limitation,
//! dtolnay/path-to-error#1). A missing field is reported at the object
//! that lacks it, without its name. This module finishes the path from the
//! body itself: serde's message quotes what it found (`invalid type:
//! string "q", expected f64`, `unknown field `adress``, `invalid length
//! 2`), and the one place under the reported path that holds it is the
//! field at fault. Where no place or more than one matches, the reported
//! path stands.

use serde::de::Unexpected;
use serde_json::Value;
use serde_path_to_error::{Path, Segment};

/// What reads a body again: serde's message for it, or `None` when it
/// reads. It tells which of several objects that lack a missing field is
/// the one meant to have it.
pub type Probe<'a> = &'a dyn Fn(&Value) -> Option<String>;

/// The path of the field at fault: `path` (where serde stopped) finished
/// from `body` and serde's `message`, or `None` for the body itself.
pub fn at_fault(body: &Value, path: &Path, message: &str, probe: Probe<'_>) -> Option<String> {
    let mut here = path_string(path);
    let rest = steps_to(body, path).and_then(|to| locate(body, &to, message, probe));
    if let Some(rest) = rest {
        here = join(&here, &rest);
    }
    (!here.is_empty()).then_some(here)
}

/// The bodies probed for one missing field at most (each read once more).
const MAX_PROBES: usize = 16;

/// The bodies probed are at most this long (bytes, as JSON).
const MAX_PROBED_BODY: usize = 64 * 1024;

/// `path` as `a.b[2].c` (empty at the top), as `serde_path_to_error`
/// writes it.
fn path_string(path: &Path) -> String {
    let mut out = String::new();
    for segment in path.iter() {
        match segment {
            Segment::Seq { index } => out.push_str(&format!("[{index}]")),
            Segment::Map { key } | Segment::Enum { variant: key } => {
                out = join(&out, key);
            }
            Segment::Unknown => out = join(&out, "?"),
        }
    }
    out
}

fn join(base: &str, rest: &str) -> String {
    if base.is_empty() || rest.is_empty() || rest.starts_with('[') {
        format!("{base}{rest}")
    } else {
        format!("{base}.{rest}")
    }
}

/// One step into a JSON value.
#[derive(Debug, Clone)]
enum Step {
    Key(String),
    Index(usize),
}

/// The steps from `body` to the value at `path`, where the path is one
/// through it.
fn steps_to(body: &Value, path: &Path) -> Option<Vec<Step>> {
    let mut here = body;
    let mut steps = Vec::new();
    for segment in path.iter() {
        here = match (segment, here) {
            (Segment::Seq { index }, Value::Array(items)) => {
                steps.push(Step::Index(*index));
                items.get(*index)?
            }
            (Segment::Map { key }, Value::Object(fields)) => {
                steps.push(Step::Key(key.clone()));
                fields.get(key)?
            }
            // An externally tagged enum's variant is a level of the JSON
            // (`{"variant": {…}}`); a tagged or untagged one's is not.
            (Segment::Enum { variant }, Value::Object(fields)) if fields.len() == 1 => {
                match fields.get(variant) {
                    Some(inner) => {
                        steps.push(Step::Key(variant.clone()));
                        inner
                    }
                    None => here,
                }
            }
            (Segment::Enum { .. }, v) => v,
            // Anything else is not followed.
            _ => return None,
        };
    }
    Some(steps)
}

fn at<'a>(mut value: &'a Value, steps: &[Step]) -> Option<&'a Value> {
    for step in steps {
        value = match step {
            Step::Key(k) => value.get(k)?,
            Step::Index(i) => value.get(i)?,
        };
    }
    Some(value)
}

fn at_mut<'a>(mut value: &'a mut Value, steps: &[Step]) -> Option<&'a mut Value> {
    for step in steps {
        value = match step {
            Step::Key(k) => value.get_mut(k)?,
            Step::Index(i) => value.get_mut(i)?,
        };
    }
    Some(value)
}

/// `steps` as `a.b[2]`, relative to where they start.
fn steps_string(steps: &[Step]) -> String {
    steps.iter().fold(String::new(), |out, step| match step {
        Step::Key(k) => join(&out, k),
        Step::Index(i) => format!("{out}[{i}]"),
    })
}

/// Of the objects under `body` at `to` that lack `name`, the one it is
/// missing from: the one object there is, or the one that, given the field
/// (as `null`), no longer makes `probe` say that it is missing or unknown.
fn lacking(body: &Value, to: &[Step], name: &str, probe: Probe<'_>) -> Option<String> {
    let value = at(body, to)?;
    let mut candidates = Vec::new();
    collect(
        value,
        &mut Vec::new(),
        &|v| v.as_object().is_some_and(|o| !o.contains_key(name)),
        MAX_PROBES + 1,
        &mut candidates,
    );
    if candidates.len() <= 1 {
        return candidates.first().map(|c| steps_string(c));
    }
    let probed = serde_json::to_string(body).map_or(usize::MAX, |b| b.len());
    let quoted = format!("`{name}`");
    let fits: Vec<&Vec<Step>> = if probed <= MAX_PROBED_BODY && candidates.len() <= MAX_PROBES {
        candidates
            .iter()
            .filter(|c| {
                let mut given = body.clone();
                let steps: Vec<Step> = to.iter().chain(c.iter()).cloned().collect();
                if let Some(Value::Object(o)) = at_mut(&mut given, &steps) {
                    o.insert(name.to_owned(), Value::Null);
                }
                probe(&given).is_none_or(|m| !m.contains(&quoted))
            })
            .collect()
    } else {
        Vec::new()
    };
    match fits.as_slice() {
        [one] => Some(steps_string(one)),
        // Not told apart: the object at the path when it lacks it (an
        // enum's own field), as serde reports a struct's.
        _ => candidates
            .iter()
            .find(|c| c.is_empty())
            .map(|_| String::new()),
    }
}

/// Every place under `value` (itself included) where `is` holds, as steps
/// from it; at most `limit` of them (then the walk stops).
fn collect(
    value: &Value,
    here: &mut Vec<Step>,
    is: &dyn Fn(&Value) -> bool,
    limit: usize,
    found: &mut Vec<Vec<Step>>,
) {
    if found.len() >= limit {
        return;
    }
    if is(value) {
        found.push(here.clone());
    }
    match value {
        Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                here.push(Step::Index(i));
                collect(item, here, is, limit, found);
                here.pop();
            }
        }
        Value::Object(fields) => {
            for (key, item) in fields {
                here.push(Step::Key(key.clone()));
                collect(item, here, is, limit, found);
                here.pop();
            }
        }
        _ => {}
    }
}

/// Where under the value at `to` in `body` serde's `message` points,
/// relative to it.
fn locate(body: &Value, to: &[Step], message: &str, probe: Probe<'_>) -> Option<String> {
    let value = at(body, to)?;
    if let Some(name) = quoted_after(message, "missing field ") {
        // The object serde was reading lacks it: the one under the path
        // that does, or of several the one meant to have it.
        return Some(join(&lacking(body, to, name, probe)?, name));
    }
    if let Some(name) = quoted_after(message, "unknown field ") {
        let having = places(value, &|v| {
            v.as_object().is_some_and(|o| o.contains_key(name))
        });
        return Some(join(&only(having)?, name));
    }
    if let Some(found) = message
        .strip_prefix("invalid type: ")
        .or_else(|| message.strip_prefix("invalid value: "))
    {
        // "string \"q\", expected f64": what was found, before ", expected".
        let found = found.split(", expected").next()?;
        return inside_or_here(value, &|v| unexpected(v).iter().any(|u| u == found));
    }
    if let Some(rest) = message.strip_prefix("invalid length ") {
        let length: usize = rest
            .split(|c: char| !c.is_ascii_digit())
            .next()?
            .parse()
            .ok()?;
        // An array's (serde expects "an array of length 3", "a tuple of
        // size 2", "a sequence"), else an object's.
        let of_a_list = ["array", "tuple", "sequence"].iter().any(|w| {
            rest.contains(&format!("expected a {w}")) || rest.contains(&format!("expected an {w}"))
        });
        return inside_or_here(value, &|v| {
            v.as_array().is_some_and(|a| a.len() == length)
                || (!of_a_list && v.as_object().is_some_and(|o| o.len() == length))
        });
    }
    None
}

/// The one place strictly inside `value` where `is` holds; `value` itself
/// (`""`) when none does and it does; `None` when it is not one place.
fn inside_or_here(value: &Value, is: &dyn Fn(&Value) -> bool) -> Option<String> {
    let inside: Vec<String> = places(value, &|v| !std::ptr::eq(v, value) && is(v));
    match inside.len() {
        0 => is(value).then(String::new),
        _ => only(inside),
    }
}

/// The name in backquotes right after `prefix` (serde writes fields as
/// `` `name` ``).
fn quoted_after<'a>(message: &'a str, prefix: &str) -> Option<&'a str> {
    let rest = message.strip_prefix(prefix)?.strip_prefix('`')?;
    rest.split('`').next()
}

/// How serde describes `v` in an "invalid type" message: serde_json's
/// words (it writes the errors of every deserializer here, `null` and
/// floats its own way), and serde's own.
fn unexpected(v: &Value) -> Vec<String> {
    match v {
        Value::Null => vec!["null".to_owned(), Unexpected::Unit.to_string()],
        Value::Bool(b) => vec![Unexpected::Bool(*b).to_string()],
        Value::Number(n) => match (n.as_u64(), n.as_i64(), n.as_f64()) {
            (Some(u), _, _) => vec![Unexpected::Unsigned(u).to_string()],
            (None, Some(i), _) => vec![Unexpected::Signed(i).to_string()],
            (_, _, Some(f)) => vec![
                format!("floating point `{n}`"),
                Unexpected::Float(f).to_string(),
            ],
            _ => Vec::new(),
        },
        Value::String(s) => vec![Unexpected::Str(s).to_string()],
        Value::Array(_) => vec![Unexpected::Seq.to_string()],
        Value::Object(_) => vec![Unexpected::Map.to_string()],
    }
}

/// Every place under `value` (itself included, as "") where `is` holds,
/// as paths relative to it; at most a few, enough to tell one from many.
fn places(value: &Value, is: &dyn Fn(&Value) -> bool) -> Vec<String> {
    let mut found = Vec::new();
    collect(value, &mut Vec::new(), is, 2, &mut found);
    found.iter().map(|steps| steps_string(steps)).collect()
}

fn only(mut places: Vec<String>) -> Option<String> {
    (places.len() == 1).then(|| places.remove(0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;
    use serde_json::json;

    #[derive(Debug, Deserialize)]
    #[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
    #[allow(dead_code)]
    enum Shape {
        Circle { radius_m: f64, centre_m: [f64; 2] },
        Ring { inner: Inner, label: String },
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Inner {
        radius_m: f64,
        label: String,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Body {
        name: String,
        shapes: Vec<Shape>,
        shape: Option<Shape>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
    #[allow(dead_code)]
    enum Placed {
        Here { name: String, at: At },
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct At {
        xyz: [f64; 3],
        rpy: [f64; 3],
    }

    /// The field the error names for `body` read as `T`.
    fn field<T: serde::de::DeserializeOwned + std::fmt::Debug>(body: Value) -> Option<String> {
        let e = serde_path_to_error::deserialize::<_, T>(&body).unwrap_err();
        let probe = |v: &Value| {
            serde_json::from_value::<T>(v.clone())
                .err()
                .map(|e| e.to_string())
        };
        at_fault(&body, e.path(), &e.inner().to_string(), &probe)
    }

    #[test]
    fn a_wrong_value_inside_a_tagged_enum_is_named_to_the_leaf() {
        let body = json!({"name": "a", "shapes": [
            {"kind": "circle", "radius_m": 1.0, "centre_m": [0, 0]},
            {"kind": "circle", "radius_m": "q", "centre_m": [0, 0]}]});
        assert_eq!(field::<Body>(body).as_deref(), Some("shapes[1].radius_m"));
        let body = json!({"name": "a", "shapes": [],
            "shape": {"kind": "ring", "label": "r", "inner": {"radius_m": 2, "label": 7}}});
        assert_eq!(field::<Body>(body).as_deref(), Some("shape.inner.label"));
        // At the top, too (a robot's registration is one).
        let body = json!({"kind": "circle", "radius_m": true, "centre_m": [0, 0]});
        assert_eq!(field::<Shape>(body).as_deref(), Some("radius_m"));
        let body = json!({"kind": "circle", "radius_m": 1, "centre_m": [0, 0, 1]});
        assert_eq!(field::<Shape>(body).as_deref(), Some("centre_m"));
        // Two long, an array and the object of two fields around it: the
        // array (a Franka arm's placement).
        let body = json!({"kind": "here", "name": "n", "at": {"xyz": [0, 0], "rpy": [0, 0, 0]}});
        assert_eq!(field::<Placed>(body).as_deref(), Some("at.xyz"));
        let body = json!({"kind": "here", "name": "n", "at": {}});
        assert_eq!(field::<Placed>(body).as_deref(), Some("at.xyz"));
        let body = json!({"kind": "here", "at": {"xyz": [0, 0, 0], "rpy": [0, 0, 0]}});
        assert_eq!(field::<Placed>(body).as_deref(), Some("name"));
        let body = json!({"kind": "circle", "radius_m": 1, "centre_m": null});
        assert_eq!(field::<Shape>(body).as_deref(), Some("centre_m"));
        let body = json!({"kind": "ring", "label": 2.5e20, "inner": {"radius_m": 1, "label": "i"}});
        assert_eq!(field::<Shape>(body).as_deref(), Some("label"));
        let body = json!({"kind": "ring", "label": "r", "inner": {"radius_m": 1, "label": -3}});
        assert_eq!(field::<Shape>(body).as_deref(), Some("inner.label"));
    }

    #[test]
    fn missing_and_unknown_fields_are_named() {
        let body = json!({"shapes": []});
        assert_eq!(field::<Body>(body).as_deref(), Some("name"));
        let body = json!({"kind": "circle", "centre_m": [0, 0]});
        assert_eq!(field::<Shape>(body).as_deref(), Some("radius_m"));
        let body = json!({"name": "a", "shapes": [
            {"kind": "ring", "label": "r", "inner": {"radius_m": 2}}]});
        assert_eq!(
            field::<Body>(body).as_deref(),
            Some("shapes[0].inner.label")
        );
        let body = json!({"name": "a", "shapes": [{"kind": "ring"}]});
        assert_eq!(field::<Body>(body).as_deref(), Some("shapes[0].inner"));
        // Missing from a nested object inside the enum, which lacks it too:
        // the one that, given it, reads on.
        let body = json!({"kind": "ring", "label": "r", "inner": {}});
        assert_eq!(field::<Shape>(body).as_deref(), Some("inner.radius_m"));
        let body = json!({"kind": "ring", "label": "r", "inner": {"radius_m": 1}});
        assert_eq!(field::<Shape>(body).as_deref(), Some("inner.label"));
        // The enum's own, with a complete nested object that lacks it too.
        let body = json!({"kind": "ring", "inner": {"radius_m": 1, "label": "i"}});
        assert_eq!(field::<Shape>(body).as_deref(), Some("label"));
        let body = json!({"name": "a", "shapes": [{"kind": "ring", "label": "r", "inner": {}},
            {"kind": "ring", "label": "s", "inner": {"radius_m": 1, "label": "i"}}]});
        assert_eq!(
            field::<Body>(body).as_deref(),
            Some("shapes[0].inner.radius_m")
        );
        let body = json!({"kind": "circle", "radius_m": 1, "centre_m": [0, 0], "radus": 1});
        assert_eq!(field::<Shape>(body).as_deref(), Some("radus"));
        let body = json!({"name": "a", "shapes": [], "nme": 1});
        assert_eq!(field::<Body>(body).as_deref(), Some("nme"));
        let body = json!({"name": "a", "shapes": [{"kind": "square"}]});
        assert_eq!(field::<Body>(body).as_deref(), Some("shapes[0].kind"));
    }

    #[derive(Debug, Deserialize)]
    #[allow(dead_code)]
    enum External {
        Point { x_m: f64, shape: Shape },
    }

    #[test]
    fn an_externally_tagged_enum_is_followed_through_its_variant() {
        let body = json!({"Point": {"x_m": "q", "shape": {"kind": "circle", "radius_m": 1, "centre_m": [0, 0]}}});
        assert_eq!(field::<External>(body).as_deref(), Some("Point.x_m"));
        let body = json!({"Point": {"x_m": 1, "shape": {"kind": "circle", "radius_m": "q", "centre_m": [0, 0]}}});
        assert_eq!(
            field::<External>(body).as_deref(),
            Some("Point.shape.radius_m")
        );
    }

    #[test]
    fn an_ambiguous_fault_keeps_the_path_serde_gave() {
        // Two "q"s inside the enum: which one serde read first is not
        // known from the body, so the enum's path stands.
        let body = json!({"name": "a", "shapes": [
            {"kind": "ring", "label": "r", "inner": {"radius_m": "q", "label": "q"}}]});
        assert_eq!(field::<Body>(body).as_deref(), Some("shapes[0]"));
        // A wrong body at the top is the body's own fault.
        assert_eq!(field::<Body>(json!(5)), None);
    }
}
