//! People: accounts and roles (`silc user`), logins and tokens, every
//! write route checked against the role, the audit naming the person.

use super::*;

/// A person with `role` and a token of theirs (printed once).
pub(crate) fn person_with_token(db: &str, name: &str, role: &str) -> String {
    let (ok, _, err) = silc_user(db, &["add", name, "--role", role], "a good password\n");
    assert!(ok, "{err}");
    let (ok, token, err) = silc_user(db, &["token", name], "");
    assert!(ok, "{err}");
    token.trim().to_owned()
}

/// What each operation of the API needs, as the roles are defined: a
/// viewer reads; an operator also runs, stops, pushes and discards trials;
/// an engineer also creates and changes sessions and obstacles, accepts,
/// exports, runs sweeps and the tuner; an admin also registers robots. `None`: open.
fn needs(method: &str, path: &str) -> Option<&'static str> {
    let p = path.strip_prefix("/api/v1").unwrap();
    Some(match (method, p) {
        ("POST", "/login" | "/logout") | ("GET", "/me" | "/openapi.json") => return None,
        (_, p) if p.ends_with("/export") => "engineer",
        ("GET", _) => "viewer",
        (
            "POST",
            "/robots/{id}/stop" | "/sessions/{id}/trials" | "/sessions/{id}/trials/{n}/stop",
        )
        | ("POST", "/sessions/{id}/trials/{n}/discard") => "operator",
        ("POST", "/sessions" | "/sessions/{id}/accept" | "/sessions/{id}/reset")
        | ("POST", "/sessions/{id}/undo" | "/sessions/{id}/sweeps" | "/sessions/{id}/obstacles")
        | ("POST", "/sessions/{id}/tuning" | "/sessions/{id}/tuning/apply")
        | ("PATCH" | "DELETE", "/sessions/{id}" | "/sessions/{id}/obstacles/{oid}") => "engineer",
        ("POST", "/robots") | ("PATCH", "/robots/{id}") => "admin",
        _ => panic!("{method} {path}: which role may do it? (add it to this table)"),
    })
}

const ROLES: [&str; 4] = ["viewer", "operator", "engineer", "admin"];

#[test]
fn every_operation_of_the_document_is_allowed_and_refused_by_role() {
    let dir = Dir::new("roles");
    let file = dir.0.join("silc.db");
    let db = database(&file);
    let tokens: Vec<String> = ROLES
        .iter()
        .map(|r| person_with_token(&db, &format!("{r}-1"), r))
        .collect();
    let server = serve(&file, &[]);
    let a = server.addr.as_str();
    let (status, raw) = http(
        a,
        "GET",
        "/api/v1/openapi.json",
        &[("Authorization", &format!("Bearer {}", tokens[0]))],
        b"",
    );
    assert_eq!(status, 200);
    let doc: Value = serde_json::from_slice(&raw).unwrap();
    let mut checked = 0;
    // The admin last: its writes (a deleted session) change nothing the
    // others are checked on.
    for (k, role) in ROLES.iter().enumerate() {
        let bearer = format!("Bearer {}", tokens[k]);
        for (path, item) in doc["paths"].as_object().unwrap() {
            for method in item.as_object().unwrap().keys() {
                let m = method.to_uppercase();
                let needed = needs(&m, path);
                let concrete = ["{id}", "{n}", "{oid}", "{sid}", "{pid}"]
                    .iter()
                    .fold(path.clone(), |p, k| p.replace(k, "1"))
                    .replace("{name}", "panda");
                let (status, raw) = http(
                    a,
                    &m,
                    &concrete,
                    &[
                        ("Content-Type", "application/json"),
                        ("Authorization", &bearer),
                    ],
                    b"{}",
                );
                let body = String::from_utf8_lossy(&raw);
                assert_ne!(status, 401, "{role}: {m} {path}: {body}");
                let allowed = needed.is_none_or(|n| {
                    ROLES.iter().position(|r| r == role) >= ROLES.iter().position(|r| *r == n)
                });
                if allowed {
                    assert_ne!(status, 403, "{role} may {m} {path}: {body}");
                } else {
                    assert_eq!(status, 403, "{role} may not {m} {path}: {body}");
                    let v: Value = serde_json::from_slice(&raw).unwrap();
                    assert_eq!(v["error"]["code"], "forbidden");
                    let message = v["error"]["message"].as_str().unwrap();
                    assert!(
                        message.contains(&format!("needs the {} role", needed.unwrap()))
                            && message.contains(&format!("{role}-1 is")),
                        "{message}"
                    );
                }
                checked += 1;
            }
        }
    }
    assert!(checked >= 4 * 40, "{checked} checks");
}

