"""The chaos soak (`scripts/soak.sh --minutes M --seed N`): a fleet on one
throwaway PostgreSQL, and a SQLite station, run trials back to back while a
seeded schedule of faults hits them; afterwards `soak_check.py` reads what
was stored against what the drivers sent and the clients saw.

The cluster: cells a, b and c, a `silc serve` each with a bridge robot
(`silc robot-sim --log`, real time) and a simulated robot; a second server
of cell a sharing its simulated robot (the lease decides who drives it);
station d on SQLite in a small file system of its own. A worker per robot
creates its session, runs trials back to back, changes parameters,
discards, accepts and exports meanwhile; two live WebSocket clients per
cell. Every connection to PostgreSQL and every bridge link passes a relay
of this script's, which can delay and cut them.

The faults, at random from the seed: `kill -9` of a server (restarted
after a pause), SIGSTOP/SIGCONT of a server or a driver, a driver killed
(and started again), PostgreSQL stopped for a while or restarted, delay on
a relay, every connection of a relay cut, the SQLite station's disk full
for a moment. All of it on loopback; every loop bounded in count and time;
everything it started is stopped when it ends, whatever happens.
"""

import argparse
import base64
import json
import os
import random
import shutil
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import soak_check  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# What a server may use at most (KiB of resident memory).
MEMORY_BOUND_KIB = 1024 * 1024

# Trials a worker runs in one session before it starts another.
TRIALS_PER_SESSION = 12

# How long the run may take to settle after the faults (s).
SETTLE_S = 90

# The end of the whole run: relays, supervisors and live clients stop.
stopping = threading.Event()
# The end of the faults: the workers finish what they do and stop.
calm = threading.Event()


def log(text):
    print(f"[soak {time.strftime('%H:%M:%S')}] {text}", flush=True)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# --- a relay that can delay and cut connections ---


class Relay:
    """Forwards 127.0.0.1:`port` to `target`; `delay_s` holds every chunk
    that long; `cut()` resets every connection open now."""

    def __init__(self, name, target_port):
        self.name = name
        self.target = ("127.0.0.1", target_port)
        self.port = free_port()
        self.delay_s = 0.0
        # Until then nothing passes (lost packets: TCP sends them again).
        self.blackhole_until = 0.0
        self.lock = threading.Lock()
        self.conns = []
        self.listener = socket.socket()
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.listener.bind(("127.0.0.1", self.port))
        self.listener.listen(64)
        self.listener.settimeout(0.5)
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self):
        while not stopping.is_set():
            try:
                client, _ = self.listener.accept()
            except (socket.timeout, OSError):
                continue
            try:
                upstream = socket.create_connection(self.target, timeout=2)
            except OSError:
                client.close()
                continue
            for s in (client, upstream):
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                s.settimeout(None)
            with self.lock:
                self.conns.append((client, upstream))
            threading.Thread(target=self._pipe, args=(client, upstream), daemon=True).start()
            threading.Thread(target=self._pipe, args=(upstream, client), daemon=True).start()

    def _pipe(self, src, dst):
        try:
            while True:
                data = src.recv(65536)
                if not data:
                    break
                if self.delay_s:
                    time.sleep(self.delay_s)
                while time.time() < self.blackhole_until and not stopping.is_set():
                    time.sleep(0.05)
                dst.sendall(data)
        except OSError:
            pass
        for s in (src, dst):
            try:
                s.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            s.close()
        with self.lock:
            self.conns = [c for c in self.conns if src not in c]

    def cut(self):
        """Resets every connection open now. Each socket is shut down, not
        closed: a close from here would leave the pipe threads blocked on
        the connection (and their file descriptors free for the next
        connection to reuse); the shutdown wakes them, and their close then
        resets the connection (SO_LINGER 0)."""
        with self.lock:
            conns, self.conns = self.conns, []
        for pair in conns:
            for s in pair:
                try:
                    s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
                    s.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass
        return len(conns)

    def close(self):
        self.cut()
        self.listener.close()


# --- processes ---


