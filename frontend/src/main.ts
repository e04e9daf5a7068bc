// The operator's page: sessions, the workspace, live force, trials.

import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import "./style.css";
import { api, ApiError, type Obstacle, type Session, type Trial, type Profile, type SweepOut } from "./api";
import { Series, envelope } from "./buffer";
import { View, Polyline, profilePoints, hit, shapeFromDrag, ramp, evaluate, type Point, type ShapeLike, type SpatialFunction } from "./geometry";
import { drawBars } from "./bars";
import { drawHeatmap, drawEstimate, cellAt, describeCell, type Layout } from "./heatmap";
import { LiveClient, type LiveMessage } from "./live";

const $ = <T extends HTMLElement>(id: string) => document.getElementById(id) as T;

interface State {
  session: Session | null;
  trials: Trial[];
  profiles: Map<number, Profile>;
  hidden: Set<number>;
  accepted: Profile["profiles"] | null;
  running: number | null;
  robotKind: string;
  live: { s: number; x: number; f: number } | null;
  trip: Point | null;
  replay: Point[] | null;
}

const state: State = {
  session: null, trials: [], profiles: new Map(), hidden: new Set(), accepted: null,
  running: null, robotKind: "sim", live: null, trip: null, replay: null,
};

const view = new View();
const canvas = $<HTMLCanvasElement>("workspace");
const forceNow = new Series(20_000);
const desiredNow = new Series(20_000);
let forceS: { s: number[]; f: number[]; fd: number[]; prevS: number[]; prevF: number[] } = { s: [], f: [], fd: [], prevS: [], prevF: [] };

/** `fd(s)` of the session's first normal axis. */
function desired(s: number): number {
  const fds = state.session?.scenario.desired_force_n as SpatialFunction[] | undefined;
  return evaluate(fds?.[0], s);
}
let live: LiveClient | null = null;
let tool: "select" | "rectangle" | "circle" = "select";
let selected: number | null = null;

/** A message that stays until dismissed: an aborted trial, a lost link. */
function alarm(text: string): void {
  const a = $("alert");
  a.querySelector("span")!.textContent = text;
  a.hidden = false;
}
$("alert-close").addEventListener("click", () => ($("alert").hidden = true));

function say(text: string, kind: "info" | "error" = "info"): void {
  const el = $("status");
  el.textContent = text;
  el.className = kind;
}

function path(): Polyline | null {
  const pts = state.session?.scenario.path.points;
  return pts ? new Polyline(pts.map((p) => [p[0], p[1]] as Point)) : null;
}

// --- charts ---

const timeChart = new uPlot(
  {
    width: 420, height: 170, title: "force (N) against time (s)",
    scales: { x: { time: false } },
    series: [{}, { label: "force f", stroke: "#c0392b", width: 1.5 }, { label: "desired fd", stroke: "#27ae60", width: 1, dash: [6, 4] }],
    axes: [{}, { size: 64 }],
  },
  [[], [], []],
  $("force-time"),
);
const sChart = new uPlot(
  {
    width: 420, height: 170, title: "force (N) against s (m)",
    scales: { x: { time: false } },
    series: [{}, { label: "this trial", stroke: "#c0392b", width: 1.5 }, { label: "desired fd", stroke: "#27ae60", width: 1, dash: [6, 4] }, { label: "previous trial", stroke: "rgba(0,0,0,0.25)", width: 1 }],
    axes: [{}, { size: 64 }],
  },
  [[], [], [], []],
  $("force-s"),
);

let chartsDirty = false;
let chartsAt = 0;
function redrawCharts(now: number): void {
  // Every sample reaches the charts, which redraw at most 30 times a second
  // from a min/max envelope of about two points per pixel.
  if (!chartsDirty || now - chartsAt < 33) return;
  chartsDirty = false;
  chartsAt = now;
  const [t, f] = forceNow.arrays();
  const [, fdt] = desiredNow.arrays();
  timeChart.setData(envelope(t, [f, fdt], 840) as uPlot.AlignedData);
  // uPlot needs one x for all series: the previous trial on this trial's s.
  const { s, f: fs, fd, prevS, prevF } = forceS;
  const [xs, ys, yd] = envelope(s, [fs, fd], 840);
  const prev = xs.map((x) => interpolate(prevS, prevF, x));
  sChart.setData([xs, ys, yd, prev] as uPlot.AlignedData);
}

function interpolate(xs: number[], ys: number[], x: number): number | null {
  if (xs.length === 0) return null;
  let lo = 0;
  let hi = xs.length - 1;
  if (x <= xs[0]) return ys[0];
  if (x >= xs[hi]) return ys[hi];
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (xs[mid] <= x) lo = mid;
    else hi = mid;
  }
  const w = (x - xs[lo]) / (xs[hi] - xs[lo] || 1);
  return ys[lo] + (ys[hi] - ys[lo]) * w;
}

// --- workspace ---

let lastBars: { bars: { label: string; value: number }[]; threshold: number } | null = null;
// The sweep on the tuning lab's heat map, and where its cells are.
let sweepShown: SweepOut | null = null;
let heatLayout: Layout | null = null;

function resize(): void {
  if (lastBars) drawBars($<HTMLCanvasElement>("bars"), lastBars.bars, lastBars.threshold);
  if (sweepShown?.result) showSweep(sweepShown);
  const r = canvas.getBoundingClientRect();
  canvas.width = Math.max(r.width, 300) * devicePixelRatio;
  canvas.height = Math.max(r.height, 200) * devicePixelRatio;
  draw();
}

