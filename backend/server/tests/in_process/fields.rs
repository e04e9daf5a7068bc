//! Fields named as the request has them, and values a robot's cell or
//! its limits would refuse at a trial's start refused when they are set.

use super::errors::{one_obstacle, refusal};
use super::*;

#[tokio::test]
async fn an_obstacle_is_named_as_its_body_has_it_and_lies_within_a_cell() {
    let app = app("obstacle-fields").await;
    let id = one_obstacle(&app).await["id"].as_i64().unwrap();
    let (_, before) = get(&app, &format!("/api/v1/sessions/{id}")).await;
    let rect = |center: Value, size: Value| json!({"shape": {"kind": "rectangle", "center_m": center, "size_m": size}, "pass": "above"});
    let circle = |center: Value, radius: f64| json!({"shape": {"kind": "circle", "center_m": center, "radius_m": radius}, "pass": "above"});
    for (body, field) in [
        (
            rect(json!([0.7, 0.0]), json!([0.0, -1.0])),
            "shape.size_m[0]",
        ),
        (
            rect(json!([0.7, 0.0]), json!([1e308, 1e308])),
            "shape.size_m[0]",
        ),
        (circle(json!([1e308, 0.0]), 1e308), "shape.center_m[0]"),
        (circle(json!([0.7, 0.0]), -1.0), "shape.radius_m"),
        (circle(json!([0.7, 2e3]), 0.01), "shape.center_m[1]"),
    ] {
        let (status, e) = post(
            &app,
            &format!("/api/v1/sessions/{id}/obstacles"),
            body.clone(),
        )
        .await;
        assert_eq!(refusal(status, &e), (422, Some(field)), "{body}: {e}");
        let message = e["error"]["message"].as_str().unwrap();
        assert!(message.len() < 200, "a number said short: {message}");
    }
    let (_, after) = get(&app, &format!("/api/v1/sessions/{id}")).await;
    assert_eq!(before, after, "nothing stored");
    // A whole scenario's field is named as the scenario's, an override's
    // as the override's.
    let mut scenario = before["scenario"].clone();
    scenario["learning_rate_m_n"] = json!(-1);
    let (status, e) = post(
        &app,
        "/api/v1/sessions",
        json!({"name": "w", "robot_id": 1, "scenario": scenario}),
    )
    .await;
    assert_eq!(
        refusal(status, &e),
        (422, Some("scenario.learning_rate_m_n")),
        "{e}"
    );
    let (status, e) = post(
        &app,
        "/api/v1/sessions",
        json!({"name": "w", "robot_id": 1, "preset": "surface-fd0", "overrides": {"path": {"points": [[0.0, 0.0], [5e3, 0.0]]}}}),
    )
    .await;
    assert_eq!(
        refusal(status, &e),
        (422, Some("overrides.path.points[1][0]")),
        "{e}"
    );
    // A desired force's table named as the session has it, a point as the
    // JSON has it (`[s, value]`), not as the learner holds it per axis.
    let (status, e) = post(
        &app,
        "/api/v1/sessions",
        json!({"name": "w", "robot_id": 1, "preset": "surface-fd0",
               "overrides": {"desired_force_n": [{"kind": "table", "points": [[0.0, 1.0], [0.0, 2.0]]}]}}),
    )
    .await;
    assert_eq!(
        refusal(status, &e),
        (422, Some("overrides.desired_force_n[0].points[1][0]")),
        "{e}"
    );
}

#[tokio::test]
async fn the_audit_takes_the_kinds_of_event_there_are() {
    let app = app("audit-kinds").await;
    one_obstacle(&app).await;
    let (status, e) = get(&app, "/api/v1/events?kind=bogus").await;
    assert_eq!(refusal(status, &e), (422, Some("kind")), "{e}");
    for kind in silc_storage::EVENT_KINDS {
        let (status, found) = get(&app, &format!("/api/v1/events?kind={kind}")).await;
        assert_eq!(status, StatusCode::OK, "{kind}: {found}");
    }
    let (_, created) = get(&app, "/api/v1/events?kind=created").await;
    assert_eq!(created.as_array().map(Vec::len), Some(1), "{created}");
}

