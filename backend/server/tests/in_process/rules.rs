//! The API's general rules: query parameters only as documented, pages of
//! the lists that grow, `Location` on what a request created, a whole
//! scenario's name.

use super::*;

#[tokio::test]
async fn only_documented_query_parameters_are_taken_on_every_route() {
    let app = app("query").await;
    for path in [
        "/api/v1/sessions?limt=1",
        "/api/v1/robots?limit=1",
        "/api/v1/presets?x=1",
        "/api/v1/sessions/1/trials?page=2",
        "/api/v1/urdfs?name=ur5",
    ] {
        let (status, _, e) = send(&app, "GET", path, None).await;
        let key = path.split('?').nth(1).unwrap().split('=').next().unwrap();
        assert_eq!(
            (status, e["error"]["field"].as_str()),
            (StatusCode::UNPROCESSABLE_ENTITY, Some(key)),
            "{path}: {e}"
        );
        assert!(
            e["error"]["message"]
                .as_str()
                .unwrap()
                .contains("unknown query parameter"),
            "{e}"
        );
    }
    // A change with a query it does not take is refused before it is made.
    let (status, _, _) = send(
        &app,
        "POST",
        "/api/v1/sessions?dry_run=1",
        Some(json!({"name": "q", "robot_id": 1, "preset": "teach-one-obstacle"})),
    )
    .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    let (_, _, sessions) = send(&app, "GET", "/api/v1/sessions", None).await;
    assert_eq!(sessions, json!([]), "nothing stored");
    // What the document lists passes.
    let (status, _, _) = send(&app, "GET", "/api/v1/sessions?limit=1&after=0", None).await;
    assert_eq!(status, StatusCode::OK);
}

#[tokio::test]
async fn lists_that_grow_come_in_pages_and_creations_say_where_they_are() {
    let app = app("pages").await;
    let mut ids = Vec::new();
    for n in 0..5 {
        let (status, headers, s) = send(
            &app,
            "POST",
            "/api/v1/sessions",
            Some(
                json!({"name": format!("page {n}"), "robot_id": 1, "preset": "teach-one-obstacle"}),
            ),
        )
        .await;
        assert_eq!(status, StatusCode::CREATED, "{s}");
        let id = s["id"].as_i64().unwrap();
        assert_eq!(headers[header::LOCATION], format!("/api/v1/sessions/{id}"));
        ids.push(id);
    }
    // Page by page, each the next page's address, the last none.
    let mut seen = Vec::new();
    let mut next = Some("/api/v1/sessions?limit=2".to_owned());
    while let Some(path) = next.take() {
        let (status, headers, page) = send(&app, "GET", &path, None).await;
        assert_eq!(status, StatusCode::OK, "{page}");
        let page = page.as_array().unwrap();
        assert!(page.len() <= 2);
        seen.extend(page.iter().map(|s| s["id"].as_i64().unwrap()));
        next = headers.get(header::LINK).map(|l| {
            let l = l.to_str().unwrap();
            assert!(l.ends_with("; rel=\"next\""), "{l}");
            l[1..l.find('>').unwrap()].to_owned()
        });
    }
    assert_eq!(seen, ids);
    let (_, headers, all) = send(&app, "GET", "/api/v1/sessions", None).await;
    assert_eq!(
        (all.as_array().unwrap().len(), headers.get(header::LINK)),
        (5, None)
    );
    for (path, field) in [
        ("/api/v1/sessions?limit=0", "limit"),
        ("/api/v1/sessions?limit=1001", "limit"),
        ("/api/v1/sessions?after=-1", "after"),
        ("/api/v1/sessions?limit=two", "limit"),
    ] {
        let (status, _, e) = send(&app, "GET", path, None).await;
        assert_eq!(
            (status, e["error"]["field"].as_str()),
            (StatusCode::UNPROCESSABLE_ENTITY, Some(field)),
            "{path}: {e}"
        );
    }
    // A trial started is where the answer says.
    let id = ids[0];
    let (status, headers, t) = send(
        &app,
        "POST",
        &format!("/api/v1/sessions/{id}/trials"),
        Some(json!({})),
    )
    .await;
    assert_eq!(status, StatusCode::ACCEPTED, "{t}");
    let at = headers[header::LOCATION].to_str().unwrap().to_owned();
    assert_eq!(at, format!("/api/v1/sessions/{id}/trials/1"));
    let (status, _, again) = send(&app, "GET", &at, None).await;
    assert_eq!((status, &again["number"]), (StatusCode::OK, &json!(1)));
    // A robot registered likewise.
    let (status, headers, r) = send(
        &app,
        "POST",
        "/api/v1/robots",
        Some(json!({"kind": "sim", "name": "second"})),
    )
    .await;
    assert_eq!(status, StatusCode::CREATED, "{r}");
    assert_eq!(
        headers[header::LOCATION],
        format!("/api/v1/robots/{}", r["id"])
    );
    // A name as a person reads it: one that differs only in case is taken,
    // the robot it would be told from named; nothing is registered.
    // (By name: the robot's trial above may still be ending meanwhile.)
    let names = |robots: Value| -> Vec<String> {
        robots
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["name"].as_str().unwrap().to_owned())
            .collect()
    };
    let (_, _, before) = send(&app, "GET", "/api/v1/robots", None).await;
    let (status, _, e) = send(
        &app,
        "POST",
        "/api/v1/robots",
        Some(json!({"kind": "sim", "name": "Second"})),
    )
    .await;
    assert_eq!(status, StatusCode::CONFLICT, "{e}");
    assert_eq!(
        (e["error"]["code"].as_str(), e["error"]["field"].as_str()),
        (Some("name_taken"), Some("name")),
        "{e}"
    );
    assert!(
        e["error"]["message"]
            .as_str()
            .unwrap()
            .contains("\"second\""),
        "{e}"
    );
    let (_, _, after) = send(&app, "GET", "/api/v1/robots", None).await;
    assert_eq!(names(before), names(after), "nothing registered");
}