function fit(): void {
  const p = path();
  if (!p) return;
  const xs = p.points.map((q) => q[0]);
  const ys = p.points.map((q) => q[1]);
  for (const o of state.session?.obstacles ?? []) {
    const r = o.shape.radius_m ?? Math.max(...(o.shape.size_m ?? [0, 0])) / 2;
    xs.push(o.shape.center_m[0] - r, o.shape.center_m[0] + r);
    ys.push(o.shape.center_m[1] - r, o.shape.center_m[1] + r);
  }
  ys.push(-0.1, 0.1);
  view.fit([Math.min(...xs), Math.min(...ys)], [Math.max(...xs), Math.max(...ys)], canvas.width, canvas.height);
  draw();
}

let drag: { kind: "draw" | "move" | "push" | "pan"; from: Point; at: Point; start?: Point } | null = null;

/** The parts that change only with the session or the view, drawn once. */
const layer = document.createElement("canvas");
let layerKey = "";

function staticKey(): string {
  return [view.scale, view.ox, view.oy, canvas.width, canvas.height, state.profiles.size, [...state.hidden].join(","),
    JSON.stringify(state.session?.obstacles ?? []), selected, state.accepted ? 1 : 0, state.session?.id, state.trials.length].join("|");
}

function drawStatic(): void {
  layer.width = canvas.width;
  layer.height = canvas.height;
  const g = layer.getContext("2d");
  if (!g) return;
  g.clearRect(0, 0, layer.width, layer.height);
  drawGrid(g);
  const p = path();
  if (!p) return;
  for (const o of state.session?.obstacles ?? []) drawShape(g, o.shape, o.pass === "above" ? "rgba(41,128,185,0.25)" : "rgba(142,68,173,0.25)", o.id === selected);
  line(g, p.points, "#555", 1.5, [6, 4]);
  // Every trial's path, pale to strong, the latest bold.
  const shown = state.trials.filter((t) => state.profiles.has(t.number));
  shown.forEach((t, i) => {
    if (state.hidden.has(t.number)) return;
    const pr = state.profiles.get(t.number)!.profiles[0];
    const last = i === shown.length - 1;
    line(g, profilePoints(p, pr.grid.cell, pr.values), ramp(i, shown.length), last ? 3 : 1.2);
  });
  if (state.accepted) {
    const pr = state.accepted[0];
    line(g, profilePoints(p, pr.grid.cell, pr.values), "#27ae60", 2.5, [2, 3]);
  }
}

function draw(): void {
  const g = canvas.getContext("2d");
  if (!g) return;
  const key = staticKey();
  if (key !== layerKey) {
    drawStatic();
    layerKey = key;
  }
  g.setTransform(1, 0, 0, 1, 0, 0);
  g.clearRect(0, 0, canvas.width, canvas.height);
  g.drawImage(layer, 0, 0);
  const p = path();
  if (!p) return;
  if (state.replay) line(g, state.replay, "#000", 2);
  // The robot, live.
  if (state.live) {
    const [px, py] = view.toPx(p.at(state.live.s, state.live.x));
    g.fillStyle = "#e67e22";
    g.beginPath();
    g.arc(px, py, 7 * devicePixelRatio, 0, Math.PI * 2);
    g.fill();
  }
  if (state.trip) {
    const [px, py] = view.toPx(state.trip);
    g.strokeStyle = "#c0392b";
    g.lineWidth = 3;
    g.beginPath();
    g.moveTo(px - 8, py - 8); g.lineTo(px + 8, py + 8);
    g.moveTo(px + 8, py - 8); g.lineTo(px - 8, py + 8);
    g.stroke();
  }
  // What the mouse is doing.
  if (drag?.kind === "draw" && tool !== "select") drawShape(g, shapeFromDrag(tool, drag.from, drag.at), "rgba(0,0,0,0.1)", true);
  if (drag?.kind === "push" && state.live) {
    const robot = view.toPx(p.at(state.live.s, state.live.x));
    const to = view.toPx(drag.at);
    g.strokeStyle = "#d35400";
    g.lineWidth = 3;
    g.beginPath();
    g.moveTo(robot[0], robot[1]);
    g.lineTo(to[0], to[1]);
    g.stroke();
    g.fillStyle = "#d35400";
    g.font = `${14 * devicePixelRatio}px sans-serif`;
    g.fillText(`${pushForce(drag.at).toFixed(1)} N`, to[0] + 8, to[1] - 8);
  }
}

function drawGrid(g: CanvasRenderingContext2D): void {
  const step = niceStep(80 / view.scale * devicePixelRatio);
  const [x0, y1] = view.toWorld([0, 0]);
  const [x1, y0] = view.toWorld([canvas.width, canvas.height]);
  g.strokeStyle = "#eee";
  g.fillStyle = "#888";
  g.lineWidth = 1;
  g.font = `${11 * devicePixelRatio}px sans-serif`;
  for (let x = Math.ceil(x0 / step) * step; x <= x1; x += step) {
    const [px] = view.toPx([x, 0]);
    g.beginPath(); g.moveTo(px, 0); g.lineTo(px, canvas.height); g.stroke();
    g.fillText(`${x.toFixed(2)} m`, px + 2, canvas.height - 4);
  }
  for (let y = Math.ceil(y0 / step) * step; y <= y1; y += step) {
    const [, py] = view.toPx([0, y]);
    g.beginPath(); g.moveTo(0, py); g.lineTo(canvas.width, py); g.stroke();
    g.fillText(`${y.toFixed(2)} m`, 2, py - 2);
  }
}