#[tokio::test]
async fn a_desired_force_at_the_force_limit_is_refused_where_it_was_set() {
    let app = app("force-within").await;
    let (status, e) = post(
        &app,
        "/api/v1/sessions",
        json!({"name": "f", "robot_id": 1, "preset": "surface-fd1",
               "overrides": {"desired_force_n": [{"kind": "constant", "value": 1e9}]}}),
    )
    .await;
    assert_eq!(
        refusal(status, &e),
        (422, Some("overrides.desired_force_n[0]")),
        "{e}"
    );
    let (status, s) = post(
        &app,
        "/api/v1/sessions",
        json!({"name": "f", "robot_id": 1, "preset": "surface-fd1"}),
    )
    .await;
    assert_eq!(status, StatusCode::CREATED, "{s}");
    let at = format!("/api/v1/sessions/{}", s["id"]);
    // The limit lowered under the force the session holds: the limit is at fault.
    let patch = |body: Value| {
        let (app, at) = (&app, &at);
        async move {
            let (status, _, v) = send(app, "PATCH", at, Some(body)).await;
            (status, v)
        }
    };
    let (status, e) = patch(json!({"safety": {"force_n": {"value": 0.5}}})).await;
    assert_eq!(
        refusal(status, &e),
        (422, Some("safety.force_n.value")),
        "{e}"
    );
    let (status, e) = patch(
        json!({"overrides": {"desired_force_n": [{"kind": "linear", "intercept": 0.0, "slope": 1e6}]}}),
    )
    .await;
    assert_eq!(
        refusal(status, &e),
        (422, Some("overrides.desired_force_n[0]")),
        "{e}"
    );
    let (_, after) = get(&app, &at).await;
    assert_eq!(after["version"], s["version"], "nothing stored");
}

/// A tagged variant (`{"kind": "circle", …}`) takes no field it does not
/// know, as the document says of it (`additionalProperties: false`): the
/// extra field is named, nothing is stored.
#[tokio::test]
async fn a_tagged_variant_refuses_a_field_it_does_not_know() {
    let app = app("tagged-extra").await;
    let id = one_obstacle(&app).await["id"].as_i64().unwrap();
    let (_, before) = get(&app, &format!("/api/v1/sessions/{id}")).await;
    let circle = json!({"shape": {"kind": "circle", "center_m": [0.7, 0.0], "radius_m": 0.01, "colour": "red"}, "pass": "above"});
    let (status, e) = post(&app, &format!("/api/v1/sessions/{id}/obstacles"), circle).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{e}");
    assert!(e.to_string().contains("colour"), "the field named: {e}");
    let (status, e) = post(
        &app,
        "/api/v1/sessions",
        json!({"name": "w", "robot_id": 1, "preset": "surface-fd0",
               "overrides": {"desired_force_n": [{"kind": "constant", "value": 1.0, "unit": "N"}]}}),
    )
    .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{e}");
    assert!(e.to_string().contains("unit"), "the field named: {e}");
    let (_, after) = get(&app, &format!("/api/v1/sessions/{id}")).await;
    assert_eq!(before, after, "nothing stored");
    let (_, sessions) = get(&app, "/api/v1/sessions").await;
    assert_eq!(sessions.as_array().map(Vec::len), Some(1), "{sessions}");
}

/// A planned speed below the stop speed (where the learner holds, so that
/// a trial runs and learns nothing) is refused where it is set.
#[tokio::test]
async fn a_pace_below_the_stop_speed_is_refused() {
    let app = app("pace-stop").await;
    for (speed, field) in [
        (
            json!({"kind": "constant", "speed_m_s": 0.0002}),
            "overrides.speed.speed_m_s",
        ),
        (
            json!({"kind": "table", "speeds_m_s": [0.05, 0.0005]}),
            "overrides.speed.speeds_m_s[1]",
        ),
    ] {
        let (status, e) = post(
            &app,
            "/api/v1/sessions",
            json!({"name": "slow", "robot_id": 1, "preset": "teach-one-obstacle", "overrides": {"speed": speed}}),
        )
        .await;
        assert_eq!(refusal(status, &e), (422, Some(field)), "{e}");
        assert!(e.to_string().contains("stop_speed_m_s"), "{e}");
    }
    let (status, e) = post(
        &app,
        "/api/v1/sessions",
        json!({"name": "slow", "robot_id": 1, "preset": "teach-one-obstacle",
               "overrides": {"speed": {"kind": "constant", "speed_m_s": 0.002}}}),
    )
    .await;
    assert_eq!(status, StatusCode::CREATED, "at twice the stop speed: {e}");
}