#[test]
fn logins_and_tokens_name_the_person_and_end_when_the_account_is_disabled() {
    let dir = Dir::new("people");
    let file = dir.0.join("silc.db");
    let db = database(&file);
    let erin = person_with_token(&db, "erin", "engineer");
    let (ok, _, err) = silc_user(
        &db,
        &["add", "oscar", "--role", "operator"],
        "oscar's password\n",
    );
    assert!(ok, "{err}");
    // Refused: a short password, a name that is not plain, a taken name.
    let (ok, _, err) = silc_user(&db, &["add", "x", "--role", "viewer"], "short\n");
    assert!(!ok && err.contains("8 to 256"), "{err}");
    let (ok, _, err) = silc_user(&db, &["add", "<b>", "--role", "viewer"], "long enough\n");
    assert!(!ok && err.contains("NAME"), "{err}");
    for taken in ["erin", "Erin"] {
        let (ok, _, err) = silc_user(&db, &["add", taken, "--role", "viewer"], "long enough\n");
        assert!(!ok && err.contains("already"), "{taken}: {err}");
    }
    let log_file = dir.0.join("server.log");
    let server = serve_logged(
        &db,
        &["--sim-time-scale", "max", "--log-level", "debug"],
        &log_file,
    );
    let a = server.addr.as_str();
    // With accounts, nobody is let in unnamed, even on loopback.
    assert_eq!(get(a, "/api/v1/sessions").0, 401);

    // A login: its cookie names oscar; a wrong password does not.
    let (status, _) = post(
        a,
        "/api/v1/login",
        &json!({"name": "oscar", "password": "wrong password"}),
    );
    assert_eq!(status, 401);
    let cookie = login(a, "oscar", "oscar's password");
    let (status, me) = http_json(a, "GET", "/api/v1/me", &[("Cookie", &cookie)]);
    assert_eq!(status, 200);
    assert_eq!(
        (me["name"].as_str(), me["role"].as_str(), me["via"].as_str()),
        (Some("oscar"), Some("operator"), Some("login"))
    );
    // An engineer creates the session and its trial runs by the operator.
    let erin = format!("Bearer {erin}");
    let (status, s) = post_as(
        a,
        "/api/v1/sessions",
        &erin,
        &json!({"name": "glue", "robot_id": 1, "preset": "surface-fd0"}),
    );
    assert_eq!(status, 201, "{s}");
    let sid = s["id"].as_i64().unwrap();
    let (status, t) = post_as(
        a,
        &format!("/api/v1/sessions/{sid}/trials"),
        &cookie,
        &json!({}),
    );
    assert_eq!(status, 202, "{t}");
    let started = Instant::now();
    while http_json(
        a,
        "GET",
        &format!("/api/v1/sessions/{sid}/trials/1"),
        &[("Cookie", &cookie)],
    )
    .1["status"]
        == "running"
    {
        assert!(started.elapsed() < Duration::from_secs(60));
        std::thread::sleep(Duration::from_millis(50));
    }
    let (status, e) = post_as(
        a,
        &format!("/api/v1/sessions/{sid}/accept"),
        &cookie,
        &json!({}),
    );
    assert_eq!(
        (status, e["error"]["code"].as_str()),
        (403, Some("forbidden")),
        "{e}"
    );
    let (status, e) = post_as(
        a,
        &format!("/api/v1/sessions/{sid}/accept"),
        &erin,
        &json!({"name": "bead"}),
    );
    assert_eq!(status, 201, "{e}");
    // The audit names the person who did each thing.
    let (_, events) = http_json(
        a,
        "GET",
        &format!("/api/v1/events?session_id={sid}"),
        &[("Authorization", &erin)],
    );
    let who = |kind: &str| {
        events
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["kind"] == kind)
            .map(|e| e["person"].clone())
    };
    assert_eq!(who("created"), Some(json!("erin")), "{events}");
    assert_eq!(who("trial_started"), Some(json!("oscar")), "{events}");
    assert_eq!(who("accept"), Some(json!("erin")), "{events}");
    let (_, mine) = http_json(
        a,
        "GET",
        "/api/v1/events?person=oscar",
        &[("Authorization", &erin)],
    );
    assert!(
        mine.as_array()
            .unwrap()
            .iter()
            .all(|e| e["person"] == "oscar"),
        "{mine}"
    );

    // Disabled: the login and the token stop at once.
    let (ok, _, err) = silc_user(&db, &["disable", "erin"], "");
    assert!(ok, "{err}");
    let (status, _) = http_json(a, "GET", "/api/v1/me", &[("Authorization", &erin)]);
    assert_eq!(status, 401);
    let (status, _) = post(
        a,
        "/api/v1/login",
        &json!({"name": "erin", "password": "a good password"}),
    );
    assert_eq!(status, 401);
    // A live view opened by oscar's login ends when his account is
    // disabled (within its recheck, 2 s).
    let mut req = tungstenite::client::IntoClientRequest::into_client_request(format!(
        "ws://{a}/api/v1/sessions/{sid}/live"
    ))
    .unwrap();
    req.headers_mut().insert("Cookie", cookie.parse().unwrap());
    let (mut ws, _) = tungstenite::connect(req).unwrap();
    let (ok, _, _) = silc_user(&db, &["disable", "oscar"], "");
    assert!(ok);
    assert_eq!(
        http_json(a, "GET", "/api/v1/me", &[("Cookie", &cookie)]).0,
        401
    );
    let disabled = Instant::now();
    let said = loop {
        match ws.read() {
            Ok(tungstenite::Message::Text(t)) if t.contains("\"error\"") => break t.to_string(),
            Ok(_) => {}
            Err(e) => panic!("the stream ended without a word: {e}"),
        }
    };
    assert!(said.contains("unauthorized"), "{said}");
    assert!(
        disabled.elapsed() < Duration::from_secs(4),
        "{:?}",
        disabled.elapsed()
    );
    silc_user(&db, &["enable", "oscar"], "");
    assert_eq!(
        http_json(a, "GET", "/api/v1/me", &[("Cookie", &cookie)]).0,
        401,
        "enabled again, the login from before stays ended"
    );
    // Enabled again, an ended login stays ended; a revoked token too.
    let cookie = login(a, "oscar", "oscar's password");
    let (status, _) = post_as(a, "/api/v1/logout", &cookie, &json!({}));
    assert_eq!(status, 204);
    assert_eq!(
        http_json(a, "GET", "/api/v1/me", &[("Cookie", &cookie)]).0,
        401
    );
    let (_, token, _) = silc_user(&db, &["token", "oscar", "--label", "cron"], "");
    let bearer = format!("Bearer {}", token.trim());
    assert_eq!(
        http_json(a, "GET", "/api/v1/me", &[("Authorization", &bearer)]).0,
        200
    );
    let (_, listed, _) = silc_user(&db, &["tokens", "oscar"], "");
    let id = listed
        .lines()
        .find(|l| l.contains("cron"))
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .to_owned();
    assert!(
        !listed.contains(token.trim()),
        "a token's secret is shown once"
    );
    silc_user(&db, &["revoke", "oscar", &id], "");
    assert_eq!(
        http_json(a, "GET", "/api/v1/me", &[("Authorization", &bearer)]).0,
        401
    );

    // Stored as Argon2id hashes; neither a password nor a hash nor a
    // secret in a response or the server's log (at debug).
    let (_, users, _) = silc_user(&db, &["list"], "");
    assert!(
        users.contains("erin") && users.contains("disabled"),
        "{users}"
    );
    assert!(!users.contains("$argon2"), "{users}");
    let hashes = stored_hashes(&db);
    assert_eq!(hashes.len(), 2);
    assert!(
        hashes.iter().all(|h| h.starts_with("$argon2id$v=19$")),
        "{hashes:?}"
    );
    drop(server);
    let log = std::fs::read_to_string(&log_file).unwrap();
    for secret in [
        "oscar's password",
        "a good password",
        "$argon2",
        token.trim(),
        "silc_s_",
    ] {
        assert!(!log.contains(secret), "the log holds {secret:?}");
    }
    assert!(log.contains("logged in"), "the log says who logged in");
}