function niceStep(raw: number): number {
  const p = 10 ** Math.floor(Math.log10(raw));
  for (const k of [1, 2, 5, 10]) if (k * p >= raw) return k * p;
  return 10 * p;
}

function line(g: CanvasRenderingContext2D, pts: Point[], color: string, width: number, dash: number[] = []): void {
  g.strokeStyle = color;
  g.lineWidth = width * devicePixelRatio;
  g.setLineDash(dash);
  g.beginPath();
  pts.forEach((q, i) => {
    const [px, py] = view.toPx(q);
    if (i === 0) g.moveTo(px, py);
    else g.lineTo(px, py);
  });
  g.stroke();
  g.setLineDash([]);
}

function drawShape(g: CanvasRenderingContext2D, s: ShapeLike, fill: string, outline: boolean): void {
  g.fillStyle = fill;
  g.strokeStyle = outline ? "#2c3e50" : "rgba(0,0,0,0.3)";
  g.lineWidth = outline ? 2 : 1;
  g.beginPath();
  if (s.kind === "circle") {
    const [px, py] = view.toPx(s.center_m);
    g.arc(px, py, (s.radius_m ?? 0) * view.scale, 0, Math.PI * 2);
  } else {
    const [w, h] = s.size_m ?? [0, 0];
    const [px, py] = view.toPx([s.center_m[0] - w / 2, s.center_m[1] + h / 2]);
    g.rect(px, py, w * view.scale, h * view.scale);
  }
  g.fill();
  g.stroke();
}

/** The push a drag means: 100 N/m of drag along the normal, clamped to the limit. */
function pushForce(at: Point): number {
  const p = path();
  if (!p || !state.live) return 0;
  const robot = p.at(state.live.s, state.live.x);
  const normalOffset = at[1] - robot[1];
  const limit = state.session?.safety.force_n?.value ?? 40;
  return Math.max(-limit, Math.min(limit, normalOffset * 100));
}

function eventPoint(e: PointerEvent): Point {
  const r = canvas.getBoundingClientRect();
  return view.toWorld([(e.clientX - r.left) * devicePixelRatio, (e.clientY - r.top) * devicePixelRatio]);
}

canvas.addEventListener("pointerdown", (e) => {
  canvas.setPointerCapture(e.pointerId);
  const p = eventPoint(e);
  if (state.running !== null && state.robotKind !== "bridge" && tool === "select") {
    drag = { kind: "push", from: p, at: p };
    return;
  }
  if (tool !== "select") {
    drag = { kind: "draw", from: p, at: p };
    return;
  }
  const o = (state.session?.obstacles ?? []).find((q) => hit(q.shape, p, 0.005));
  selected = o?.id ?? null;
  $<HTMLButtonElement>("delete-obstacle").disabled = selected === null;
  drag = o ? { kind: "move", from: p, at: p, start: [...o.shape.center_m] as Point } : { kind: "pan", from: p, at: p };
  draw();
});

canvas.addEventListener("pointermove", (e) => {
  if (!drag) return;
  const p = eventPoint(e);
  if (drag.kind === "pan") {
    view.ox += (p[0] - drag.from[0]) * view.scale;
    view.oy -= (p[1] - drag.from[1]) * view.scale;
  } else if (drag.kind === "move" && selected !== null && drag.start) {
    const o = state.session?.obstacles.find((q) => q.id === selected);
    if (o) o.shape.center_m = [drag.start[0] + p[0] - drag.from[0], drag.start[1] + p[1] - drag.from[1]];
    drag.at = p;
  } else {
    drag.at = p;
    if (drag.kind === "push") live?.push([pushForce(p)]);
  }
  draw();
});

canvas.addEventListener("pointerup", async () => {
  const d = drag;
  drag = null;
  const s = state.session;
  if (!d || !s) return draw();
  try {
    if (d.kind === "draw" && tool !== "select") {
      const shape = shapeFromDrag(tool, d.from, d.at);
      const pass = $<HTMLSelectElement>("pass").value as Obstacle["pass"];
      await api.addObstacle(s.id, { shape: shape as Obstacle["shape"], pass });
      await loadSession(s.id);
    } else if (d.kind === "move" && selected !== null) {
      const o = s.obstacles.find((q) => q.id === selected);
      if (o) await api.moveObstacle(s.id, o.id, { center_m: o.shape.center_m });
      await loadSession(s.id);
    }
  } catch (e) {
    showError(e);
    await loadSession(s.id);
  }
  draw();
});

canvas.addEventListener("wheel", (e) => {
  e.preventDefault();
  const r = canvas.getBoundingClientRect();
  view.zoomAt([(e.clientX - r.left) * devicePixelRatio, (e.clientY - r.top) * devicePixelRatio], e.deltaY < 0 ? 1.15 : 1 / 1.15);
  draw();
}, { passive: false });

canvas.addEventListener("keydown", async (e) => {
  if ((e.key === "Delete" || e.key === "Backspace") && selected !== null) await deleteSelected();
  const pan = 20 / view.scale;
  const moves: Record<string, Point> = { ArrowLeft: [pan, 0], ArrowRight: [-pan, 0], ArrowUp: [0, -pan], ArrowDown: [0, pan] };
  if (moves[e.key]) {
    view.ox += moves[e.key][0] * view.scale;
    view.oy -= moves[e.key][1] * view.scale;
    draw();
  }
  if (e.key === "+" || e.key === "-") {
    view.zoomAt([canvas.width / 2, canvas.height / 2], e.key === "+" ? 1.2 : 1 / 1.2);
    draw();
  }
});