#[tokio::test]
async fn a_whole_scenario_without_a_name_takes_the_sessions() {
    let app = app("unnamed").await;
    let (_, _, presets) = send(&app, "GET", "/api/v1/presets", None).await;
    let mut scenario = presets
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "teach-one-obstacle")
        .unwrap()["scenario"]
        .clone();
    scenario.as_object_mut().unwrap().remove("name");
    let (status, _, s) = send(
        &app,
        "POST",
        "/api/v1/sessions",
        Some(json!({"name": "mine", "robot_id": 1, "scenario": scenario})),
    )
    .await;
    assert_eq!(status, StatusCode::CREATED, "{s}");
    assert_eq!(s["scenario"]["name"], "mine", "{s}");
}

#[tokio::test]
async fn a_change_merges_field_by_field_into_the_sessions_document() {
    // What the parameters form sends: only the fields changed, each at its
    // place; the rest of each object stays as the session had it.
    let app = app("merge").await;
    let (status, s) = post(
        &app,
        "/api/v1/sessions",
        json!({"name": "m", "robot_id": 1, "preset": "surface-realistic"}),
    )
    .await;
    assert_eq!(status, StatusCode::CREATED, "{s}");
    let id = s["id"].as_i64().unwrap();
    let before = s["scenario"].clone();
    let (status, _, after) = send(
        &app,
        "PATCH",
        &format!("/api/v1/sessions/{id}"),
        Some(json!({"overrides": {"robustness": {"force_deadband_n": null}, "impedance": {"damping_n_s_m": 301.0}}})),
    )
    .await;
    assert_eq!(status, StatusCode::OK, "{after}");
    let mut expected = before.clone();
    expected["robustness"]["force_deadband_n"] = Value::Null;
    expected["impedance"]["damping_n_s_m"] = json!(301.0);
    assert_eq!(after["scenario"], expected, "only the two fields changed");
    assert_eq!(
        after["scenario"]["robustness"]["in_trial_feedback"],
        json!(0.0)
    );
}
