//! The simulated FR3 for tests: franka-sim with drivers/franka/push_server.py
//! on free loopback ports (shared by the adapter's tests and the server's).

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;

use silc_franka::{PlacedPath, Placement};
use silc_sim::{EnvironmentSpec, ScenarioConfig};

/// One simulator at a time: each takes a core.
static SIM: Mutex<()> = Mutex::new(());

fn root() -> PathBuf {
    // The adapter's tests run in backend/franka, the server's at the top.
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    if here.join("scripts/franka-sim.sh").exists() {
        here.to_path_buf()
    } else {
        here.join("../..")
    }
}

/// The simulator to oneself (one at a time: each takes a core), or `None`
/// (and why, on stderr) where franka-sim cannot be set up.
pub fn sim_lock() -> Option<std::sync::MutexGuard<'static, ()>> {
    let one = SIM
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    sim_available().then_some(one)
}

/// Sets franka-sim up; `false` (and why, on stderr) where it cannot be.
fn sim_available() -> bool {
    let out = Command::new("bash")
        .arg("scripts/franka-sim.sh")
        .arg("setup")
        .current_dir(root())
        .output()
        .expect("bash runs");
    match out.status.code() {
        Some(0) => true,
        Some(77) => {
            eprintln!("SKIP: {}", String::from_utf8_lossy(&out.stdout).trim());
            false
        }
        _ => panic!(
            "scripts/franka-sim.sh setup failed: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ),
    }
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A running simulator; killed when dropped.
pub struct Sim {
    child: Child,
    port: u16,
    pub control: u16,
}

impl Sim {
    /// Starts one on free ports with `pushes` (push_server's pushes, given
    /// through its control port).
    pub fn start(pushes: &[serde_json::Value]) -> Self {
        let (port, control) = (free_port(), free_port());
        let child = Command::new("bash")
            .arg("scripts/franka-sim.sh")
            .args([
                "serve",
                &port.to_string(),
                "--control-port",
                &control.to_string(),
            ])
            .arg("--collision-behavior")
            .arg("--quiet")
            .current_dir(root())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("the simulator starts");
        let check = Command::new("bash")
            .arg("scripts/franka-sim.sh")
            .args(["check", &port.to_string(), "60"])
            .current_dir(root())
            .stdout(Stdio::null())
            .status()
            .unwrap();
        assert!(check.success(), "the simulator did not come up on {port}");
        for push in pushes {
            assert_eq!(post(control, "/push", push), 200, "{push}");
        }
        Self {
            child,
            port,
            control,
        }
    }

    pub fn address(&self) -> String {
        format!("127.0.0.1:{}", self.port)
    }

    pub fn kill(&mut self) {
        // The shell execs python: this is the simulator itself.
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        self.kill();
    }
}

pub fn post(port: u16, path: &str, body: &serde_json::Value) -> u16 {
    let body = body.to_string();
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    write!(
        s,
        "POST {path} HTTP/1.0\r\nHost: localhost\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    let mut answer = String::new();
    s.read_to_string(&mut answer).unwrap();
    answer
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0)
}

/// The preset's simulated person as a push on the arm: the path they want
/// (the nominal path with the detour over the obstacle), placed where the
/// adapter places the session's path, pulled towards with the preset's
/// arm stiffness, damping, dead band and reaction lag.
pub fn teacher_push(config: &ScenarioConfig) -> serde_json::Value {
    let spec = teacher(config);
    let path = silc_learner::NominalPath::new(&config.path).unwrap();
    let wanted = wanted_path(config);
    let placed = PlacedPath::new(path.clone(), &Placement::centred(&path));
    let n = 80;
    let points: Vec<[f64; 3]> = (0..=n)
        .map(|i| {
            let s = path.length() * f64::from(i) / f64::from(n);
            placed.to_base(s, &[wanted.at(s)]).into()
        })
        .collect();
    serde_json::json!({"teacher": {
        "path_m": points,
        "stiffness_n_m": spec.stiffness_n_m,
        "damping_n_s_m": spec.damping_n_s_m,
        "dead_band_m": spec.dead_band_m,
        "reaction_lag_s": spec.reaction_lag_s,
        "max_force_n": 30.0,
        "clock": "motion",
        "t_s": 0.0,
        "duration_s": 1e9
    }})
}

fn teacher(config: &ScenarioConfig) -> &silc_sim::TeacherSpec {
    let EnvironmentSpec::Teacher(spec) = &config.environment else {
        panic!("a teaching preset");
    };
    spec
}

/// The offset from the nominal path the preset's person wants, along `s`.
pub fn wanted_path(config: &ScenarioConfig) -> silc_learner::Profile {
    let path = silc_learner::NominalPath::new(&config.path).unwrap();
    teacher(config).wanted_path(&path).unwrap()
}