async function deleteSelected(): Promise<void> {
  const s = state.session;
  if (!s || selected === null) return;
  try {
    await api.deleteObstacle(s.id, selected);
    selected = null;
    $<HTMLButtonElement>("delete-obstacle").disabled = true;
    await loadSession(s.id);
  } catch (e) {
    showError(e);
  }
}

document.querySelectorAll<HTMLButtonElement>("[data-tool]").forEach((b) =>
  b.addEventListener("click", () => {
    tool = b.dataset.tool as typeof tool;
    document.querySelectorAll<HTMLButtonElement>("[data-tool]").forEach((x) => x.setAttribute("aria-pressed", String(x === b)));
  }),
);
$("delete-obstacle").addEventListener("click", deleteSelected);

// Obstacles by numbers: the keyboard's way to draw.
const obstacleDialog = $<HTMLDialogElement>("obstacle-dialog");
const obstacleForm = $<HTMLFormElement>("obstacle-form");
$("add-obstacle").addEventListener("click", () => {
  (obstacleForm.querySelector(".error") as HTMLElement).textContent = "";
  obstacleDialog.showModal();
});
$("obstacle-cancel").addEventListener("click", () => obstacleDialog.close());
obstacleForm.addEventListener("submit", async (e) => {
  e.preventDefault();
  const s = state.session;
  if (!s) return;
  const v = (n: string) => (obstacleForm.elements.namedItem(n) as HTMLInputElement).value;
  const num = (n: string) => Number(v(n));
  const kind = v("kind") as "rectangle" | "circle";
  const shape = kind === "circle"
    ? { kind, center_m: [num("cx"), num("cy")] as [number, number], radius_m: num("r") }
    : { kind, center_m: [num("cx"), num("cy")] as [number, number], size_m: [num("w"), num("h")] as [number, number] };
  try {
    await api.addObstacle(s.id, { shape, pass: v("pass") as Obstacle["pass"] });
    obstacleDialog.close();
    await loadSession(s.id);
  } catch (err) {
    (obstacleForm.querySelector(".error") as HTMLElement).textContent =
      err instanceof ApiError ? `${err.message}${err.field ? ` (${err.field})` : ""}` : String(err);
  }
});
$("fit").addEventListener("click", fit);

// --- sessions, trials ---

function showError(e: unknown): void {
  if (e instanceof ApiError) say(`${e.message}${e.field ? ` (${e.field})` : ""}`, "error");
  else say(String(e), "error");
}

async function loadSessions(select?: number): Promise<void> {
  const sessions = await api.sessions();
  const sel = $<HTMLSelectElement>("session-select");
  sel.innerHTML = "";
  for (const s of sessions) {
    const o = document.createElement("option");
    o.value = String(s.id);
    o.textContent = `${s.name}${s.status === "archived" ? " (archived)" : ""}`;
    sel.append(o);
  }
  const id = select ?? state.session?.id ?? sessions[sessions.length - 1]?.id;
  if (id !== undefined) {
    sel.value = String(id);
    await loadSession(id, true);
  }
}

async function loadSession(id: number, refit = false): Promise<void> {
  const changed = state.session?.id !== id;
  state.session = await api.session(id);
  const robots = await api.robots();
  state.robotKind = robots.find((r) => r.id === state.session!.robot_id)?.kind ?? "sim";
  if (changed) {
    state.profiles.clear();
    state.hidden.clear();
    live?.close();
    let wasDown = false;
    live = new LiveClient(`/api/v1/sessions/${id}/live?rate_hz=1000`, onLive, (up) => {
      say(up ? "connected" : "the server is not answering: reconnecting…", up ? "info" : "error");
      // Back after a restart: what happened meanwhile is in the database.
      if (up && wasDown && state.session) loadSession(state.session.id).catch(showError);
      wasDown = !up;
    });
  }
  await loadTrials();
  if (refit || changed) fit();
  if (changed) loadLatestSweep().catch(showError);
  draw();
}

async function loadTrials(): Promise<void> {
  const s = state.session;
  if (!s) return;
  state.trials = (await api.trials(s.id)).filter((t) => t.epoch === s.epoch || true);
  for (const t of state.trials) {
    if (t.status === "completed" && t.kind === "learning" && t.epoch === s.epoch && !state.profiles.has(t.number)) {
      try {
        state.profiles.set(t.number, await api.profile(s.id, t.number));
      } catch {
        /* a trial without a profile */
      }
    }
  }
  const accepted = await api.accepted(s.id);
  state.accepted = accepted.length ? accepted[accepted.length - 1].path.profiles : null;
  state.running = state.trials.find((t) => t.status === "running")?.number ?? null;
  renderTrials(accepted);
}