#[test]
fn failed_logins_are_limited_per_name() {
    let dir = Dir::new("throttle");
    let file = dir.0.join("silc.db");
    let db = database(&file);
    person_with_token(&db, "vic", "viewer");
    let server = serve(&file, &[]);
    let a = server.addr.as_str();
    for _ in 0..5 {
        let (status, _) = post(
            a,
            "/api/v1/login",
            &json!({"name": "vic", "password": "not the password"}),
        );
        assert_eq!(status, 401);
    }
    // Limited now, the right password too; another name is not.
    let (status, headers, raw) = http_with_headers(
        a,
        "POST",
        "/api/v1/login",
        &[("Content-Type", "application/json")],
        json!({"name": "vic", "password": "a good password"})
            .to_string()
            .as_bytes(),
    );
    assert_eq!(status, 429, "{}", String::from_utf8_lossy(&raw));
    let retry: u64 = header(&headers, "retry-after")
        .expect("Retry-After")
        .parse()
        .unwrap();
    assert!((1..=60).contains(&retry), "{retry}");
    let (status, _) = post(
        a,
        "/api/v1/login",
        &json!({"name": "someone", "password": "not the password"}),
    );
    assert_eq!(status, 401);
    // A body that is neither says which field, limited or not.
    let (status, e) = post(a, "/api/v1/login", &json!({"name": "vic"}));
    assert_eq!(
        (status, e["error"]["field"].as_str()),
        (422, Some("password"))
    );
    // Logging out needs the login it ends; every answer refuses to be
    // framed, and the API's to be cached.
    let (status, head, _) = http_with_headers(
        a,
        "POST",
        "/api/v1/logout",
        &[("Content-Type", "application/json")],
        b"{}",
    );
    assert_eq!(status, 401);
    assert_eq!(header(&head, "cache-control").as_deref(), Some("no-store"));
    for path in ["/api/v1/sessions", "/"] {
        let (_, head, _) = http_with_headers(a, "GET", path, &[], b"");
        assert_eq!(
            header(&head, "x-frame-options").as_deref(),
            Some("deny"),
            "{path}: {head}"
        );
        assert!(
            header(&head, "content-security-policy")
                .is_some_and(|c| c.contains("frame-ancestors 'none'")),
            "{path}: {head}"
        );
    }
    let (status, e) = post(a, "/api/v1/login", &json!({"name": "a b", "password": "x"}));
    assert_eq!((status, e["error"]["field"].as_str()), (422, Some("name")));
}

