// The tuning lab's heat map: λ across (log-spaced columns), the speed
// change per trial down the rows; each cell coloured by how many trials
// its variants took to converge, or flagged where they oscillate or go
// unstable. The recommended λ is framed, the session's own λ marked.

import type { components } from "./api-types";

/** One cell of the heat map (the document's `SweepCell`). */
export type SweepCell = components["schemas"]["SweepCell"];
/** What a sweep found (the document's `SweepReport`). */
export type SweepReport = components["schemas"]["SweepReport"];

/** The colour of a cell: green (1 trial) to yellow (all trials), grey when
 * most did not converge, orange when most oscillate, red when most go
 * unstable. */
export function cellColour(c: SweepCell, trials: number): string {
  if (c.unstable_fraction >= 0.5) return "rgb(200,40,40)";
  if (c.oscillating_fraction >= 0.5) return "rgb(240,140,30)";
  if (c.median_trials === null) return "rgb(170,170,170)";
  const w = trials > 1 ? (c.median_trials - 1) / (trials - 1) : 0;
  return `rgb(${Math.round(26 + 228 * w)},${Math.round(150 + 74 * w)},${Math.round(65 + 15 * w)})`;
}

/** Where value `v` falls on log- (λ) or linearly spaced axis `values`, in
 * cells (0.5 is the first cell's centre). */
export function axisPosition(values: number[], v: number, log: boolean): number {
  if (values.length < 2) return 0.5;
  const f = (x: number) => (log ? Math.log(x) : x);
  const a = f(values[0]);
  const b = f(values[values.length - 1]);
  if (a === b) return 0.5;
  return ((f(v) - a) / (b - a)) * (values.length - 1) + 0.5;
}

export interface Layout { left: number; top: number; width: number; height: number }

/** The plot area inside a canvas `w` × `h` (device px), leaving room for
 * the axis labels. */
export function layout(w: number, h: number, dpr: number): Layout {
  const left = 54 * dpr;
  const bottom = 34 * dpr;
  const top = 8 * dpr;
  return { left, top, width: Math.max(w - left - 8 * dpr, 10), height: Math.max(h - top - bottom, 10) };
}

/** The cell (column, row) under device-pixel point (x, y), or null. */
export function cellAt(r: SweepReport, l: Layout, x: number, y: number): { col: number; row: number } | null {
  const nl = r.learning_rates_m_n.length;
  const nb = r.speed_changes_m_s.length;
  const col = Math.floor(((x - l.left) / l.width) * nl);
  // Row 0 (the lowest speed change) at the bottom.
  const row = Math.floor(((l.top + l.height - y) / l.height) * nb);
  if (col < 0 || col >= nl || row < 0 || row >= nb) return null;
  return { col, row };
}

/** What a cell says, for its tooltip. */
export function describeCell(r: SweepReport, col: number, row: number): string {
  const c = r.cells[row * r.learning_rates_m_n.length + col];
  const lr = r.learning_rates_m_n[col];
  const dv = r.speed_changes_m_s[row];
  const pct = (x: number) => `${Math.round(100 * x)} %`;
  const head = `λ ${lr.toPrecision(3)} m/N, speed change ${dv >= 0 ? "+" : ""}${dv.toFixed(3)} m/s per trial`;
  const trials = c.median_trials === null ? `not within ${r.trials} trials` : `median ${c.median_trials} trial(s)`;
  return `${head}: ${trials}; converged ${pct(c.converged_fraction)}, oscillating ${pct(c.oscillating_fraction)}, unstable ${pct(c.unstable_fraction)}; peak ${c.peak_force_n.toPrecision(3)} N`;
}

export function drawHeatmap(canvas: HTMLCanvasElement, r: SweepReport, current: number | null): Layout {
  const rect = canvas.getBoundingClientRect();
  const dpr = devicePixelRatio;
  canvas.width = Math.max(rect.width, 200) * dpr;
  canvas.height = Math.max(rect.height, 160) * dpr;
  const g = canvas.getContext("2d")!;
  const l = layout(canvas.width, canvas.height, dpr);
  g.clearRect(0, 0, canvas.width, canvas.height);
  const nl = r.learning_rates_m_n.length;
  const nb = r.speed_changes_m_s.length;
  const cw = l.width / nl;
  const ch = l.height / nb;
  r.cells.forEach((c, k) => {
    const col = k % nl;
    const row = Math.floor(k / nl);
    g.fillStyle = cellColour(c, r.trials);
    // Whole pixels, edge to edge: no seams between cells.
    const x0 = Math.round(l.left + col * cw);
    const x1 = Math.round(l.left + (col + 1) * cw);
    const y0 = Math.round(l.top + l.height - (row + 1) * ch);
    const y1 = Math.round(l.top + l.height - row * ch);
    g.fillRect(x0, y0, x1 - x0, y1 - y0);
  });
  g.strokeStyle = "#333";
  g.lineWidth = dpr;
  g.strokeRect(l.left, l.top, l.width, l.height);
  // Axes: a few λ values, the speed changes at both ends and zero.
  g.fillStyle = "#333";
  g.font = `${10 * dpr}px sans-serif`;
  g.textAlign = "center";
  const ticks = Math.min(nl, 5);
  for (let i = 0; i < ticks; i++) {
    const col = Math.round((i * (nl - 1)) / Math.max(ticks - 1, 1));
    g.fillText(r.learning_rates_m_n[col].toPrecision(2), l.left + (col + 0.5) * cw, l.top + l.height + 12 * dpr);
  }
  g.fillText("λ (m/N)", l.left + l.width / 2, l.top + l.height + 26 * dpr);
  g.textAlign = "right";
  for (const row of [0, Math.floor((nb - 1) / 2), nb - 1]) {
    const dv = r.speed_changes_m_s[row];
    g.fillText(`${dv >= 0 ? "+" : ""}${dv.toFixed(3)}`, l.left - 4 * dpr, l.top + l.height - (row + 0.5) * ch + 3 * dpr);
  }
  g.save();
  g.translate(10 * dpr, l.top + l.height / 2);
  g.rotate(-Math.PI / 2);
  g.textAlign = "center";
  g.fillText("Δv per trial (m/s)", 0, 0);
  g.restore();
  // The recommended λ, framed.
  if (r.recommended) {
    const col = r.learning_rates_m_n.indexOf(r.recommended.learning_rate_m_n);
    if (col >= 0) {
      g.strokeStyle = "#000";
      g.lineWidth = 3 * dpr;
      g.strokeRect(l.left + col * cw, l.top, cw, l.height);
    }
  }
  // The session: its λ (now) and its speed change.
  const lam = current ?? r.nominal.variant.learning_rate_m_n;
  const x = l.left + axisPosition(r.learning_rates_m_n, lam, true) * cw;
  const y = l.top + l.height - axisPosition(r.speed_changes_m_s, r.nominal.variant.speed_change_m_s, false) * ch;
  if (x >= l.left && x <= l.left + l.width) {
    g.fillStyle = "#fff";
    g.strokeStyle = "#000";
    g.lineWidth = 2 * dpr;
    g.beginPath();
    g.arc(x, Math.min(Math.max(y, l.top), l.top + l.height), 6 * dpr, 0, 2 * Math.PI);
    g.fill();
    g.stroke();
  }
  return l;
}

