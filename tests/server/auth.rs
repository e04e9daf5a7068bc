//! Access: the token, the origin, the host.

use super::*;

#[test]
fn a_token_guards_every_change_and_non_loopback_needs_one() {
    let dir = Dir::new("token");
    let out = Command::new(env!("CARGO_BIN_EXE_silc"))
        .args(["serve", "--addr", "0.0.0.0:0", "--db"])
        .arg(dir.0.join("a.db"))
        .env_remove("SILC_TOKEN")
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("without a token"));

    let server = serve(&dir.0.join("b.db"), &["--token", "s3cret"]);
    let a = server.addr.as_str();
    let body = json!({"name": "t", "robot_id": 1, "preset": "teach-one-obstacle"}).to_string();
    let (status, _) = http(
        a,
        "POST",
        "/api/v1/sessions",
        &[("Content-Type", "application/json")],
        body.as_bytes(),
    );
    assert_eq!(status, 401);
    let (status, _) = http(
        a,
        "POST",
        "/api/v1/sessions",
        &[
            ("Content-Type", "application/json"),
            ("Authorization", "Bearer s3cret"),
        ],
        body.as_bytes(),
    );
    assert_eq!(status, 201);
    // With a token, reading needs it too.
    assert_eq!(get(a, "/api/v1/sessions").0, 401);
    // The scheme is case-insensitive; a wrong token says the token is at fault.
    for scheme in ["bearer s3cret", "BEARER  s3cret"] {
        let (status, _) = http(
            a,
            "GET",
            "/api/v1/sessions",
            &[("Authorization", scheme)],
            b"",
        );
        assert_eq!(status, 200, "{scheme}");
    }
    let (status, e) = http(
        a,
        "GET",
        "/api/v1/sessions",
        &[("Authorization", "Bearer wrong")],
        b"",
    );
    let e: serde_json::Value = serde_json::from_slice(&e).unwrap();
    assert_eq!(
        (status, e["error"]["field"].as_str()),
        (401, Some("token")),
        "{e}"
    );
    // The live stream asked as a plain GET: it is a WebSocket (426).
    let (status, e) = http(
        a,
        "GET",
        "/api/v1/sessions/1/live",
        &[("Authorization", "Bearer s3cret")],
        b"",
    );
    let e: serde_json::Value = serde_json::from_slice(&e).unwrap();
    assert_eq!(
        (status, e["error"]["code"].as_str()),
        (426, Some("upgrade_required")),
        "{e}"
    );
    let (status, _) = http(
        a,
        "GET",
        "/api/v1/sessions",
        &[("Authorization", "Bearer s3cret")],
        b"",
    );
    assert_eq!(status, 200);
}

