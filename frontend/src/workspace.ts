// The workspace: the path's plane on a canvas — the nominal path, the
// obstacles, a surface preset's surface, every trial's path from first to
// latest with a legend, the accepted path above them, the robot live with
// its trail, where a limit tripped, the point a chart's cursor is on, the
// points an export could not reach — with wheel zoom, drag to pan, arrow keys
// and +/−; obstacles drawn, selected, dragged and deleted with the mouse (by
// numbers and from a list: obstacles.ts); the simulated robot pushed by
// dragging during a trial.

import { api, type Obstacle } from "./api";
import { View, clampPx, evaluate, hit, niceStep, profilePoints, pushForce, ramp, shapeFromDrag, type Point, type ShapeLike, type SpatialFunction } from "./geometry";
import { allows, pageRole } from "./roles";
import { $, path, showError, state } from "./state";

/** Reloads a session from the server (sessions.ts's, handed in by main). */
export type Reload = (id: number) => Promise<void>;

const view = new View();
let canvas: HTMLCanvasElement;
let reload: Reload = async () => {};
let tool: "select" | "rectangle" | "circle" = "select";
/** The obstacle selected (id). */
let selected: number | null = null;
let drag: { kind: "draw" | "move" | "push" | "pan"; from: Point; at: Point; start?: Point } | null = null;

/** The parts that change only with the session or the view, drawn once. */
const layer = document.createElement("canvas");
let layerKey = "";

// --- drawing ---

/**
 * The canvas's backing store at the size it is shown, redrawn: one canvas
 * pixel per device pixel, so that the picture keeps its aspect ratio and a
 * pointer lands where it is drawn. Called on every change of the canvas's
 * box (a resize observer: rows added beside it change its height too).
 */
export function resizeWorkspace(): void {
  const r = canvas.getBoundingClientRect();
  const w = Math.max(1, Math.round(r.width * devicePixelRatio));
  const h = Math.max(1, Math.round(r.height * devicePixelRatio));
  if (w === canvas.width && h === canvas.height) return;
  canvas.width = w;
  canvas.height = h;
  // A new size shows the whole path again (a tablet turned, a window resized).
  if (path()) fit();
  else draw();
}

/** A pointer's place on the canvas, in its pixels, through the size the element is shown at. */
export function canvasPoint(clientX: number, clientY: number): Point {
  const r = canvas.getBoundingClientRect();
  return [((clientX - r.left) * canvas.width) / Math.max(r.width, 1), ((clientY - r.top) * canvas.height) / Math.max(r.height, 1)];
}

/** Every point drawn on the workspace: the path, its obstacles, every trial's path shown, the accepted path, a surface's rest line, the replayed trial and the trail. */
function drawnPoints(): Point[] {
  const p = path();
  if (!p) return [];
  const pts: Point[] = [...p.points];
  for (const o of state.session?.obstacles ?? []) {
    const r = o.shape.radius_m ?? Math.max(...(o.shape.size_m ?? [0, 0])) / 2;
    pts.push([o.shape.center_m[0] - r, o.shape.center_m[1] - r], [o.shape.center_m[0] + r, o.shape.center_m[1] + r]);
  }
  for (const [n, pr] of state.profiles) {
    if (!state.hidden.has(n)) pts.push(...profilePoints(p, pr.profiles[0].grid.cell, pr.profiles[0].values));
  }
  if (state.accepted) pts.push(...profilePoints(p, state.accepted[0].grid.cell, state.accepted[0].values));
  const rest = surfaceRest();
  if (rest) for (let i = 0; i <= 60; i++) pts.push(p.at((p.length * i) / 60, evaluate(rest, (p.length * i) / 60)));
  pts.push(...(state.replay ?? []), ...state.trail);
  return pts.filter((q) => Number.isFinite(q[0]) && Number.isFinite(q[1]));
}

/** Shows everything drawn (the path, obstacles, trial paths, the surface), with a margin. */
export function fit(): void {
  const pts = drawnPoints();
  if (pts.length === 0) return;
  const xs = pts.map((q) => q[0]);
  const ys = pts.map((q) => q[1]);
  // A straight path still gets room to either side for what it will learn.
  const [y0, y1] = [Math.min(...ys), Math.max(...ys)];
  const pad = Math.max(0.1 - (y1 - y0) / 2, 0);
  view.fit([Math.min(...xs), y0 - pad], [Math.max(...xs), y1 + pad], canvas.width, canvas.height);
  // For the browser tests: how many drawn points the view leaves out (none).
  canvas.dataset.outside = String(pts.filter((q) => {
    const [px, py] = view.toPx(q);
    return px < 0 || py < 0 || px > canvas.width || py > canvas.height;
  }).length);
  draw();
}