function renderTrials(accepted: Awaited<ReturnType<typeof api.accepted>>): void {
  const s = state.session!;
  const current = state.trials.filter((t) => t.epoch === s.epoch && t.kind === "learning" && t.mean_abs_force_error_n !== null);
  lastBars = { bars: current.map((t) => ({ label: String(t.number), value: t.mean_abs_force_error_n! })), threshold: s.accept_threshold_n };
  drawBars($<HTMLCanvasElement>("bars"), lastBars.bars, lastBars.threshold);
  const last = state.trials[state.trials.length - 1];
  $("suggest").hidden = !(last && last.suggest_accept && last.epoch === s.epoch);
  const toggles = $("trial-toggles");
  toggles.innerHTML = "";
  for (const t of state.trials.filter((x) => state.profiles.has(x.number))) {
    const li = document.createElement("li");
    const id = `show-${t.number}`;
    li.innerHTML = `<input type="checkbox" id="${id}" ${state.hidden.has(t.number) ? "" : "checked"}><label for="${id}">trial ${t.number}</label>`;
    li.querySelector("input")!.addEventListener("change", (e) => {
      if ((e.target as HTMLInputElement).checked) state.hidden.delete(t.number);
      else state.hidden.add(t.number);
      draw();
    });
    toggles.append(li);
  }
  const olist = $("obstacle-list");
  olist.innerHTML = "";
  for (const o of s.obstacles) {
    const li = document.createElement("li");
    const c = o.shape.center_m;
    li.textContent = `${o.shape.kind} at (${c[0].toFixed(3)}, ${c[1].toFixed(3)}) m, pass ${o.pass} `;
    const del = document.createElement("button");
    del.type = "button";
    del.textContent = "delete";
    del.setAttribute("aria-label", `delete the ${o.shape.kind} at ${c[0].toFixed(2)}, ${c[1].toFixed(2)}`);
    del.addEventListener("click", async () => {
      selected = o.id;
      await deleteSelected();
    });
    li.append(del);
    olist.append(li);
  }
  const hist = $("history");
  hist.innerHTML = "";
  for (const t of state.trials) {
    const li = document.createElement("li");
    const f = t.mean_abs_force_error_n;
    li.textContent = `#${t.number} ${t.kind} — ${t.status}${t.abort_reason ? `: ${t.abort_reason}` : ""}${f !== null ? ` — mean |ef| ${f.toPrecision(3)} N` : ""}${t.epoch < s.epoch ? " (before a reset)" : ""}`;
    const replay = document.createElement("button");
    replay.type = "button";
    replay.textContent = "replay";
    replay.setAttribute("aria-label", `replay trial ${t.number}`);
    replay.addEventListener("click", () => replayTrial(t.number));
    li.append(" ", replay);
    hist.append(li);
  }
  for (const a of accepted) {
    const li = document.createElement("li");
    li.textContent = `accepted path v${a.version}${a.name ? ` “${a.name}”` : ""} (trial ${a.trial_number ?? "–"}), ${a.created_at}${a.comment ? ` — ${a.comment}` : ""}`;
    li.className = "accepted";
    hist.append(li);
  }
  $<HTMLButtonElement>("start").disabled = state.running !== null || s.status !== "active";
  $<HTMLButtonElement>("demo").disabled = state.running !== null || s.status !== "active";
}

async function replayTrial(n: number): Promise<void> {
  const s = state.session;
  if (!s) return;
  const d = await api.samples(s.id, n);
  forceNow.clear();
  desiredNow.clear();
  for (let i = 0; i < d.count; i++) {
    forceNow.push(d.t_s[i], d.f_n[i]);
    desiredNow.push(d.t_s[i], desired(d.s_m[i]));
  }
  forceS = { s: d.s_m, f: d.f_n, fd: d.s_m.map(desired), prevS: forceS.prevS, prevF: forceS.prevF };
  chartsDirty = true;
  const p = path();
  if (p) {
    const step = Math.max(1, Math.floor(d.count / 4000));
    state.replay = [];
    for (let i = 0; i < d.count; i += step) state.replay.push(p.at(d.s_m[i], d.x_m[i]));
  }
  draw();
  say(`replaying trial ${n}: its force on the charts, its path in black on the workspace`);
}

function onLive(m: LiveMessage): void {
  switch (m.type) {
    case "trial_started":
      state.running = m.trial;
      state.trip = null;
      state.replay = null;
      $("alert").hidden = true;
      forceS = { s: [], f: [], fd: [], prevS: forceS.s, prevF: forceS.f };
      forceNow.clear();
      desiredNow.clear();
      say(`trial ${m.trial} running`);
      break;
    case "samples":
      for (const smp of m.samples) {
        const f = smp.force_n[0];
        const fd = desired(smp.s_m);
        forceNow.push(smp.t_s, f);
        desiredNow.push(smp.t_s, fd);
        forceS.s.push(smp.s_m);
        forceS.f.push(f);
        forceS.fd.push(fd);
        state.live = { s: smp.s_m, x: smp.position_m[0], f };
      }
      chartsDirty = true;
      // For the browser tests: how much the live view has received.
      document.body.dataset.liveSamples = String(Number(document.body.dataset.liveSamples ?? 0) + m.samples.length);
      break;
    case "trial_ended": {
      state.running = null;
      const t = m.trial;
      if (t.status !== "completed") {
        say(`trial ${t.number} ${t.status}: ${t.abort_reason ?? ""}`, "error");
        const lost = t.abort_reason?.startsWith("link lost") ? "The robot link was lost. " : "";
        alarm(`${lost}Trial ${t.number} was ${t.status}: ${t.abort_reason ?? "no reason given"}. The robot holds.`);
        const p = path();
        if (p && state.live && t.abort_reason?.includes("limit")) state.trip = p.at(state.live.s, state.live.x);
      } else {
        say(`trial ${t.number} done: mean |ef| ${t.mean_abs_force_error_n?.toPrecision(3)} N`);
      }
      state.live = null;
      if (state.session) loadSession(state.session.id);
      break;
    }
    case "lagged":
      break;
    case "error":
      say(m.message, "error");
      break;
  }
}

async function start(kind: "learning" | "demonstration"): Promise<void> {
  const s = state.session;
  if (!s) return;
  try {
    const body = kind === "demonstration" ? { kind, use_as_initial_path: confirm("Use the demonstrated path as the initial path?") } : {};
    const t = await api.startTrial(s.id, body);
    state.running = t.number;
    renderTrials(await api.accepted(s.id));
  } catch (e) {
    showError(e);
  }
}