class Proc:
    """A process this script started and keeps: restarted by `start`,
    killed, stopped and continued by the faults, always ended at the end."""

    def __init__(self, name, argv, log_path):
        self.name = name
        self.argv = argv
        self.log_path = log_path
        self.p = None
        self.lock = threading.Lock()
        self.peak_kib = 0
        self.down = False  # held down by a fault

    def start(self):
        with self.lock:
            if self.p is not None and self.p.poll() is None:
                return
            out = open(self.log_path, "ab")
            self.p = subprocess.Popen(self.argv, stdout=out, stderr=out, cwd=ROOT)
            out.close()

    def alive(self):
        return self.p is not None and self.p.poll() is None

    def signal(self, sig):
        with self.lock:
            if self.alive():
                try:
                    self.p.send_signal(sig)
                    return True
                except ProcessLookupError:
                    pass
        return False

    def kill9(self):
        if self.signal(signal.SIGKILL):
            self.p.wait(timeout=10)

    def rss_kib(self):
        if not self.alive():
            return 0
        try:
            with open(f"/proc/{self.p.pid}/status", encoding="utf-8") as f:
                for line in f:
                    if line.startswith("VmRSS:"):
                        return int(line.split()[1])
        except OSError:
            pass
        return 0

    def stop(self):
        if self.alive():
            self.p.send_signal(signal.SIGCONT)
            self.p.terminate()
            try:
                self.p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait(timeout=10)


# --- HTTP and the record of every answer ---


class Api:
    def __init__(self):
        self.lock = threading.Lock()
        self.responses = []  # every 5xx, and a count of the rest
        self.unanswered = []  # no answer (a server killed, stopped, or slow)
        self.counts = {}

    def call(self, server, method, path, body=None, timeout=10):
        """(status, parsed body) — status 0 where no answer came."""
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(
            f"http://{server.addr}/api/v1{path}",
            data=data,
            method=method,
            headers={"content-type": "application/json"} if data is not None else {},
        )
        try:
            with urllib.request.urlopen(req, timeout=timeout) as r:
                status, raw = r.status, r.read()
        except urllib.error.HTTPError as e:
            status, raw = e.code, e.read()
        except (OSError, urllib.error.URLError, TimeoutError):
            status, raw = 0, b""
        with self.lock:
            self.counts[status] = self.counts.get(status, 0) + 1
            if status == 0:
                self.unanswered.append({"server": server.name, "method": method, "path": path, "at": time.time()})
            if status >= 500:
                self.responses.append(
                    {
                        "server": server.name,
                        "method": method,
                        "path": path,
                        "status": status,
                        "body": raw[:300].decode("utf-8", "replace"),
                        "at": time.time(),
                    }
                )
        try:
            parsed = json.loads(raw) if raw else None
        except ValueError:
            parsed = None
        return status, parsed


class Server(Proc):
    def __init__(self, name, argv, log_path, addr):
        super().__init__(name, argv, log_path)
        self.addr = addr

    def wait_up(self, api, seconds=60):
        until = time.time() + seconds
        while time.time() < until and not stopping.is_set():
            if self.alive():
                status, _ = api.call(self, "GET", "/robots", timeout=3)
                if status == 200:
                    return True
            time.sleep(0.25)
        return False


# --- a minimal WebSocket client (the live stream) ---


def ws_connect(addr, path, timeout=5):
    host, port = addr.rsplit(":", 1)
    s = socket.create_connection((host, int(port)), timeout=timeout)
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall(
        (
            f"GET {path} HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
        ).encode()
    )
    head = b""
    while b"\r\n\r\n" not in head:
        chunk = s.recv(4096)
        if not chunk:
            raise OSError("closed during the handshake")
        head += chunk
    if b" 101 " not in head.split(b"\r\n", 1)[0]:
        raise OSError(head.split(b"\r\n", 1)[0].decode("latin-1"))
    return s, head.split(b"\r\n\r\n", 1)[1]


def ws_messages(s, buf):
    """Yields each text message (server frames are unmasked)."""
    def need(n):
        nonlocal buf
        while len(buf) < n:
            chunk = s.recv(65536)
            if not chunk:
                raise OSError("closed")
            buf += chunk
        out, buf = buf[:n], buf[n:]
        return out

    parts = b""
    while True:
        b0, b1 = need(2)
        n = b1 & 0x7F
        if n == 126:
            n = struct.unpack(">H", need(2))[0]
        elif n == 127:
            n = struct.unpack(">Q", need(8))[0]
        payload = need(n)
        op = b0 & 0x0F
        if op == 8:
            return
        if op in (0, 1):
            parts += payload
            if b0 & 0x80:
                yield parts.decode("utf-8", "replace")
                parts = b""


