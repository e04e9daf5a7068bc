// The frame loop, and the frame-time benchmark that measures it.

import type { Session } from "./api";
import { chartSampleCount, redrawCharts } from "./charts";
import type { LiveSample } from "./live";
import { onLive } from "./sessions";
import { state } from "./state";
import { draw, fit } from "./workspace";

/** How long each frame's drawing took (ms), for `?bench`. */
const frameWork: number[] = [];

function frame(now: number): void {
  const t0 = performance.now();
  redrawCharts(now);
  if (state.live || state.redraw) {
    state.redraw = false;
    draw();
  }
  frameWork.push(performance.now() - t0);
  if (frameWork.length > 10_000) frameWork.splice(0, 5_000);
  requestAnimationFrame(frame);
}

/** Redraws the charts and the live workspace every animation frame. */
export function startFrames(): void {
  requestAnimationFrame(frame);
}


/**
 * The frame-time benchmark (`?bench`): 20 trial paths of 5 000 points on the
 * workspace and a synthetic live stream at 1 kHz in 10 ms messages for
 * `seconds`; resolves to the frame times (ms). Used by `e2e/frame-bench.mjs`
 * as `window.silcFrameBench`.
 */
export async function frameBench(seconds: number): Promise<{ intervals: number[]; work: number[]; sent: number; charted: number }> {
  const points = 5000;
  const length = 0.4;
  const limit = { value: 1000, action: "abort" as const };
  const safety = { force_n: limit, reference_step_m: limit, speed_m_s: limit, deviation_m: limit, workspace_action: "abort" as const };
  const model = { path: { points: [[0.5, 0], [0.9, 0]] }, impedance: { mass_kg: 1, damping_n_s_m: 6, stiffness_n_m: 9 }, learning_rate_m_n: 0.08 };
  const session: Session = {
    id: 0, name: "bench", robot_id: 0, status: "active", epoch: 0,
    scenario: model, session: model, world: null, safety, limits_in_force: safety, safety_ceiling: safety, accept_threshold_n: 0.05,
    obstacles: [{ id: 1, shape: { kind: "rectangle", center_m: [0.7, 0], size_m: [0.08, 0.12] }, pass: "above" }],
    trials: 20, trial_running: true, created_at: "", updated_at: "", version: 0,
  };
  state.session = session;
  state.trials = [];
  for (let n = 1; n <= 20; n++) {
    const values = Array.from({ length: points }, (_, i) => 0.08 * (1 - 0.7 ** n) * Math.sin((Math.PI * i) / (points - 1)) ** 2);
    state.trials.push({ number: n, kind: "learning", status: "completed", abort_reason: null, epoch: 0, started_at: "", samples: 0, speed_m_s: 0.1,
      mean_abs_force_error_n: 0.1 * 0.7 ** n, rms_force_error_n: null, max_abs_force_error_n: null, suggest_accept: false });
    state.profiles.set(n, { trial: n, path: session.scenario.path, profiles: [{ grid: { length, cell: length / (points - 1) }, values }] });
  }
  fit();
  onLive({ type: "trial_started", trial: 21, kind: "learning" });
  let t = 0;
  let sent = 0;
  const feed = setInterval(() => {
    const samples: LiveSample[] = [];
    for (let k = 0; k < 10; k++, t += 0.001) {
      samples.push({ t_s: t, s_m: (t * 0.1) % length, speed_m_s: 0.1, x_m: 0.05 * Math.sin(t), x2_m: 0, v_m_s: 0, v2_m_s: 0,
        f_n: Math.sin(7 * t), f2_n: 0, reference_m: 0, reference2_m: 0 });
    }
    onLive({ type: "samples", trial: 21, sent_unix_ms: Date.now(), samples });
    sent += samples.length;
  }, 10);
  const frames: number[] = [];
  frameWork.length = 0;
  await new Promise<void>((done) => {
    let last = performance.now();
    const end = last + seconds * 1000;
    const tick = (now: number) => {
      frames.push(now - last);
      last = now;
      if (now < end) requestAnimationFrame(tick);
      else done();
    };
    requestAnimationFrame(tick);
  });
  clearInterval(feed);
  return { intervals: frames.slice(5), work: frameWork.slice(5), sent, charted: chartSampleCount() };
}