#[test]
fn with_a_token_every_route_and_the_live_stream_refuse_without_it() {
    let dir = Dir::new("matrix");
    let server = serve(&dir.0.join("silc.db"), &["--token", "s3cret"]);
    let a = server.addr.as_str();
    let bearer = ("Authorization", "Bearer s3cret");
    let (status, _) = http(
        a,
        "POST",
        "/api/v1/sessions",
        &[("Content-Type", "application/json"), bearer],
        json!({"name": "t", "robot_id": 1, "preset": "surface-fd0"})
            .to_string()
            .as_bytes(),
    );
    assert_eq!(status, 201);
    // Every route the document lists, with its parameters filled in.
    let (status, raw) = http(a, "GET", "/api/v1/openapi.json", &[bearer], b"");
    assert_eq!(status, 200);
    let doc: Value = serde_json::from_slice(&raw).unwrap();
    let mut checked = 0;
    for (path, item) in doc["paths"].as_object().unwrap() {
        for method in item.as_object().unwrap().keys() {
            let concrete = path
                .replace("{id}", "1")
                .replace("{n}", "1")
                .replace("{oid}", "1")
                .replace("{sid}", "1")
                .replace("{pid}", "1");
            let m = method.to_uppercase();
            let (status, raw) = http(
                a,
                &m,
                &concrete,
                &[("Content-Type", "application/json")],
                b"{}",
            );
            if path == "/api/v1/login" {
                assert_ne!(status, 401, "the login itself is open");
                continue;
            }
            assert_eq!(status, 401, "{m} {path}: {}", String::from_utf8_lossy(&raw));
            let (status, _) = http(a, &m, &concrete, &[("Authorization", "Bearer wrong")], b"");
            assert_eq!(status, 401, "{m} {path} with a wrong token");
            checked += 1;
        }
    }
    assert!(checked >= 25, "{checked} routes checked");
    // The live stream too.
    let refused = tungstenite::connect(format!("ws://{a}/api/v1/sessions/1/live"));
    assert!(refused.is_err(), "the live stream opened without the token");
    // A browser logs in once; its cookie carries the token from then on.
    let (status, _) = post(a, "/api/v1/login", &json!({"token": "wrong"}));
    assert_eq!(status, 401);
    let mut s = TcpStream::connect(a).unwrap();
    let body = json!({"token": "s3cret"}).to_string();
    write!(
        s,
        "POST /api/v1/login HTTP/1.1\r\nHost: {a}\r\nConnection: close\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    let mut answer = String::new();
    s.read_to_string(&mut answer).unwrap();
    assert!(answer.starts_with("HTTP/1.1 204"), "{answer}");
    let cookie = answer
        .lines()
        .find_map(|l| l.strip_prefix("set-cookie: "))
        .expect("a cookie");
    assert!(
        cookie.contains("HttpOnly") && cookie.contains("SameSite=Strict"),
        "{cookie}"
    );
    let pair = cookie.split(';').next().unwrap();
    let (status, _) = http(a, "GET", "/api/v1/sessions", &[("Cookie", pair)], b"");
    assert_eq!(status, 200);
    let mut req = tungstenite::client::IntoClientRequest::into_client_request(format!(
        "ws://{a}/api/v1/sessions/1/live"
    ))
    .unwrap();
    req.headers_mut().insert("Cookie", pair.parse().unwrap());
    assert!(
        tungstenite::connect(req).is_ok(),
        "the live stream with the cookie"
    );
    // The UI's files load without it (they show the login).
    let (status, _) = get_bytes(a, "/");
    assert_ne!(status, 401);
}

#[test]
fn a_page_of_another_origin_cannot_change_anything_or_listen() {
    let dir = Dir::new("origin");
    let server = serve(&dir.0.join("silc.db"), &[]);
    let a = server.addr.as_str();
    let body = json!({"name": "x", "robot_id": 1, "preset": "surface-fd0"}).to_string();
    let own = format!("http://{a}");
    for origin in [
        "http://evil.example",
        "null",
        "http://127.0.0.1:1",
        "file://",
    ] {
        let (status, raw) = http(
            a,
            "POST",
            "/api/v1/sessions",
            &[("Content-Type", "application/json"), ("Origin", origin)],
            body.as_bytes(),
        );
        assert_eq!(status, 403, "{origin}: {}", String::from_utf8_lossy(&raw));
        let (status, _) = http(
            a,
            "POST",
            "/api/v1/sessions/1/trials",
            &[("Origin", origin)],
            b"",
        );
        assert_eq!(status, 403, "{origin}");
        let (status, _) = http(
            a,
            "GET",
            "/api/v1/sessions/1/live",
            &[
                ("Origin", origin),
                ("Upgrade", "websocket"),
                ("Connection", "Upgrade"),
            ],
            b"",
        );
        assert_eq!(status, 403, "{origin}: the live stream");
    }
    // Nothing was stored.
    let (_, sessions) = get(a, "/api/v1/sessions");
    assert_eq!(sessions.as_array().unwrap().len(), 0);
    // The server's own page, and a script with no Origin, may.
    let (status, _) = http(
        a,
        "POST",
        "/api/v1/sessions",
        &[
            ("Content-Type", "application/json"),
            ("Origin", own.as_str()),
        ],
        body.as_bytes(),
    );
    assert_eq!(status, 201);
    let (status, _) = post(
        a,
        "/api/v1/sessions",
        &json!({"name": "y", "robot_id": 1, "preset": "surface-fd0"}),
    );
    assert_eq!(status, 201);
    // Reads stay open to any page without a token (the threat model, docs/src/server.md).
    let (status, _) = http(
        a,
        "GET",
        "/api/v1/sessions",
        &[("Origin", "http://evil.example")],
        b"",
    );
    assert_eq!(status, 200);
}

#[test]
fn a_loopback_server_answers_only_requests_that_name_a_loopback_host() {
    let dir = Dir::new("host");
    let server = serve(&dir.0.join("silc.db"), &[]);
    let a = server.addr.as_str();
    let port = a.rsplit(':').next().unwrap();
    // A name that resolves to 127.0.0.1 by DNS rebinding is refused.
    for host in [
        "evil.example",
        "evil.example:80",
        "10.0.0.1",
        "127.0.0.1.nip.example",
    ] {
        let (status, raw) = http(a, "GET", "/api/v1/sessions", &[("Host", host)], b"");
        assert_eq!(status, 421, "{host}: {}", String::from_utf8_lossy(&raw));
        let v: Value = serde_json::from_slice(&raw).unwrap();
        assert_eq!(v["error"]["code"], "host");
    }
    for host in [
        format!("127.0.0.1:{port}"),
        format!("localhost:{port}"),
        format!("LOCALHOST:{port}"),
        "[::1]".to_owned(),
        "127.0.0.1".to_owned(),
    ] {
        let (status, _) = http(
            a,
            "GET",
            "/api/v1/sessions",
            &[("Host", host.as_str())],
            b"",
        );
        assert_eq!(status, 200, "{host}");
    }
}