/// The audit and the library page by id: a full page links to the next
/// (`Link: <…&before=ID>; rel="next"`, the search as it was asked), the
/// pages together are every entry once, newest first, and the last page
/// links to none.
#[tokio::test]
async fn the_audit_pages_by_its_link_to_the_next() {
    let app = app("audit-pages").await;
    let id = one_obstacle(&app).await["id"].as_i64().unwrap();
    for k in 0..4 {
        let (status, _, e) = send(
            &app,
            "PATCH",
            &format!("/api/v1/sessions/{id}"),
            Some(json!({"name": format!("renamed {k}")})),
        )
        .await;
        assert_eq!(status, StatusCode::OK, "{e}");
    }
    let (_, all) = get(&app, &format!("/api/v1/events?session_id={id}")).await;
    let all: Vec<i64> = all
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["id"].as_i64().unwrap())
        .collect();
    assert!(all.len() >= 5, "{all:?}");
    let mut paged = Vec::new();
    let mut next = Some(format!("/api/v1/events?session_id={id}&limit=2"));
    while let Some(url) = next.take() {
        let (status, headers, bytes) = raw(&app, "GET", &url, &[], Vec::new()).await;
        assert_eq!(status, StatusCode::OK, "{url}");
        let page: Value = serde_json::from_slice(&bytes).unwrap();
        let page = page.as_array().unwrap();
        assert!(page.len() <= 2, "{url}: {page:?}");
        paged.extend(page.iter().map(|e| e["id"].as_i64().unwrap()));
        next = headers.get("link").map(|l| {
            let l = l.to_str().unwrap();
            assert!(l.ends_with("; rel=\"next\""), "{l}");
            assert!(
                l.contains(&format!("session_id={id}")) && l.contains("limit=2"),
                "the search kept: {l}"
            );
            l.trim_start_matches('<')
                .split('>')
                .next()
                .unwrap()
                .to_owned()
        });
    }
    assert_eq!(paged, all, "every event once, newest first");
    let (status, e) = get(&app, "/api/v1/events?before=0").await;
    assert_eq!(refusal(status, &e), (422, Some("before")), "{e}");
    let (status, _, _) = raw(
        &app,
        "GET",
        "/api/v1/accepted-paths?limit=1",
        &[],
        Vec::new(),
    )
    .await;
    assert_eq!(status, StatusCode::OK);
}

/// `since` and `until` name instants: a time in whole seconds takes every
/// entry from that second on (as stored, `…:49.067Z`, it sorted before
/// `…:49Z` as text); a date that does not exist is refused, named.
#[tokio::test]
async fn the_audit_is_searched_by_the_instant_a_time_names() {
    let app = app("audit-since").await;
    let id = one_obstacle(&app).await["id"].as_i64().unwrap();
    let (_, all) = get(&app, &format!("/api/v1/events?session_id={id}")).await;
    let all = all.as_array().unwrap().clone();
    let first = all.last().unwrap()["at"].as_str().unwrap().to_owned();
    // The first event's second, and its minute, name instants before it.
    for since in [
        format!("{}Z", &first[..19]),
        first[..16].to_owned(),
        first[..10].to_owned(),
    ] {
        let (status, found) = get(
            &app,
            &format!("/api/v1/events?session_id={id}&since={since}"),
        )
        .await;
        assert_eq!(status, StatusCode::OK, "{found}");
        assert_eq!(
            found.as_array().unwrap().len(),
            all.len(),
            "since {since} ({first})"
        );
        let (_, none) = get(
            &app,
            &format!("/api/v1/events?session_id={id}&until={since}"),
        )
        .await;
        assert_eq!(none, json!([]), "until {since} ({first})");
    }
    for bad in ["2026-02-30", "2026-13-01", "2026-12-18T25:00:00Z"] {
        for field in ["since", "until"] {
            let (status, e) = get(&app, &format!("/api/v1/events?{field}={bad}")).await;
            assert_eq!(
                refusal(status, &e),
                (422, Some(field)),
                "{field}={bad}: {e}"
            );
            let (status, e) = get(&app, &format!("/api/v1/accepted-paths?{field}={bad}")).await;
            assert_eq!(
                refusal(status, &e),
                (422, Some(field)),
                "{field}={bad}: {e}"
            );
        }
    }
}

/// An accepted path's name is one line of text (a control character is
/// refused, as in a session's name); its comment may have lines, nothing
/// else of the kind. Nothing is stored from a refusal.
#[tokio::test]
async fn an_accepted_paths_name_is_a_line_of_text() {
    let app = app("accept-names").await;
    let pid = accepted_path(&app).await;
    let (_, path) = get(&app, &format!("/api/v1/accepted-paths/{pid}")).await;
    let id = path["session_id"].as_i64().unwrap();
    let (_, before) = get(&app, &format!("/api/v1/sessions/{id}/accepted-paths")).await;
    for (body, field) in [
        (json!({"name": "a\u{0}b"}), "name"),
        (json!({"name": "seal\u{1b}[31m"}), "name"),
        (json!({"comment": "ok\u{0}"}), "comment"),
    ] {
        let (status, e) = post(&app, &format!("/api/v1/sessions/{id}/accept"), body.clone()).await;
        assert_eq!(refusal(status, &e), (422, Some(field)), "{body}: {e}");
    }
    let (_, after) = get(&app, &format!("/api/v1/sessions/{id}/accepted-paths")).await;
    assert_eq!(before, after, "nothing stored");
    let (status, e) = post(
        &app,
        &format!("/api/v1/sessions/{id}/accept"),
        json!({"name": "door seal", "comment": "line one\r\n\tline two"}),
    )
    .await;
    assert!(status.is_success(), "{e}");
}