class LiveClient(threading.Thread):
    """Watches the live stream of a worker's session on one server,
    reconnecting (and following the worker to its next session)."""

    def __init__(self, server, worker, seen, lock):
        super().__init__(daemon=True)
        self.server, self.worker, self.seen, self.lock = server, worker, seen, lock
        self.messages = 0
        self.reconnects = 0

    def run(self):
        while not stopping.is_set():
            session = self.worker.session
            try:
                s, rest = ws_connect(self.server.addr, f"/api/v1/sessions/{session}/live?rate_hz=10")
                s.settimeout(30)
                for m in ws_messages(s, rest):
                    self.messages += 1
                    if stopping.is_set() or self.worker.session != session:
                        break
                    try:
                        msg = json.loads(m)
                    except ValueError:
                        continue
                    if msg.get("type") == "trial_ended":
                        t = msg.get("trial") or {}
                        with self.lock:
                            self.seen.append(
                                {"session": session, "number": t.get("number"), "status": t.get("status")}
                            )
                s.close()
            except OSError:
                pass
            self.reconnects += 1
            stopping.wait(1.0)


# --- the workers: trials back to back, and the writes around them ---


class Worker(threading.Thread):
    def __init__(self, name, robot_name, servers, api, rng, acks, lock):
        super().__init__(daemon=True)
        self.name_ = name
        self.robot_name = robot_name
        self.servers = servers  # the servers that may drive it (the first its own)
        self.api, self.rng, self.acks, self.lock = api, rng, acks, lock
        self.session = None
        self.session_server = None
        self.trials = 0
        self.session_started_at = -1
        self.threshold_k = 0

    def ack(self, what, check):
        with self.lock:
            self.acks.append({"what": what, "check": check})

    def server(self):
        return self.servers[self.rng.randrange(len(self.servers))]

    def robot_id(self, server):
        status, robots = self.api.call(server, "GET", "/robots")
        if status != 200:
            return None
        for r in robots:
            if r["name"] == self.robot_name:
                return r["id"]
        return None

    def ensure_session(self):
        # A new session every few trials, as an operator starts over: the
        # presets plan each trial a little faster than the last.
        if self.session is not None and self.trials % TRIALS_PER_SESSION != 0:
            return True
        if self.session is not None and self.trials == self.session_started_at:
            return True
        server = self.servers[0]
        rid = self.robot_id(server)
        if rid is None:
            return False
        name = f"soak {self.robot_name}"
        status, s = self.api.call(
            server, "POST", "/sessions", {"name": name, "robot_id": rid, "preset": "teach-one-obstacle"}
        )
        if status == 201:
            self.session, self.session_server = s["id"], server
            self.session_started_at = self.trials
            self.ack(f"session {s['id']} created on {server.name}", {"kind": "session", "server": server.name, "id": s["id"], "name": name})
            return True
        return False

    def run(self):
        while not calm.is_set():
            try:
                self.step()
            except Exception as e:  # a worker never dies of a fault
                log(f"{self.name_}: {e!r}")
                calm.wait(1.0)

    def step(self):
        if not self.ensure_session():
            calm.wait(1.0)
            return
        sid = self.session
        server = self.server()
        status, t = self.api.call(server, "POST", f"/sessions/{sid}/trials", {})
        if status == 409 and len(self.servers) > 1:
            server = [s for s in self.servers if s is not server][0]
            status, t = self.api.call(server, "POST", f"/sessions/{sid}/trials", {})
        if status != 202:
            calm.wait(0.5)
            return
        n = t["number"]
        self.trials += 1
        self.ack(f"trial {sid}/{n} started on {server.name}", {"kind": "trial", "server": server.name, "session": sid, "number": n})
        # Wait for its end (from whichever server answers), bounded.
        until = time.time() + 60
        while time.time() < until and not calm.is_set():
            calm.wait(0.5)
            st, tr = self.api.call(self.any_server(), "GET", f"/sessions/{sid}/trials/{n}", timeout=5)
            if st == 200 and tr["status"] != "running":
                break
        if calm.is_set():
            return
        roll = self.rng.random()
        target = self.any_server()
        if roll < 0.25:
            self.threshold_k += 1
            value = round(0.05 + 1e-4 * self.threshold_k, 6)
            st, _ = self.api.call(target, "PATCH", f"/sessions/{sid}", {"accept_threshold_n": value})
            if st == 200:
                self.ack(
                    f"session {sid}'s accept threshold set to {value} on {target.name}",
                    {"kind": "threshold", "server": target.name, "session": sid, "at_least": value},
                )
        elif roll < 0.35:
            st, tr = self.api.call(target, "GET", f"/sessions/{sid}/trials/{n}")
            if st == 200 and tr["status"] == "completed":
                st, _ = self.api.call(target, "POST", f"/sessions/{sid}/trials/{n}/discard", {})
                if st == 200:
                    self.ack(f"trial {sid}/{n} discarded on {target.name}", {"kind": "discard", "server": target.name, "session": sid, "number": n})
        elif roll < 0.5:
            st, p = self.api.call(target, "POST", f"/sessions/{sid}/accept", {})
            if st == 201:
                self.ack(f"accepted path {p['id']} of session {sid} on {target.name}", {"kind": "accepted", "server": target.name, "id": p["id"]})
                self.api.call(target, "GET", f"/accepted-paths/{p['id']}/export?format=csv")

    def any_server(self):
        alive = [s for s in self.servers if s.alive()]
        return (alive or self.servers)[0]