async function stop(): Promise<void> {
  const s = state.session;
  if (!s || state.running === null) return;
  try {
    await api.stopTrial(s.id, state.running);
    say("stopping: the robot holds");
  } catch (e) {
    showError(e);
  }
}

$("start").addEventListener("click", () => start("learning"));
$("demo").addEventListener("click", () => start("demonstration"));
$("stop").addEventListener("click", stop);
document.addEventListener("keydown", (e) => {
  if (e.key === "Escape") stop();
});
const acceptDialog = $<HTMLDialogElement>("accept-dialog");
const acceptForm = $<HTMLFormElement>("accept-form");
$("accept").addEventListener("click", () => {
  if (!state.session) return;
  (acceptForm.querySelector(".error") as HTMLElement).textContent = "";
  acceptDialog.showModal();
});
$("accept-cancel").addEventListener("click", () => acceptDialog.close());
acceptForm.addEventListener("submit", async (e) => {
  e.preventDefault();
  const s = state.session;
  if (!s) return;
  const field = (n: string) => (acceptForm.elements.namedItem(n) as HTMLInputElement).value.trim();
  try {
    const a = await api.accept(s.id, { name: field("name") || undefined, comment: field("comment") || undefined });
    acceptDialog.close();
    say(`accepted as version ${a.version}${a.name ? ` (${a.name})` : ""}`);
    await loadSession(s.id);
  } catch (err) {
    (acceptForm.querySelector(".error") as HTMLElement).textContent = err instanceof ApiError ? err.message : String(err);
  }
});
$("reset").addEventListener("click", async () => {
  const s = state.session;
  if (!s || !confirm("Reset to the initial path? Earlier trials stay as history.")) return;
  try {
    await api.reset(s.id);
    state.profiles.clear();
    await loadSession(s.id);
    say("reset: learning starts again from the initial path");
  } catch (e) {
    showError(e);
  }
});
$("export-form").addEventListener("submit", async (e) => {
  e.preventDefault();
  const s = state.session;
  if (!s) return;
  const f = e.target as HTMLFormElement;
  const v = (n: string) => (f.elements.namedItem(n) as HTMLInputElement).value;
  const accepted = await api.accepted(s.id);
  const last = accepted[accepted.length - 1];
  if (!last) return say("accept a path first: the export takes the latest accepted path", "error");
  const q = new URLSearchParams({ format: v("format"), max_velocity_m_s: v("v"), max_acceleration_m_s2: v("a"), sample_period_s: v("dt") });
  if (v("j").trim() !== "") q.set("max_jerk_m_s3", v("j"));
  if (v("format") === "ros2-joint-trajectory" && v("arm") !== "") q.set("urdf_name", v("arm"));
  for (const k of ["x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad"]) if (v(k).trim() !== "") q.set(k, v(k));
  const res = await fetch(`/api/v1/accepted-paths/${last.id}/export?${q}`);
  if (!res.ok) {
    const { toApiError } = await import("./api");
    return showError(await toApiError(res));
  }
  const ext: Record<string, string> = { json: "json", csv: "csv", "ros2-path": "yaml", urscript: "script", "ros2-joint-trajectory": "yaml" };
  const blob = await res.blob();
  const link = document.createElement("a");
  link.href = URL.createObjectURL(blob);
  link.download = `silc-session${s.id}-v${last.version}.${ext[v("format")]}`;
  link.click();
  URL.revokeObjectURL(link.href);
  say(`exported accepted path v${last.version} as ${v("format")}`);
});
$<HTMLSelectElement>("session-select").addEventListener("change", (e) => loadSession(Number((e.target as HTMLSelectElement).value), true));

// --- the new-session form ---

const dialog = $<HTMLDialogElement>("session-dialog");
const form = $<HTMLFormElement>("session-form");
const PRESETS = ["teach-one-obstacle", "teach-two-obstacles", "surface-fd0", "surface-fd1", "surface-fd-ramp", "speed-up", "speed-down", "impedance-ke5"];

$("new-session").addEventListener("click", async () => {
  const robots = await api.robots();
  const rsel = form.elements.namedItem("robot_id") as HTMLSelectElement;
  rsel.innerHTML = robots.map((r) => `<option value="${r.id}">${r.name} (${r.kind})</option>`).join("");
  const psel = form.elements.namedItem("preset") as HTMLSelectElement;
  psel.innerHTML = PRESETS.map((p) => `<option>${p}</option>`).join("");
  clearFieldErrors();
  dialog.showModal();
});
$("session-cancel").addEventListener("click", () => dialog.close());

function clearFieldErrors(): void {
  form.querySelectorAll(".field-error").forEach((e) => e.remove());
  form.querySelectorAll("[aria-invalid]").forEach((e) => e.removeAttribute("aria-invalid"));
  (form.querySelector(".error") as HTMLElement).textContent = "";
}

/** The form input a server field names (`scenario.learning_rate_m_n` → λ). */
export function inputFor(field: string): string | null {
  const map: Record<string, string> = {
    name: "name", robot_id: "robot_id", preset: "preset",
    "scenario.learning_rate_m_n": "learning_rate_m_n", "scenario.impedance.mass_kg": "mass_kg",
    "scenario.impedance.damping_n_s_m": "damping_n_s_m", "scenario.impedance.stiffness_n_m": "stiffness_n_m",
    "safety.force_n.value": "force_limit_n", accept_threshold_n: "accept_threshold_n",
  };
  if (map[field]) return map[field];
  if (field.startsWith("scenario.path")) return "x0";
  if (field.startsWith("scenario.desired_force_n")) return "desired_force_n";
  return null;
}