/** A simulated surface's rest position x0(s) along the first normal, if the session has one. */
function surfaceRest(): SpatialFunction | null {
  const s = state.session;
  const env = s?.world?.environment;
  return env?.kind === "surface" && env.rest_position_m[0] ? env.rest_position_m[0] : null;
}

function staticKey(): string {
  return [view.scale, view.ox, view.oy, canvas.width, canvas.height, state.profiles.size, [...state.hidden].join(","),
    JSON.stringify(state.session?.obstacles ?? []), selected, state.accepted ? 1 : 0, state.session?.id, state.session?.updated_at, state.trials.length].join("|");
}

function drawStatic(): void {
  canvas.dataset.surface = "";
  layer.width = canvas.width;
  layer.height = canvas.height;
  const g = layer.getContext("2d");
  if (!g) return;
  g.clearRect(0, 0, layer.width, layer.height);
  const p = path();
  if (!p) return;
  drawGrid(g);
  drawSurface(g);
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
  // The accepted path above them all: a white casing, then green.
  if (state.accepted) {
    const pr = state.accepted[0];
    const pts = profilePoints(p, pr.grid.cell, pr.values);
    line(g, pts, "rgba(255,255,255,0.9)", 5);
    line(g, pts, "#1e8449", 2.5, [8, 4]);
  }
  renderLegend(shown.length);
}

/**
 * A surface preset's surface: `f = ke(s)·(x − x0(s))`, so the material lies
 * beyond its rest position x0(s) along the normal; shaded there, with its
 * stiffness. Nothing for a session without a simulated world (a bridge
 * robot's: the real surface is where it is).
 */
function drawSurface(g: CanvasRenderingContext2D): void {
  const s = state.session;
  const env = s?.world?.environment;
  const p = path();
  if (!p || env?.kind !== "surface" || !env.rest_position_m[0]) return;
  const rest = env.rest_position_m[0];
  const n = 240;
  const edge: Point[] = [];
  for (let i = 0; i <= n; i++) {
    const at = (p.length * i) / n;
    edge.push(p.at(at, evaluate(rest, at)));
  }
  // The material: from the rest line a band of 40 px beyond it.
  const depth = 40 * devicePixelRatio / view.scale;
  const far: Point[] = [];
  for (let i = n; i >= 0; i--) {
    const at = (p.length * i) / n;
    far.push(p.at(at, evaluate(rest, at) + depth));
  }
  g.fillStyle = "rgba(120,100,80,0.18)";
  g.beginPath();
  [...edge, ...far].forEach((q, i) => {
    const [px, py] = clip(view.toPx(q));
    if (i === 0) g.moveTo(px, py);
    else g.lineTo(px, py);
  });
  g.closePath();
  g.fill();
  line(g, edge, "#8d6e63", 2);
  canvas.dataset.surface = "drawn";
  const ke = env.stiffness_n_m ? evaluate(env.stiffness_n_m, 0) : null;
  const [lx, ly] = clip(view.toPx(edge[Math.floor(n / 2)]));
  g.fillStyle = "#6d4c41";
  g.font = `${12 * devicePixelRatio}px sans-serif`;
  g.fillText(`surface${ke !== null ? `, ke ${ke} N/m` : ""}`, lx + 6, ly - 6);
}

/** The legend under the canvas: what each colour and line means. */
function renderLegend(trials: number): void {
  const el = document.getElementById("ws-legend");
  if (!el) return;
  const sw = (css: string, text: string) => `<span class="lg"><span class="lgs" style="${css}"></span>${text}</span>`;
  const parts = [sw("border-top:2px dashed #555", "nominal path")];
  if (trials > 0) {
    const stops = Array.from({ length: Math.min(trials, 6) }, (_, i) => ramp(i, Math.min(trials, 6))).join(",");
    const nums = state.trials.filter((t) => state.profiles.has(t.number)).map((t) => t.number);
    parts.push(sw(`height:6px;background:linear-gradient(90deg,${stops})`, nums.length > 1 ? `trials ${nums[0]} → ${nums[nums.length - 1]}, first pale, latest bold` : `trial ${nums[0]}`));
  }
  if (state.accepted) parts.push(sw("border-top:3px dashed #1e8449", "accepted path"));
  parts.push(sw("border-top:2px solid #000", "replayed trial"), sw("border-top:3px solid #e67e22", "robot and its trail"));
  if (state.session?.world?.environment.kind === "surface") parts.push(sw("height:8px;background:rgba(120,100,80,0.35)", "surface"));
  el.innerHTML = parts.join(" ");
}

