// The tuning lab's batched simulator: one invocation is one variant of the
// session, every trial of it, tick by tick at the control rate. The same
// model as the CPU path (cpu.rs), in f32: the robot's closed loop eq. (10),
// the surface f = ke(s)·(x − x0(s)) with sensor noise, the force filt
// eq. (15), the learning law eq. (21) and the reference eq. (18).
//
// The learned profile lives in one buffer per variant (node-major, so
// neighbouring variants read neighbouring words): a pass only ever moves
// forward, so the previous trial's value of a node is needed again only for
// the node just overwritten, which is kept in a register.
//
// A dispatch advances every variant by at most `p.budget` ticks and keeps
// its state in `states`: software rasterisers (llvmpipe) end an invocation
// after 65 535 loop iterations, and real GPUs' watchdogs dislike
// minute-long dispatches. The host queues as many dispatches as the
// longest variant needs, in one submission.

struct Params {
    nodes: u32,
    trials: u32,
    count: u32,
    budget: u32,
    cell: f32,
    inv_cell: f32,
    length: f32,
    dt: f32,
    min_speed: f32,
    follow: f32,
    min_trial_speed: f32,
    blow_up: f32,
}

struct Variant {
    learning_rate: f32,
    mass: f32,
    damping: f32,
    stiffness: f32,
    environment_scale: f32,
    rest_scale: f32,
    speed: f32,
    speed_change: f32,
    noise: f32,
    seed: u32,
    pad0: u32,
    pad1: u32,
}

@group(0) @binding(0) var<uniform> p: Params;
// Per node: ke (N/m), x0 (m), fd (N), the initial path (m).
@group(0) @binding(1) var<storage, read> tables: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> variants: array<Variant>;
@group(0) @binding(3) var<storage, read_write> profile: array<f32>;
// Per variant: (mean |ef|, peak |ef|) per trial, then the trial it blew up in.
@group(0) @binding(4) var<storage, read_write> results: array<f32>;
@group(0) @binding(5) var<storage, read_write> states: array<State>;

// Where a variant is between dispatches.
struct State {
    trial: u32,
    tick: u32,
    count: u32,
    saved_i: u32,
    finished: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
    filt: vec2<f32>,
    error: vec2<f32>,
    reference: f32,
    saved: f32,
    last_s: f32,
    last_value: f32,
    smoothed: f32,
    sum: f32,
    peak: f32,
    pad3: f32,
}

struct Lookup {
    i: u32,
    w: f32,
}

// Where s falls on the grid, as silc_learner::Profile::at has it.
fn lookup(s: f32) -> Lookup {
    let n = p.nodes;
    if (n == 1u || s <= 0.0) {
        return Lookup(0u, 0.0);
    }
    let x = s * p.inv_cell;
    let i = u32(x);
    if (i >= n - 1u) {
        return Lookup(n - 1u, 0.0);
    }
    var w = x - f32(i);
    if (i + 2u == n) {
        // The last cell may be shorter.
        let s0 = f32(i) * p.cell;
        w = min((s - s0) / (p.length - s0), 1.0);
    }
    return Lookup(i, w);
}

fn table_at(l: Lookup) -> vec4<f32> {
    let a = tables[l.i];
    if (l.w == 0.0) {
        return a;
    }
    return a + l.w * (tables[l.i + 1u] - a);
}

// The highest node at or before s: lookup's i, and the last node at the end.
fn crossed(s: f32) -> u32 {
    if (s >= p.length) {
        return p.nodes - 1u;
    }
    return min(u32(s * p.inv_cell), p.nodes - 1u);
}

fn node_s(i: u32) -> f32 {
    return min(f32(i) * p.cell, p.length);
}

