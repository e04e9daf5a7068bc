//! What the server's end-to-end tests share: a temporary folder, a
//! `silc serve` process on port 0, HTTP through `ureq`, polling a trial.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

/// A temporary directory, removed when dropped.
pub struct Dir(pub PathBuf);

impl Dir {
    pub fn new(tag: &str) -> Self {
        let p = std::env::temp_dir().join(format!("silc-server-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Self(p)
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

pub struct Server {
    pub child: Child,
    pub addr: String,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The server's database for a test's file `db`: that file, or, with
/// `SILC_TEST_POSTGRES` naming a server (the test command runs every test
/// again against a throwaway PostgreSQL), a database of its own there,
/// named after the test's folder.
pub fn database(db: &Path) -> String {
    match std::env::var("SILC_TEST_POSTGRES") {
        Ok(server) if !server.is_empty() => format!(
            "{}/{}",
            server.trim_end_matches('/'),
            db.parent()
                .and_then(Path::file_name)
                .unwrap()
                .to_string_lossy()
                .replace('-', "_")
        ),
        _ => db.display().to_string(),
    }
}

pub fn serve(db: &Path, extra: &[&str]) -> Server {
    serve_at(&database(db), extra)
}

/// `silc serve --db DB EXTRA…` on port 0, started; returns when it listens.
pub fn serve_at(db: &str, extra: &[&str]) -> Server {
    let mut child = Command::new(env!("CARGO_BIN_EXE_silc"))
        .args(["serve", "--addr", "127.0.0.1:0", "--db", db])
        .args(extra)
        .env_remove("SILC_TOKEN")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let addr = loop {
        let line = lines
            .next()
            .expect("the server says where it listens")
            .unwrap();
        if let Some(rest) = line.strip_prefix("silc listening on http://") {
            break rest.split_whitespace().next().unwrap().to_owned();
        }
    };
    std::thread::spawn(move || for _ in lines {});
    Server { child, addr }
}

/// One HTTP/1.1 request; returns the status and the body.
pub fn http(
    addr: &str,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &[u8],
) -> (u16, Vec<u8>) {
    let (status, _, body) = http_with_headers(addr, method, path, headers, body);
    (status, body)
}

/// The client of the tests: no status is an error (the tests read them
/// all), no redirects followed, and a connection of its own for each
/// request (a server that answers before it read a body — a refusal —
/// closes the connection, which a pool would hand to the next request).
fn agent() -> &'static ureq::Agent {
    static AGENT: std::sync::OnceLock<ureq::Agent> = std::sync::OnceLock::new();
    AGENT.get_or_init(|| {
        ureq::Agent::config_builder()
            .http_status_as_error(false)
            .max_redirects(0)
            .max_idle_connections(0)
            .max_idle_connections_per_host(0)
            .timeout_global(Some(Duration::from_secs(120)))
            .build()
            .into()
    })
}

/// As [`http`], with the response's head too: `name: value` lines,
/// lowercased.
pub fn http_with_headers(
    addr: &str,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &[u8],
) -> (u16, String, Vec<u8>) {
    let mut request = ureq::http::Request::builder()
        .method(method)
        .uri(format!("http://{addr}{path}"));
    for (k, v) in headers {
        request = request.header(*k, *v);
    }
    let request = request.body(body.to_vec()).unwrap();
    let mut response = agent()
        .run(request)
        .unwrap_or_else(|e| panic!("{method} {path}: {e}"));
    let status = response.status().as_u16();
    let head: String = response
        .headers()
        .iter()
        .map(|(k, v)| format!("{}: {}\n", k, v.to_str().unwrap_or_default()))
        .collect();
    let mut out = Vec::new();
    response
        .body_mut()
        .as_reader()
        .read_to_end(&mut out)
        .unwrap_or_else(|e| panic!("{method} {path}: the body: {e}"));
    (status, head.to_ascii_lowercase(), out)
}

/// `GET path`: the status and the body's bytes (a file, CSV, YAML).
pub fn get_bytes(addr: &str, path: &str) -> (u16, Vec<u8>) {
    http(addr, "GET", path, &[], b"")
}

pub fn get(addr: &str, path: &str) -> (u16, Value) {
    let (status, body) = get_bytes(addr, path);
    (status, serde_json::from_slice(&body).unwrap_or(Value::Null))
}

/// The first robot of the server at `addr` whose `key` is `value`, as
/// `GET /robots` lists it.
fn robot_where(addr: &str, key: &str, value: &str) -> Value {
    let (_, robots) = get(addr, "/api/v1/robots");
    robots
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r[key] == value)
        .unwrap_or_else(|| panic!("no robot of {key} {value} in {robots}"))
        .clone()
}

/// The robot `name` of the server at `addr`.
pub fn robot_named(addr: &str, name: &str) -> Value {
    robot_where(addr, "name", name)
}

/// The id of the first robot of `kind` of the server at `addr`.
pub fn robot_of_kind(addr: &str, kind: &str) -> i64 {
    robot_where(addr, "kind", kind)["id"].as_i64().unwrap()
}

pub fn post(addr: &str, path: &str, body: &Value) -> (u16, Value) {
    let (status, body) = http(
        addr,
        "POST",
        path,
        &[("Content-Type", "application/json")],
        body.to_string().as_bytes(),
    );
    (status, serde_json::from_slice(&body).unwrap_or(Value::Null))
}

/// Polls `path` until its `status` is no longer `running`.
pub fn wait_done(addr: &str, path: &str, within: Duration) -> Value {
    let until = Instant::now() + within;
    loop {
        let (status, v) = get(addr, path);
        assert_eq!(status, 200, "{path}: {v}");
        if v["status"] != "running" {
            return v;
        }
        assert!(Instant::now() < until, "{path} never ended");
        std::thread::sleep(Duration::from_millis(20));
    }
}

pub fn wait_trial(addr: &str, session: i64, n: i64) -> Value {
    wait_done(
        addr,
        &format!("/api/v1/sessions/{session}/trials/{n}"),
        Duration::from_secs(60),
    )
}

/// `silc user ARGS… --db DB`, `input` on its standard input: its status,
/// standard output and standard error.
pub fn silc_user(db: &str, args: &[&str], input: &str) -> (bool, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_silc"))
        .arg("user")
        .args(args)
        .args(["--db", db])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