/** A canvas point kept near the canvas (spikes drawn off its edge). */
function clip(p: Point): Point {
  return clampPx(p, canvas.width, canvas.height);
}

/** Draws the workspace: the static layer when it changed, then what moves. */
export function draw(): void {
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
  // The live trial's trail, then the robot.
  if (state.trail.length > 1) line(g, state.trail, "#e67e22", 2.5);
  if (state.live) {
    const [px, py] = view.toPx(p.at(state.live.s, state.live.x));
    g.fillStyle = "#e67e22";
    g.beginPath();
    g.arc(px, py, 7 * devicePixelRatio, 0, Math.PI * 2);
    g.fill();
  } else if (state.held) {
    // Stopped short: the robot holds where it was, drawn there, said so.
    const [px, py] = view.toPx(p.at(state.held.s, state.held.x));
    g.strokeStyle = "#7d3c98";
    g.fillStyle = "rgba(125,60,152,0.25)";
    g.lineWidth = 3 * devicePixelRatio;
    g.beginPath();
    g.arc(px, py, 8 * devicePixelRatio, 0, Math.PI * 2);
    g.fill();
    g.stroke();
    g.fillStyle = "#7d3c98";
    g.font = `${12 * devicePixelRatio}px sans-serif`;
    g.fillText("holding here", px + 12 * devicePixelRatio, py - 8 * devicePixelRatio);
  }
  canvas.dataset.held = state.held && !state.live ? "1" : "";
  if (state.trip) {
    const [px, py] = view.toPx(state.trip);
    g.strokeStyle = "#c0392b";
    g.lineWidth = 3;
    g.beginPath();
    g.moveTo(px - 8, py - 8); g.lineTo(px + 8, py + 8);
    g.moveTo(px + 8, py - 8); g.lineTo(px - 8, py + 8);
    g.stroke();
  }
  if (state.mark) {
    const [px, py] = view.toPx(p.at(state.mark.s, state.mark.x));
    const [bx, by] = view.toPx(p.at(state.mark.s, 0));
    g.strokeStyle = "#8e44ad";
    g.lineWidth = 1.5 * devicePixelRatio;
    g.setLineDash([3, 3]);
    g.beginPath(); g.moveTo(bx, by); g.lineTo(px, py); g.stroke();
    g.setLineDash([]);
    g.beginPath();
    g.arc(px, py, 6 * devicePixelRatio, 0, Math.PI * 2);
    g.stroke();
    g.fillStyle = "#8e44ad";
    g.font = `${12 * devicePixelRatio}px sans-serif`;
    g.fillText(`s ${state.mark.s.toFixed(3)} m`, px + 8 * devicePixelRatio, py - 8 * devicePixelRatio);
  }
  canvas.dataset.mark = state.mark ? state.mark.s.toFixed(4) : "";
  canvas.dataset.unreachable = state.unreachable ? String(state.unreachable.firstS) : "";
  canvas.dataset.unreachableCount = state.unreachable?.points ? String(state.unreachable.points.length) : "";
  if (state.unreachable) drawUnreachable(g);
  // What the mouse is doing.
  if (drag?.kind === "draw" && tool !== "select") drawShape(g, shapeFromDrag(tool, drag.from, drag.at), "rgba(0,0,0,0.1)", true);
  if (drag?.kind === "push" && state.live) drawPush(g, p);
}