# --- the faults ---


FAULTS = ["kill9_server", "stop_server", "stop_driver", "kill_driver", "pg_stop", "pg_restart", "delay", "loss", "cut", "disk_full"]


def schedule(rng, seconds, short):
    """The faults, their start (s from the run's start), target choice and
    length: one every 3–9 s, every kind once before any twice."""
    out = []
    t = 5.0
    # Every kind once first, in a random order; then any.
    first = FAULTS[:]
    rng.shuffle(first)
    while t < seconds - 5:
        kind = first.pop() if first else rng.choice(FAULTS)
        out.append(
            {
                "at_s": round(t, 2),
                "kind": kind,
                "pick": rng.random(),
                "length_s": round(
                    {
                        "kill9_server": rng.uniform(0.5, 5),
                        "stop_server": rng.uniform(1, 15),
                        "stop_driver": rng.uniform(0.2, 3),
                        "kill_driver": rng.uniform(0.2, 3),
                        "pg_stop": rng.uniform(1, 8 if short else 20),
                        "pg_restart": 0,
                        "delay": rng.uniform(2, 10),
                        "loss": rng.uniform(0.5, 15),
                        "cut": 0,
                        "disk_full": rng.uniform(2, 6),
                    }[kind],
                    2,
                ),
                "delay_s": round(rng.uniform(0.005, 0.1), 3),
            }
        )
        t += rng.uniform(3, 9)
    return out


def who(p):
    """A process as a fault report names it."""
    return p.name if isinstance(p, Server) else f"the driver of {p.name}"