form.addEventListener("submit", async (e) => {
  e.preventDefault();
  clearFieldErrors();
  const v = (n: string) => (form.elements.namedItem(n) as HTMLInputElement).value;
  const num = (n: string) => (v(n) === "" ? NaN : Number(v(n)));
  const preset = v("preset");
  const overrides: Record<string, unknown> = {
    learning_rate_m_n: num("learning_rate_m_n"),
    impedance: { mass_kg: num("mass_kg"), damping_n_s_m: num("damping_n_s_m"), stiffness_n_m: num("stiffness_n_m") },
    desired_force_n: [{ kind: "constant", value: num("desired_force_n") }],
  };
  if (preset.startsWith("teach")) overrides.path = { points: [[num("x0"), num("y0")], [num("x1"), num("y1")]] };
  const body = {
    name: v("name"), robot_id: Number(v("robot_id")), preset, overrides,
    accept_threshold_n: num("accept_threshold_n"),
    safety: {
      force_n: { value: num("force_limit_n"), action: "abort" },
      reference_step_m: { value: 1.0, action: "clamp" },
      speed_m_s: { value: 1000, action: "abort" },
      deviation_m: { value: 10, action: "abort" },
      workspace_action: "abort",
    },
  };
  try {
    const s = await api.createSession(body);
    dialog.close();
    await loadSessions(s.id);
  } catch (err) {
    if (err instanceof ApiError) {
      const name = err.field ? inputFor(err.field) : null;
      const input = name ? (form.elements.namedItem(name) as HTMLElement | null) : null;
      if (input) {
        input.setAttribute("aria-invalid", "true");
        const msg = document.createElement("span");
        msg.className = "field-error";
        msg.textContent = err.message;
        input.after(msg);
        input.focus();
      } else {
        (form.querySelector(".error") as HTMLElement).textContent = `${err.message}${err.field ? ` (${err.field})` : ""}`;
      }
    } else {
      (form.querySelector(".error") as HTMLElement).textContent = String(err);
    }
  }
});

// --- the frame loop ---

/** With `?bench`: how long each frame's drawing took (ms). */
const frameWork: number[] = [];

function frame(now: number): void {
  const t0 = performance.now();
  redrawCharts(now);
  if (state.live) draw();
  frameWork.push(performance.now() - t0);
  if (frameWork.length > 10_000) frameWork.splice(0, 5_000);
  requestAnimationFrame(frame);
}

/**
 * The frame-time benchmark (`?bench`): 20 trial paths of 5 000 points on the
 * workspace and a synthetic live stream at 1 kHz in 10 ms messages for
 * `seconds`; resolves to the frame times (ms). Used by `e2e/frame-bench.mjs`.
 */