/** The hand's pull now: an arrow from the robot the way it pulls, as long as the force, with its value, and the drag that makes it. */
function drawPush(g: CanvasRenderingContext2D, p: NonNullable<ReturnType<typeof path>>): void {
  if (!drag || !state.live) return;
  const f = push(drag.at);
  const robot = p.at(state.live.s, state.live.x);
  const robotPx = view.toPx(robot);
  // The drag itself, faint: from where the button went down to the cursor.
  const [a, b] = [view.toPx(drag.from), view.toPx(drag.at)];
  g.strokeStyle = "rgba(211,84,0,0.35)";
  g.lineWidth = 1.5;
  g.setLineDash([4, 4]);
  g.beginPath();
  g.moveTo(a[0], a[1]);
  g.lineTo(b[0], b[1]);
  g.stroke();
  g.setLineDash([]);
  if (Math.abs(f) < 0.05) return;
  // The pull moves the robot towards positive offsets when f < 0.
  const ahead = view.toPx(p.at(state.live.s, state.live.x + (f < 0 ? 1e-3 : -1e-3)));
  const dx = ahead[0] - robotPx[0];
  const dy = ahead[1] - robotPx[1];
  const norm = Math.hypot(dx, dy) || 1;
  const len = Math.min(160, 6 * Math.abs(f)) * devicePixelRatio + 12 * devicePixelRatio;
  const tip: Point = [robotPx[0] + (dx / norm) * len, robotPx[1] + (dy / norm) * len];
  g.strokeStyle = "#d35400";
  g.fillStyle = "#d35400";
  g.lineWidth = 3 * devicePixelRatio;
  g.beginPath();
  g.moveTo(robotPx[0], robotPx[1]);
  g.lineTo(tip[0], tip[1]);
  g.stroke();
  const head = 9 * devicePixelRatio;
  const [ux, uy] = [dx / norm, dy / norm];
  g.beginPath();
  g.moveTo(tip[0] + ux * head, tip[1] + uy * head);
  g.lineTo(tip[0] - uy * head * 0.6, tip[1] + ux * head * 0.6);
  g.lineTo(tip[0] + uy * head * 0.6, tip[1] - ux * head * 0.6);
  g.closePath();
  g.fill();
  g.font = `${13 * devicePixelRatio}px sans-serif`;
  g.fillText(`pulling ${Math.abs(f).toFixed(1)} N this way`, tip[0] + 10 * devicePixelRatio, tip[1]);
  canvas.dataset.push = f.toFixed(2);
}