class Chaos:
    def __init__(self, fleet_servers, all_servers, drivers, relays, pg_relay, disk, pg_env):
        self.fleet_servers, self.all_servers = fleet_servers, all_servers
        self.drivers, self.relays, self.pg_relay = drivers, relays, pg_relay
        self.disk, self.pg_env = disk, pg_env
        self.pg_lock = threading.Lock()
        self.done = {}
        self.active = []

    def pg(self, cmd):
        return subprocess.run(
            ["bash", "-c", f"source scripts/pg.sh && {cmd}"], cwd=ROOT, env=self.pg_env,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=120,
        ).returncode == 0

    def run(self, fault):
        kind, pick, length = fault["kind"], fault["pick"], fault["length_s"]
        pick_of = lambda xs: xs[int(pick * len(xs)) % len(xs)]  # noqa: E731
        what = kind
        if kind in ("kill9_server", "kill_driver"):
            p = pick_of(self.all_servers if kind == "kill9_server" else self.drivers)
            p.down = True
            p.kill9()
            time.sleep(length)
            # Started before it is no longer held down: the supervisor,
            # seeing it down and dead of our -9 in between, took it for a
            # crash.
            p.start()
            p.down = False
            what = f"kill -9 {who(p)}, started again after {length} s"
        elif kind in ("stop_server", "stop_driver"):
            p = pick_of(self.all_servers if kind == "stop_server" else self.drivers)
            p.signal(signal.SIGSTOP)
            time.sleep(length)
            p.signal(signal.SIGCONT)
            what = f"SIGSTOP {who(p)} for {length} s"
        elif kind in ("pg_stop", "pg_restart"):
            if not self.pg_lock.acquire(blocking=False):
                return None
            try:
                self.pg("pg_stop_server")
                time.sleep(length)
                self.pg("pg_start_again")
            finally:
                self.pg_lock.release()
            what = f"PostgreSQL stopped for {length} s" if kind == "pg_stop" else "PostgreSQL restarted"
        elif kind == "delay":
            r = pick_of(self.relays + [self.pg_relay])
            r.delay_s = fault["delay_s"]
            time.sleep(length)
            r.delay_s = 0.0
            what = f"{fault['delay_s'] * 1000:.0f} ms of delay on {r.name} for {length} s"
        elif kind == "loss":
            r = pick_of(self.relays + [self.pg_relay])
            r.blackhole_until = time.time() + length
            time.sleep(length)
            what = f"every packet on {r.name} lost for {length} s"
        elif kind == "cut":
            r = pick_of(self.relays + [self.pg_relay])
            n = r.cut()
            what = f"{n} connection(s) of {r.name} cut"
        elif kind == "disk_full":
            if not self.disk:
                return None
            filler = os.path.join(self.disk, "filler")
            with open(filler, "wb") as f:
                try:
                    while True:
                        f.write(b"\0" * (1 << 20))
                        f.flush()
                except OSError:
                    pass
            time.sleep(length)
            os.remove(filler)
            what = f"the SQLite station's disk full for {length} s"
        return what

    def thread(self, fault):
        try:
            what = self.run(fault)
        except Exception as e:  # noqa: BLE001
            what = f"{fault['kind']} failed: {e!r}"
        if what:
            log(f"fault: {what}")
            self.done[fault["kind"]] = self.done.get(fault["kind"], 0) + 1

    def play(self, faults, t0):
        for f in faults:
            while not calm.is_set() and time.time() < t0 + f["at_s"]:
                time.sleep(0.1)
            if calm.is_set():
                break
            th = threading.Thread(target=self.thread, args=(f,), daemon=True)
            th.start()
            self.active.append(th)

    def heal(self):
        for th in self.active:
            th.join(timeout=60)
        for r in self.relays + [self.pg_relay]:
            r.delay_s = 0.0
            r.blackhole_until = 0.0
        self.pg("pg_start_again")


# --- the run ---