fn pcg(x: u32) -> u32 {
    let state = x * 747796405u + 2891336453u;
    let word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

fn gaussian(seed: u32, trial: u32, tick: u32) -> f32 {
    let h1 = pcg(seed ^ pcg((trial * 0x9E3779B9u) ^ pcg(tick)));
    let h2 = pcg(h1);
    let u1 = f32((h1 >> 8u) + 1u) / 16777216.0;
    let u2 = f32(h2 >> 8u) / 16777216.0;
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

// The trapezoidal step of m·ÿ + scale·c·ẏ + k·y = u (silc_learner's
// SecondOrder), with the coefficients of the trial.
struct Coefficients {
    a: f32,
    b: f32,
    inv_mass: f32,
    inv_det: f32,
}

// Trial j's speed, the speed its damping is scaled by, and the integrator.
struct Trial {
    speed: f32,
    v_eff: f32,
    limit: f32,
    c: Coefficients,
}

fn trial(vr: Variant, j: u32) -> Trial {
    let speed = max(vr.speed + vr.speed_change * f32(j), p.min_trial_speed);
    let v_eff = max(speed, p.min_speed);
    let a = vr.stiffness / vr.mass;
    let b = v_eff * vr.damping / vr.mass;
    let c = Coefficients(a, b, 1.0 / vr.mass, 1.0 / (1.0 + 0.5 * p.dt * b + 0.25 * p.dt * p.dt * a));
    return Trial(speed, v_eff, TRIAL_TIME_FACTOR * p.length / speed + TRIAL_TIME_MARGIN_S, c);
}

fn step(state: vec2<f32>, c: Coefficients, u: f32) -> vec2<f32> {
    let h = p.dt;
    let r0 = state.x + 0.5 * h * state.y;
    let r1 = state.y + 0.5 * h * (-c.a * state.x - c.b * state.y) + h * u * c.inv_mass;
    return vec2<f32>(
        (r0 * (1.0 + 0.5 * h * c.b) + 0.5 * h * r1) * c.inv_det,
        (r1 - 0.5 * h * c.a * r0) * c.inv_det,
    );
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let v = gid.x;
    if (v >= p.count) {
        return;
    }
    var st = states[v];
    if (st.finished != 0u) {
        return;
    }
    let vr = variants[v];
    let stride = p.count;
    let out = v * (2u * p.trials + 1u);
    var tr = trial(vr, st.trial);
    for (var n = 0u; n < p.budget; n++) {
        let j = st.trial;
        if (st.tick == 0u) {
            // A trial begins: at rest on the current profile's start.
            st.filt = vec2<f32>(0.0, 0.0);
            st.error = vec2<f32>(0.0, 0.0);
            st.reference = profile[v];
            st.saved_i = 0xffffffffu;
            st.sum = 0.0;
            st.count = 0u;
            st.peak = 0.0;
        }
        let s = min(f32(st.tick) * tr.speed * p.dt, p.length);
        let l = lookup(s);
        let t = table_at(l);
        // Sense: the surface pushes back.
        let x = st.reference + st.error.x;
        var force = t.x * vr.environment_scale * (x - t.y * vr.rest_scale);
        if (vr.noise > 0.0) {
            force += vr.noise * gaussian(vr.seed, j, st.tick);
        }
        let ef = force - t.z;
        let mag = abs(ef);
        if (!(mag < p.blow_up)) {
            results[out + 2u * (j - 1u)] = select(mag, st.sum / f32(st.count), st.count > 0u);
            results[out + 2u * (j - 1u) + 1u] = mag;
            results[out + 2u * p.trials] = f32(j);
            st.finished = 1u;
            break;
        }
        st.sum += mag;
        st.count += 1u;
        st.peak = max(st.peak, mag);
        // The previous trial's profile at s.
        var p0 = profile[l.i * stride + v];
        if (l.i == st.saved_i) {
            p0 = st.saved;
        }
        var before = p0;
        if (l.w != 0.0) {
            var p1 = profile[(l.i + 1u) * stride + v];
            if (l.i + 1u == st.saved_i) {
                p1 = st.saved;
            }
            before = p0 + l.w * (p1 - p0);
        }
        // eq. (15), then eq. (21).
        let ev = -st.filt.y;
        st.filt = step(st.filt, tr.c, ef);
        let value = before - vr.learning_rate * ef + ev / tr.v_eff;
        if (st.tick == 0u) {
            st.saved_i = 0u;
            st.saved = profile[v];
            profile[v] = value;
            st.smoothed = before;
        } else if (s > st.last_s) {
            // Every node crossed since the last tick, on the line between
            // the ticks. "Crossed" by the same floor(s/Δs) the lookup takes,
            // so a read never meets a node it thinks unwritten that was
            // written (f32 rounds s·(1/Δs) and i·Δs differently).
            let slope = (value - st.last_value) / (s - st.last_s);
            let first = crossed(st.last_s) + 1u;
            let last = crossed(s);
            for (var i = first; i <= last; i++) {
                let k = i * stride + v;
                st.saved_i = i;
                st.saved = profile[k];
                profile[k] = st.last_value + slope * (node_s(i) - st.last_s);
            }
        }
        st.last_s = s;
        st.last_value = value;
        st.smoothed += p.follow * (value - st.smoothed);
        // eq. (18), then the closed loop eq. (10) over the period.
        let next_reference = st.filt.x + st.smoothed;
        st.error = step(st.error, tr.c, -ef);
        st.reference = next_reference;
        st.tick += 1u;
        if (s >= p.length || f32(st.tick) * p.dt >= tr.limit) {
            results[out + 2u * (j - 1u)] = st.sum / f32(st.count);
            results[out + 2u * (j - 1u) + 1u] = st.peak;
            st.tick = 0u;
            st.trial += 1u;
            if (st.trial > p.trials) {
                st.finished = 1u;
                break;
            }
            tr = trial(vr, st.trial);
        }
    }
    states[v] = st;
}