/** The points an export could not reach: every one dotted on the accepted path, the first ringed, with how many there are. */
function drawUnreachable(g: CanvasRenderingContext2D): void {
  const p = path();
  const u = state.unreachable;
  if (!p || !u) return;
  const pr = state.accepted?.[0];
  const offset = (s: number) => (pr ? pr.values[Math.min(pr.values.length - 1, Math.max(0, Math.round(s / pr.grid.cell)))] : 0);
  g.fillStyle = "rgba(192, 57, 43, 0.55)";
  const dot = 2.5 * devicePixelRatio;
  for (const s of u.points ?? []) {
    const [x, y] = view.toPx(p.at(s, offset(s)));
    g.fillRect(x - dot, y - dot, 2 * dot, 2 * dot);
  }
  const [px, py] = view.toPx(p.at(u.firstS, offset(u.firstS)));
  const r = 10 * devicePixelRatio;
  g.strokeStyle = "#c0392b";
  g.lineWidth = 3 * devicePixelRatio;
  g.beginPath();
  g.arc(px, py, r, 0, Math.PI * 2);
  g.moveTo(px - r, py - r); g.lineTo(px + r, py + r);
  g.stroke();
  g.fillStyle = "#c0392b";
  g.font = `bold ${12 * devicePixelRatio}px sans-serif`;
  // The words beside the ring, kept inside the canvas (left of it near the right edge).
  const label = `unreachable: ${u.count} point(s), the first at s = ${u.firstS.toFixed(3)} m`;
  const w = g.measureText(label).width;
  const lx = px + r + 4 + w <= canvas.width - 4 ? px + r + 4 : Math.max(4, px - r - 4 - w);
  const ly = Math.min(Math.max(py + r + 14 * devicePixelRatio, 14 * devicePixelRatio), canvas.height - 4);
  g.fillText(label, lx, ly);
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

function line(g: CanvasRenderingContext2D, pts: Point[], color: string, width: number, dash: number[] = []): void {
  g.strokeStyle = color;
  g.lineWidth = width * devicePixelRatio;
  g.setLineDash(dash);
  g.beginPath();
  pts.forEach((q, i) => {
    const [px, py] = clip(view.toPx(q));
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

// --- the lists under the canvas ---

/** The checkboxes that show or hide each trial's path. */
export function renderTrialToggles(): void {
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
}

// --- the mouse and the keyboard ---

/** The push a drag from where the button went down to `at` means: its length along the path's normal at the robot. */
function push(at: Point): number {
  const p = path();
  if (!p || !state.live || !drag) return 0;
  const o = p.at(state.live.s, 0);
  const n1 = p.at(state.live.s, 1);
  const along = (at[0] - drag.from[0]) * (n1[0] - o[0]) + (at[1] - drag.from[1]) * (n1[1] - o[1]);
  return pushForce(along, state.session?.limits_in_force.force_n?.value ?? 40);
}

/** While the button is held, the push is sent again before the server's 250 ms hold runs out: held still, it goes on. */
let pushTimer: number | undefined;

function holdPush(): void {
  if (drag?.kind !== "push") return endPush();
  if (state.running === null) {
    // The trial ended under the hand: the push just ends.
    drag = null;
    return endPush();
  }
  state.link?.push([push(drag.at)]);
}

function endPush(): void {
  if (pushTimer !== undefined) clearInterval(pushTimer);
  pushTimer = undefined;
  delete canvas.dataset.push;
  state.redraw = true;
}

function eventPoint(e: PointerEvent): Point {
  return view.toWorld(canvasPoint(e.clientX, e.clientY));
}

/** Deletes obstacle `id` (the list's delete buttons). */
export async function deleteObstacle(id: number): Promise<void> {
  selected = id;
  await deleteSelected();
}

async function deleteSelected(): Promise<void> {
  const s = state.session;
  if (!s || selected === null) return;
  try {
    await api.deleteObstacle(s.id, selected);
    selected = null;
    $<HTMLButtonElement>("delete-obstacle").disabled = true;
    await reload(s.id);
  } catch (e) {
    showError(e);
  }
}

/** Wires the canvas and the toolbar. */
export function initWorkspace(reloadSession: Reload): void {
  reload = reloadSession;
  canvas = $<HTMLCanvasElement>("workspace");
  new ResizeObserver(() => resizeWorkspace()).observe(canvas);

  canvas.addEventListener("pointerdown", (e) => {
    canvas.setPointerCapture(e.pointerId);
    const p = eventPoint(e);
    if (state.running !== null && state.robotSimulated && tool === "select" && allows(pageRole(), "operator")) {
      drag = { kind: "push", from: p, at: p };
      endPush();
      pushTimer = window.setInterval(holdPush, 100);
      return;
    }
    if (tool !== "select") {
      drag = { kind: "draw", from: p, at: p };
      return;
    }
    // Obstacles are an engineer's to move: for the others, a drag pans.
    const mayEdit = allows(pageRole(), "engineer");
    const o = mayEdit ? (state.session?.obstacles ?? []).find((q) => hit(q.shape, p, 0.005)) : undefined;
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
      if (drag.kind === "push") holdPush();
    }
    draw();
  });

  canvas.addEventListener("pointerup", async () => {
    const d = drag;
    drag = null;
    if (d?.kind === "push") {
      // Let go: the hand's force is gone at once, not 250 ms later.
      endPush();
      if (state.running !== null) state.link?.push([0], true);
    }
    const s = state.session;
    if (!d || !s) return draw();
    try {
      if (d.kind === "draw" && tool !== "select") {
        const shape = shapeFromDrag(tool, d.from, d.at);
        const pass = $<HTMLSelectElement>("pass").value as Obstacle["pass"];
        await api.addObstacle(s.id, { shape, pass });
        await reload(s.id);
      } else if (d.kind === "move" && selected !== null) {
        const o = s.obstacles.find((q) => q.id === selected);
        if (o) await api.moveObstacle(s.id, o.id, { center_m: o.shape.center_m });
        await reload(s.id);
      }
    } catch (e) {
      showError(e);
      await reload(s.id);
    }
    draw();
  });

  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    view.zoomAt(canvasPoint(e.clientX, e.clientY), e.deltaY < 0 ? 1.15 : 1 / 1.15);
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

  document.querySelectorAll<HTMLButtonElement>("[data-tool]").forEach((b) =>
    b.addEventListener("click", () => {
      tool = b.dataset.tool as typeof tool;
      document.querySelectorAll<HTMLButtonElement>("[data-tool]").forEach((x) => x.setAttribute("aria-pressed", String(x === b)));
    }),
  );
  $("delete-obstacle").addEventListener("click", deleteSelected);
  $("fit").addEventListener("click", fit);
}