def main():
    # Stopped from outside (Ctrl-C, a CI's timeout): everything it started
    # is stopped on the way out.
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, lambda n, _f: sys.exit(128 + n))
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=2.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "debug", "silc"))
    ap.add_argument("--out", default=os.path.join(ROOT, "target", "soak"))
    args = ap.parse_args()
    if not (0.5 <= args.minutes <= 120):
        sys.exit("--minutes: 0.5 to 120")
    pg_url = os.environ.get("SILC_PG_URL")
    if not pg_url or "PG_DIR" not in os.environ:
        sys.exit("soak.py runs under scripts/soak.sh (a throwaway PostgreSQL: SILC_PG_URL, PG_DIR)")
    rng = random.Random(args.seed)
    seconds = args.minutes * 60
    faults = schedule(rng, seconds, args.minutes <= 3)
    out = os.path.join(args.out, f"seed-{args.seed}")
    os.makedirs(out, exist_ok=True)
    for f in os.listdir(out):
        os.remove(os.path.join(out, f)) if os.path.isfile(os.path.join(out, f)) else None
    log(f"seed {args.seed}, {args.minutes} min, {len(faults)} faults scheduled:")
    for f in faults:
        print(f"  at {f['at_s']:7.2f} s  {f['kind']:<13} pick {f['pick']:.3f}  {f['length_s']} s", flush=True)

    procs = []
    relays = []
    disk = None
    mounted = False
    api = Api()
    try:
        pg_port = int(os.environ["PG_PORT"])
        pg_relay = Relay("the database link", pg_port)
        relays_all = [pg_relay]
        db = f"postgres://silc@127.0.0.1:{pg_relay.port}/silc_soak_{args.seed}_{os.getpid()}"
        # The SQLite station in a small file system of its own.
        disk = os.path.join(out, "disk")
        os.makedirs(disk, exist_ok=True)
        if os.path.ismount(disk):  # left by a run that was killed
            subprocess.run(["umount", "-l", disk], stderr=subprocess.DEVNULL)
        mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=512m", "tmpfs", disk],
                                 stderr=subprocess.DEVNULL).returncode == 0
        if not mounted:
            log("no tmpfs here (not root?): the disk-full fault is left out")
        servers = {}

        def server(name, cell, robots, dbu):
            addr = f"127.0.0.1:{free_port()}"
            argv = [args.bin, "serve", "--db", dbu, "--cell", cell, "--addr", addr, "--log-level", "info"]
            for r in robots:
                argv += ["--robot", r]
            s = Server(name, argv, os.path.join(out, f"{name}.log"), addr)
            servers[name] = s
            procs.append(s)
            return s

        drivers = []
        for cell in ("a", "b", "c"):
            bridge_port = free_port()
            relay = Relay(f"the bridge link of cell-{cell}", bridge_port)
            relays.append(relay)
            relays_all.append(relay)
            server(f"cell-{cell}", f"cell-{cell}", ["sim", f"bridge:127.0.0.1:{bridge_port}"], db)
            d = Proc(f"cell-{cell}/bridge-1", [args.bin, "robot-sim", "--connect", f"127.0.0.1:{relay.port}",
                     "--log", os.path.join(out, f"driver-cell-{cell}.log")], os.path.join(out, f"driver-cell-{cell}.out"))
            drivers.append(d)
            procs.append(d)
        server("cell-a-2", "cell-a", ["sim"], db)
        station = server("station-d", "station-d", ["sim"], f"sqlite:{os.path.join(disk, 'silc.db')}")
        fleet = [s for s in servers.values() if s is not station]
        # The first server creates the database; then the others.
        servers["cell-a"].start()
        if not servers["cell-a"].wait_up(api, 120):
            raise RuntimeError("cell-a did not start: see " + servers["cell-a"].log_path)
        for s in servers.values():
            s.start()
        for s in servers.values():
            if not s.wait_up(api, 120):
                raise RuntimeError(f"{s.name} did not start: see {s.log_path}")
        for d in drivers:
            d.start()
        time.sleep(1.0)

        # Supervisors: a driver or server that exits is started again
        # (unless a fault holds it down); memory is sampled every second.
        crashes = []

        def supervise():
            while not stopping.is_set():
                for p in procs:
                    if not p.down and not p.alive():
                        # A driver exits when its server goes, a server when
                        # the database is down as it starts: started again.
                        # A panic (101) or a signal not ours is a crash.
                        code = p.p.returncode if p.p is not None else None
                        if code is not None and (code == 101 or code < 0):
                            crashes.append({"process": p.name, "code": code, "at": time.time()})
                            log(f"{p.name} crashed (exit {code}): see {p.log_path}")
                        p.start()
                    p.peak_kib = max(p.peak_kib, p.rss_kib()) if isinstance(p, Server) else 0
                stopping.wait(0.5)

        sup = threading.Thread(target=supervise, daemon=True)
        sup.start()

        lock = threading.Lock()
        acks = []
        workers = []
        for i, (robot, on) in enumerate([
            ("cell-a/sim", [servers["cell-a"], servers["cell-a-2"]]),
            ("cell-a/bridge-1", [servers["cell-a"]]),
            ("cell-b/sim", [servers["cell-b"]]),
            ("cell-b/bridge-1", [servers["cell-b"]]),
            ("cell-c/sim", [servers["cell-c"]]),
            ("cell-c/bridge-1", [servers["cell-c"]]),
            ("station-d/sim", [station]),
        ]):
            w = Worker(f"worker {robot}", robot, on, api, random.Random(args.seed * 1000 + i), acks, lock)
            workers.append(w)
            w.start()
        # Live clients, two a cell, once the sessions exist.
        seen = []
        clients = []
        t0 = time.time()
        chaos = Chaos(fleet, list(servers.values()), drivers, relays, pg_relay, disk if mounted else None, dict(os.environ))
        player = threading.Thread(target=chaos.play, args=(faults, t0), daemon=True)
        player.start()
        watched = set()
        while time.time() < t0 + seconds:
            for w in workers:
                if w.session and w.name_ not in watched:
                    watched.add(w.name_)
                    for k in range(2 if "bridge" in w.robot_name else 0):
                        c = LiveClient(w.servers[0] if k == 0 else fleet[len(clients) % len(fleet)], w, seen, lock)
                        clients.append(c)
                        c.start()
            time.sleep(0.5)
        log("the faults end: healing and settling")
        calm.set()
        chaos.heal()
        for p in procs:
            p.signal(signal.SIGCONT)
            if not p.alive():
                p.down = False
                p.start()
        for s in servers.values():
            s.wait_up(api, 120)
        # The workers stop; every trial ends.
        for w in workers:
            w.join(timeout=70)
        until = time.time() + SETTLE_S
        history = None
        diagnosed = False
        while time.time() < until:
            history = collect(api, servers, station, fleet, workers)
            if not any(t["status"] == "running" for t in history["trials"]):
                break
            if not diagnosed and time.time() > until - SETTLE_S / 2:
                diagnosed = True
                diagnose(out, servers.values(), os.environ)
            time.sleep(2)
        for d in drivers:
            d.down = True
            d.stop()
        history["driver_logs"] = {}
        for d in drivers:
            path = os.path.join(out, f"driver-{d.name.split('/')[0]}.log")
            with open(path, encoding="utf-8", errors="replace") as f:
                history["driver_logs"][d.name] = f.read()
        history["acks"] = verify(api, acks, servers, station, fleet)
        history["responses"] = api.responses
        history["unanswered"] = api.unanswered
        history["crashes"] = crashes
        history["live_ends"] = seen
        history["memory_bound_kib"] = MEMORY_BOUND_KIB
        history["memory_peak_kib"] = {s.name: s.peak_kib for s in servers.values()}
        with open(os.path.join(out, "history.json"), "w", encoding="utf-8") as f:
            json.dump(history, f)
        violations = soak_check.check(history)
        samples = sum(len(t["t_s"]) for t in history["trials"])
        statuses = {}
        for t in history["trials"]:
            statuses[t["status"]] = statuses.get(t["status"], 0) + 1
        print(f"\nsoak, seed {args.seed}, {args.minutes} min:")
        print("  faults injected: " + ", ".join(f"{k} {v}" for k, v in sorted(chaos.done.items())))
        print(f"  trials stored: {len(history['trials'])} ({', '.join(f'{k} {v}' for k, v in sorted(statuses.items()))}), samples {samples}")
        print(f"  acknowledged writes checked: {len(history['acks'])}; accepted paths exported: {len(history['exports'])}")
        print(f"  live clients: {len(clients)}, messages {sum(c.messages for c in clients)}, trial ends seen {len(seen)}")
        print("  answers: " + ", ".join(f"{k or 'none'}: {v}" for k, v in sorted(api.counts.items())))
        print("  peak memory: " + ", ".join(f"{s.name} {s.peak_kib // 1024} MiB" for s in servers.values()))
        for v in violations:
            print(f"  VIOLATION {v}")
        print(f"  violations: {len(violations)}" + (f" — replay with --seed {args.seed}" if violations else ""))
        print(f"  history: {os.path.join(out, 'history.json')}")
        return 1 if violations else 0
    finally:
        stopping.set()
        for p in procs:
            try:
                p.stop()
            except Exception:  # noqa: BLE001
                pass
        for r in relays:
            r.close()
        if mounted:
            subprocess.run(["umount", "-l", disk], stderr=subprocess.DEVNULL)


