//! What the server's end-to-end tests share: a temporary folder, a
//! `silc serve` process on port 0, HTTP/1.1 by hand, polling a trial.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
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

/// As [`http`], with the response's head too (its lines lowercased).
pub fn http_with_headers(
    addr: &str,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &[u8],
) -> (u16, String, Vec<u8>) {
    let mut s = TcpStream::connect(addr).unwrap();
    let mut req = format!(
        "{method} {path} HTTP/1.1\r\nConnection: close\r\nContent-Length: {}\r\n",
        body.len()
    );
    if !headers.iter().any(|(k, _)| k.eq_ignore_ascii_case("host")) {
        req.push_str(&format!("Host: {addr}\r\n"));
    }
    for (k, v) in headers {
        req.push_str(&format!("{k}: {v}\r\n"));
    }
    req.push_str("\r\n");
    s.write_all(req.as_bytes()).unwrap();
    // A server may answer (413) and close before taking the whole body.
    let _ = s.write_all(body);
    let mut raw = Vec::new();
    let _ = s.read_to_end(&mut raw);
    let split = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("a response");
    let head = String::from_utf8_lossy(&raw[..split]).to_string();
    let status: u16 = head.split_whitespace().nth(1).unwrap().parse().unwrap();
    let mut body = raw[split + 4..].to_vec();
    if head
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked")
    {
        body = dechunk(&body);
    }
    (status, head.to_ascii_lowercase(), body)
}

pub fn dechunk(mut b: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let line_end = b.windows(2).position(|w| w == b"\r\n").unwrap();
        let n =
            usize::from_str_radix(std::str::from_utf8(&b[..line_end]).unwrap().trim(), 16).unwrap();
        if n == 0 {
            return out;
        }
        out.extend_from_slice(&b[line_end + 2..line_end + 2 + n]);
        b = &b[line_end + 4 + n..];
    }
}

pub fn get(addr: &str, path: &str) -> (u16, Value) {
    let (status, body) = http(addr, "GET", path, &[], b"");
    (status, serde_json::from_slice(&body).unwrap_or(Value::Null))
}

/// The robot `name` of the server at `addr`, as `GET /robots` lists it.
pub fn robot_named(addr: &str, name: &str) -> Value {
    let (_, robots) = get(addr, "/api/v1/robots");
    robots
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == name)
        .unwrap_or_else(|| panic!("no robot {name} in {robots}"))
        .clone()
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