/// Logs `name` in: the cookie's `name=value` pair.
pub(crate) fn login(a: &str, name: &str, password: &str) -> String {
    let (status, headers, raw) = http_with_headers(
        a,
        "POST",
        "/api/v1/login",
        &[("Content-Type", "application/json")],
        json!({"name": name, "password": password})
            .to_string()
            .as_bytes(),
    );
    assert_eq!(status, 204, "{}", String::from_utf8_lossy(&raw));
    let set = header(&headers, "set-cookie").expect("a cookie");
    assert!(
        set.contains("httponly") && set.contains("samesite=strict"),
        "{set}"
    );
    set.split(';').next().unwrap().to_owned()
}

/// `method path` with `auth` (a cookie pair or a bearer header's value).
fn http_json(a: &str, method: &str, path: &str, headers: &[(&str, &str)]) -> (u16, Value) {
    let (status, raw) = http(a, method, path, headers, b"");
    (status, serde_json::from_slice(&raw).unwrap_or(Value::Null))
}

/// POST `body` as `auth`: `Bearer …` or a cookie's pair.
pub(crate) fn post_as(a: &str, path: &str, auth: &str, body: &Value) -> (u16, Value) {
    let header = if auth.starts_with("Bearer ") {
        "Authorization"
    } else {
        "Cookie"
    };
    let (status, raw) = http(
        a,
        "POST",
        path,
        &[("Content-Type", "application/json"), (header, auth)],
        body.to_string().as_bytes(),
    );
    (status, serde_json::from_slice(&raw).unwrap_or(Value::Null))
}

/// The password hashes as stored, read behind the server's back.
fn stored_hashes(db: &str) -> Vec<String> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        use sqlx::Row;
        let sql = "SELECT password_hash FROM users ORDER BY id";
        let rows: Vec<String> = if db.starts_with("postgres") {
            let pool = sqlx::PgPool::connect(db).await.unwrap();
            sqlx::query(sql)
                .fetch_all(&pool)
                .await
                .unwrap()
                .iter()
                .map(|r| r.get(0))
                .collect()
        } else {
            let pool = sqlx::SqlitePool::connect(&format!("sqlite:{db}"))
                .await
                .unwrap();
            sqlx::query(sql)
                .fetch_all(&pool)
                .await
                .unwrap()
                .iter()
                .map(|r| r.get(0))
                .collect()
        };
        rows
    })
}

/// Header `name`'s value in a response's head (as `http_with_headers`
/// gives it: lowercased lines).
fn header(head: &str, name: &str) -> Option<String> {
    head.lines()
        .find_map(|l| l.strip_prefix(name)?.strip_prefix(": "))
        .map(|v| v.trim().to_owned())
}

/// `silc serve` as [`serve_at`], its log (standard error) into `log`.
fn serve_logged(db: &str, extra: &[&str], log: &Path) -> Server {
    let child = Command::new(env!("CARGO_BIN_EXE_silc"))
        .args(["serve", "--addr", "127.0.0.1:0", "--db", db])
        .args(extra)
        .env_remove("SILC_TOKEN")
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .unwrap();
    // Killed and waited for when dropped, a failed start too.
    let mut server = Server {
        child,
        addr: String::new(),
    };
    let started = Instant::now();
    loop {
        let text = std::fs::read_to_string(log).unwrap_or_default();
        if let Some(rest) = text.split("silc listening on http://").nth(1) {
            server.addr = rest.split_whitespace().next().unwrap().to_owned();
            return server;
        }
        assert!(started.elapsed() < Duration::from_secs(30), "{text}");
        std::thread::sleep(Duration::from_millis(20));
    }
}