def diagnose(out, servers, env):
    """Where a trial that will not end is stuck: every server's threads
    (gdb, where it is installed) and what the database is doing, in
    `out`."""
    log("a trial is still running: the servers' threads and the database's activity go to " + out)
    for s in servers:
        if s.alive():
            subprocess.run(
                ["gdb", "-p", str(s.p.pid), "-batch", "-ex", "thread apply all bt"],
                stdout=open(os.path.join(out, f"{s.name}.stacks.txt"), "wb"),
                stderr=subprocess.DEVNULL, timeout=120, check=False,
            ) if shutil.which("gdb") else None
    psql = os.path.join(env.get("PG_BIN", ""), "psql")
    if os.path.exists(psql):
        subprocess.run(
            [psql, "-h", "127.0.0.1", "-p", env["PG_PORT"], "-U", "silc", "-d", "postgres", "-c",
             "SELECT pid, datname, state, wait_event_type, wait_event, now() - query_start AS for, left(query, 200) FROM pg_stat_activity"],
            stdout=open(os.path.join(out, "pg_stat_activity.txt"), "wb"), stderr=subprocess.STDOUT, timeout=60, check=False,
        )


def parse_time(text):
    """An RFC 3339 UTC timestamp as Unix time (s)."""
    from datetime import datetime, timezone

    if text is None:
        return None
    return datetime.fromisoformat(text.replace("Z", "+00:00")).astimezone(timezone.utc).timestamp()