export interface EstimateCurve {
  s_m: number[];
  stiffness_n_m: number[];
  confident: boolean[];
}

/** Runs of `confident` as [from, to) index ranges, for marking. */
export function runs(confident: boolean[], value: boolean): [number, number][] {
  const out: [number, number][] = [];
  let start = -1;
  confident.forEach((c, i) => {
    if (c === value && start < 0) start = i;
    if (c !== value && start >= 0) {
      out.push([start, i]);
      start = -1;
    }
  });
  if (start >= 0) out.push([start, confident.length]);
  return out;
}

/** The estimated stiffness along the path; where the trials ran too close
 * together to tell (marked cells, carrying the median) the band is hatched
 * grey. */
export function drawEstimate(canvas: HTMLCanvasElement, e: EstimateCurve | null): void {
  const rect = canvas.getBoundingClientRect();
  const dpr = devicePixelRatio;
  canvas.width = Math.max(rect.width, 200) * dpr;
  canvas.height = Math.max(rect.height, 60) * dpr;
  const g = canvas.getContext("2d")!;
  g.clearRect(0, 0, canvas.width, canvas.height);
  if (!e || e.s_m.length < 2) return;
  const l = layout(canvas.width, canvas.height, dpr);
  const s0 = e.s_m[0];
  const s1 = e.s_m[e.s_m.length - 1];
  const kmax = Math.max(...e.stiffness_n_m, 1e-9) * 1.1;
  const x = (s: number) => l.left + ((s - s0) / (s1 - s0 || 1)) * l.width;
  const y = (k: number) => l.top + l.height - (k / kmax) * l.height;
  g.fillStyle = "rgba(150,150,150,0.35)";
  for (const [a, b] of runs(e.confident, false)) {
    const xa = x(e.s_m[a]);
    const xb = x(e.s_m[Math.min(b, e.s_m.length - 1)]);
    g.fillRect(xa, l.top, Math.max(xb - xa, dpr), l.height);
  }
  g.strokeStyle = "#2980b9";
  g.lineWidth = 1.5 * dpr;
  g.beginPath();
  e.s_m.forEach((s, i) => (i ? g.lineTo(x(s), y(e.stiffness_n_m[i])) : g.moveTo(x(s), y(e.stiffness_n_m[i]))));
  g.stroke();
  g.strokeStyle = "#333";
  g.lineWidth = dpr;
  g.strokeRect(l.left, l.top, l.width, l.height);
  g.fillStyle = "#333";
  g.font = `${10 * dpr}px sans-serif`;
  g.textAlign = "right";
  g.fillText(`${kmax.toPrecision(2)} N/m`, l.left - 4 * dpr, l.top + 8 * dpr);
  g.fillText("0", l.left - 4 * dpr, l.top + l.height);
  g.textAlign = "center";
  g.fillText(`s (m), ${s0.toFixed(2)} … ${s1.toFixed(2)}; grey: trials too alike`, l.left + l.width / 2, l.top + l.height + 12 * dpr);
}

/**
 * Whether λ lies at the edge of the swept grid, in words: there the best λ
 * may lie beyond what was tried.
 */
export function edgeNote(grid: number[], lambda: number): string {
  if (grid.length < 2) return "";
  const lo = Math.min(...grid);
  const hi = Math.max(...grid);
  const near = (a: number, b: number) => Math.abs(a - b) <= 1e-9 * Math.max(Math.abs(a), Math.abs(b));
  const range = `${lo.toPrecision(2)}–${hi.toPrecision(2)} m/N`;
  if (near(lambda, lo)) return `It is at the lower edge of the swept grid (${range}): a smaller λ may be better; sweep lower to be sure. `;
  if (near(lambda, hi)) return `It is at the upper edge of the swept grid (${range}): a larger λ may be better; sweep higher to be sure. `;
  return "";
}