async function frameBench(seconds: number): Promise<{ intervals: number[]; work: number[] }> {
  const points = 5000;
  const length = 0.4;
  state.session = {
    id: 0, name: "bench", robot_id: 0, status: "active", epoch: 0,
    scenario: { path: { points: [[0.5, 0], [0.9, 0]] } }, safety: {}, accept_threshold_n: 0.05,
    obstacles: [{ id: 1, shape: { kind: "rectangle", center_m: [0.7, 0], size_m: [0.08, 0.12] }, pass: "above" }],
    trials: 20, trial_running: true,
  };
  state.trials = [];
  for (let n = 1; n <= 20; n++) {
    const values = Array.from({ length: points }, (_, i) => 0.08 * (1 - 0.7 ** n) * Math.sin((Math.PI * i) / (points - 1)) ** 2);
    state.trials.push({ number: n, kind: "learning", status: "completed", abort_reason: null, epoch: 0, samples: 0, speed_m_s: 0.1,
      mean_abs_force_error_n: 0.1 * 0.7 ** n, rms_force_error_n: null, max_abs_force_error_n: null, suggest_accept: false });
    state.profiles.set(n, { trial: n, path: state.session.scenario.path, profiles: [{ grid: { length, cell: length / (points - 1) }, values }] });
  }
  fit();
  onLive({ type: "trial_started", trial: 21 });
  let t = 0;
  const feed = setInterval(() => {
    const samples = [];
    for (let k = 0; k < 10; k++, t += 0.001) {
      samples.push({ t_s: t, s_m: (t * 0.1) % length, speed_m_s: 0.1, position_m: [0.05 * Math.sin(t), 0], force_n: [Math.sin(7 * t), 0], reference_m: [0, 0] });
    }
    onLive({ type: "samples", trial: 21, sent_unix_ms: Date.now(), samples });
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
  return { intervals: frames.slice(5), work: frameWork.slice(5) };
}
(window as unknown as { silcFrameBench: typeof frameBench }).silcFrameBench = frameBench;

window.addEventListener("resize", resize);
resize();
requestAnimationFrame(frame);
// --- the tuning lab ---

const heatmap = $<HTMLCanvasElement>("heatmap");

function showSweep(sw: SweepOut | null): void {
  sweepShown = sw;
  const summary = $("sweep-summary");
  const apply = $<HTMLButtonElement>("apply-lambda");
  apply.hidden = true;
  const estimate = $<HTMLCanvasElement>("estimate");
  const env = sw?.result?.environment;
  drawEstimate(estimate, env?.s_m && env.stiffness_n_m && env.confident ? { s_m: env.s_m, stiffness_n_m: env.stiffness_n_m, confident: env.confident } : null);
  estimate.hidden = !env?.s_m;
  if (!sw || !sw.result) {
    heatLayout = null;
    heatmap.getContext("2d")?.clearRect(0, 0, heatmap.width, heatmap.height);
    summary.textContent = sw?.error ? `sweep ${sw.id} ${sw.status}: ${sw.error}` : "No sweep yet: run one to see where learning converges.";
    return;
  }
  const { report, environment } = sw.result;
  const lambda = (state.session?.scenario.learning_rate_m_n as number | undefined) ?? null;
  heatLayout = drawHeatmap(heatmap, report, lambda);
  const n = report.nominal;
  const own = n.outcome.trials_to_converge === null ? `${n.outcome.status}, not within ${report.trials} trials` : `converges in ${n.outcome.trials_to_converge} trial(s)`;
  const envText = environment.source === "estimate" && environment.summary
    ? `environment estimated from trials ${environment.trials?.join(", ")}: ke ≈ ${environment.summary.stiffness_median_n_m.toPrecision(3)} N/m, ${Math.round(100 * environment.summary.confident_fraction)} % of the path confident`
    : `environment: ${environment.reason ?? "the session's configured one"}`;
  const c = report.counts;
  summary.textContent =
    `Sweep ${sw.id}: ${c.converged + c.slow + c.oscillating + c.unstable} variants × ${report.trials} trials on ${sw.backend} (${sw.device}) in ${sw.seconds?.toFixed(1)} s — ` +
    `${c.converged} converged, ${c.slow} slow, ${c.oscillating} oscillating, ${c.unstable} unstable. ` +
    `Session λ = ${n.variant.learning_rate_m_n} m/N: ${own}. ` +
    (report.recommended ? `Recommended λ = ${report.recommended.learning_rate_m_n.toPrecision(3)} m/N: ${report.recommended.reason}. ` : "No recommendation. ") +
    envText + ".";
  if (report.recommended && lambda !== report.recommended.learning_rate_m_n) {
    apply.hidden = false;
    apply.textContent = `Apply λ = ${report.recommended.learning_rate_m_n.toPrecision(3)} m/N`;
  }
}

async function loadLatestSweep(): Promise<void> {
  const s = state.session;
  if (!s) return;
  const all = await api.sweeps(s.id);
  const running = all.find((x) => x.status === "running");
  if (running) return followSweep(s.id, running.id);
  const done = [...all].reverse().find((x) => x.status === "completed") ?? null;
  showSweep(done);
}

async function followSweep(sessionId: number, id: number): Promise<void> {
  const bar = $<HTMLProgressElement>("sweep-progress");
  bar.hidden = false;
  try {
    for (;;) {
      const sw = await api.sweep(sessionId, id);
      bar.value = sw.progress;
      if (sw.status !== "running") {
        if (state.session?.id === sessionId) showSweep(sw);
        say(sw.status === "completed" ? `sweep ${id} done` : `sweep ${id} ${sw.status}: ${sw.error ?? ""}`, sw.status === "completed" ? "info" : "error");
        return;
      }
      $("sweep-summary").textContent = `Sweep ${id} running: ${Math.round(100 * sw.progress)} %`;
      await new Promise((r) => setTimeout(r, 400));
    }
  } finally {
    bar.hidden = true;
  }
}

$("sweep-form").addEventListener("submit", async (e) => {
  e.preventDefault();
  const s = state.session;
  if (!s) return;
  const f = e.target as HTMLFormElement;
  const v = (n: string) => (f.elements.namedItem(n) as HTMLInputElement).value.trim();
  const body: Record<string, unknown> = { variants: Number(v("variants")), backend: v("backend") };
  if (v("trials") !== "") body.trials = Number(v("trials"));
  try {
    const sw = await api.startSweep(s.id, body);
    say(`sweep ${sw.id} started`);
    await followSweep(s.id, sw.id);
  } catch (err) {
    showError(err);
  }
});

$("apply-lambda").addEventListener("click", async () => {
  const s = state.session;
  const rec = sweepShown?.result?.report.recommended;
  if (!s || !rec) return;
  try {
    await api.patchSession(s.id, { overrides: { learning_rate_m_n: rec.learning_rate_m_n } });
    await loadSession(s.id);
    showSweep(sweepShown);
    say(`λ set to ${rec.learning_rate_m_n.toPrecision(3)} m/N for the next trials`);
  } catch (err) {
    showError(err);
  }
});

heatmap.addEventListener("pointermove", (e) => {
  const r = sweepShown?.result?.report;
  if (!r || !heatLayout) return;
  const b = heatmap.getBoundingClientRect();
  const at = cellAt(r, heatLayout, (e.clientX - b.left) * devicePixelRatio, (e.clientY - b.top) * devicePixelRatio);
  heatmap.title = at ? describeCell(r, at.col, at.row) : "";
});

/** The arms the server has URDFs for, offered for the joint trajectory. */
async function loadArms(): Promise<void> {
  const sel = $<HTMLFormElement>("export-form").elements.namedItem("arm") as HTMLSelectElement;
  for (const u of await api.urdfs()) {
    if (u.error) continue;
    const o = document.createElement("option");
    o.value = u.name;
    o.textContent = `${u.name} (${u.joints.length} joints)`;
    sel.append(o);
  }
}

if (!new URLSearchParams(location.search).has("bench")) {
  loadSessions().catch(showError);
  loadArms().catch(showError);
}