def collect(api, servers, station, fleet, workers):
    """Every session's trials and samples, from a fleet server and from the
    station; and every accepted path's export."""
    trials = []
    exports = []
    robots_seen = {}
    for source in (fleet[0], station):
        st, sessions = api.call(source, "GET", "/sessions", timeout=30)
        if st != 200:
            raise RuntimeError(f"{source.name}: GET /sessions answered {st}")
        st, robots = api.call(source, "GET", "/robots", timeout=30)
        names = {r["id"]: r["name"] for r in robots or []}
        robots_seen.update(names)
        for s in sessions:
            st, ts = api.call(source, "GET", f"/sessions/{s['id']}/trials", timeout=30)
            period = 1.0 / (s.get("scenario", {}).get("rate_hz") or 1000.0)
            for t in ts or []:
                st, samples = api.call(source, "GET", f"/sessions/{s['id']}/trials/{t['number']}/samples", timeout=60)
                robot = names.get(s["robot_id"], str(s["robot_id"]))
                trials.append({
                    "session": s["id"] if source is not station else f"d{s['id']}",
                    "number": t["number"],
                    "robot": robot,
                    "status": t["status"],
                    "abort_reason": t.get("abort_reason"),
                    "samples": t.get("samples"),
                    "started": parse_time(t.get("started_at")),
                    "ended": parse_time(t.get("ended_at")),
                    "t_s": (samples or {}).get("t_s") or [],
                    "period_s": None if "bridge" in robot else period,
                })
        st, paths = api.call(source, "GET", "/accepted-paths?limit=1000", timeout=30)
        if st != 200:
            raise RuntimeError(f"{source.name}: GET /accepted-paths answered {st}")
        for p in paths or []:
            st, body = api.call(source, "GET", f"/accepted-paths/{p['id']}/export?format=json", timeout=60)
            exports.append({"id": p["id"] if source is not station else f"d{p['id']}", "status": st,
                            "body": json.dumps(body)[:200] if st != 200 else ""})
    return {"trials": trials, "exports": exports}


def verify(api, acks, servers, station, fleet):
    """Each acknowledged write, looked for after the run."""
    out = []
    for a in acks:
        c = a["check"]
        src = station if c["server"] == station.name else fleet[0]
        found, why = False, ""
        if c["kind"] == "session":
            st, s = api.call(src, "GET", f"/sessions/{c['id']}")
            found = st == 200 and s["name"] == c["name"]
            why = f"GET answered {st}"
        elif c["kind"] == "trial":
            st, t = api.call(src, "GET", f"/sessions/{c['session']}/trials/{c['number']}")
            found, why = st == 200, f"GET answered {st}"
        elif c["kind"] == "threshold":
            st, s = api.call(src, "GET", f"/sessions/{c['session']}")
            found = st == 200 and s.get("accept_threshold_n") is not None and s["accept_threshold_n"] >= c["at_least"] - 1e-12
            why = f"GET answered {st}, threshold {s.get('accept_threshold_n') if s else None}"
        elif c["kind"] == "discard":
            st, t = api.call(src, "GET", f"/sessions/{c['session']}/trials/{c['number']}")
            found = st == 200 and t.get("discarded_at") is not None
            why = f"GET answered {st}, discarded_at {t.get('discarded_at') if t else None}"
        elif c["kind"] == "accepted":
            st, _ = api.call(src, "GET", f"/accepted-paths/{c['id']}")
            found, why = st == 200, f"GET answered {st}"
        out.append({"what": a["what"], "found": found, "why": why})
    return out


if __name__ == "__main__":
    sys.exit(main())
