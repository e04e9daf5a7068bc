// The force charts (uPlot): the live force against time and against s, the
// previous trial faint behind. The bold line is the force as the learner
// takes it (fd + ef: the measurement less its tare's bias, within the dead
// band), so its gap to fd is the error the learner acts on; the measured
// force is the faint line beside it. Then each as wide as its column; units on the axes
// and in the hover values; the cursor's s marked on the workspace; a
// replayed trial scrubbed. And mean |force error| per trial as bars.

import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import type { Samples } from "./api";
import { drawBars, type Bar } from "./bars";
import { Series, envelope, interpolate } from "./buffer";
import { $, desired, state } from "./state";

let timeChart: uPlot | null = null;
let sChart: uPlot | null = null;
/** How far the s chart spans while it has no data (m): the session's path. */
let emptyS = 1;
/** Every sample of the trial shown (a trial at 1 kHz for two minutes: none dropped). */
const CAPACITY = 120_000;
const forceNow = new Series(CAPACITY);
const measuredNow = new Series(CAPACITY);
const desiredNow = new Series(CAPACITY);
const sNow = new Series(CAPACITY);
const xNow = new Series(CAPACITY);
/** This trial's force against s, and the previous trial's. */
let forceS: { s: number[]; f: number[]; fd: number[]; prevS: number[]; prevF: number[] } = { s: [], f: [], fd: [], prevS: [], prevF: [] };
let dirty = false;
let drawnAt = 0;
let lastBars: { bars: Bar[]; threshold: number } | null = null;
/** The replayed trial's samples, for the scrubber. */
let replayed: Samples | null = null;

/** The charts' height (px): two of them and the workspace fit a 768 px screen. */
const HEIGHT = 150;
const unit = (u: string, digits = 3) => (_: uPlot, v: number | null) => (v == null ? "–" : `${v.toFixed(digits)} ${u}`);

/** Marks the workspace where the chart's cursor is: `s` and the offset there. */
function markFromCursor(u: uPlot, bySTime: "t" | "s"): void {
  const idx = u.cursor.idx;
  if (idx == null) {
    if (state.mark) { state.mark = null; state.redraw = true; }
    return;
  }
  const at = u.data[0][idx];
  const [ts, ss] = sNow.arrays();
  const [, xs] = xNow.arrays();
  let s = at;
  if (bySTime === "t") s = interpolate(ts, ss, at) ?? at;
  // The offset at s: the trial's own, where it passed s first.
  let x = 0;
  for (let i = 0; i < ss.length; i++) if (ss[i] >= s) { x = xs[i]; break; }
  state.mark = { s, x };
  state.redraw = true;
}

function chartWidth(el: HTMLElement): number {
  return Math.max(200, Math.floor(el.getBoundingClientRect().width));
}

export function initCharts(): void {
  const te = $("force-time");
  const se = $("force-s");
  timeChart = new uPlot(
    {
      width: chartWidth(te), height: HEIGHT,
      scales: { x: { time: false } },
      series: [{ label: "t", value: unit("s", 2) }, { label: "force as learned from (fd + ef)", stroke: "#c0392b", width: 1.5, value: unit("N") }, { label: "desired fd", stroke: "#27ae60", width: 1, dash: [6, 4], value: unit("N") }, { label: "measured f", stroke: "rgba(192,57,43,0.35)", width: 1, value: unit("N") }],
      axes: [{ label: "t (s)", size: 34, labelSize: 16 }, { label: "force (N)", size: 54, labelSize: 16 }],
      hooks: { setCursor: [(u) => markFromCursor(u, "t")] },
    },
    [[], [], [], []],
    te,
  );
  sChart = new uPlot(
    {
      width: chartWidth(se), height: HEIGHT,
      scales: { x: { time: false } },
      series: [{ label: "s", value: unit("m") }, { label: "this trial", stroke: "#c0392b", width: 1.5, value: unit("N") }, { label: "desired fd", stroke: "#27ae60", width: 1, dash: [6, 4], value: unit("N") }, { label: "previous trial", stroke: "rgba(0,0,0,0.25)", width: 1, value: unit("N") }],
      axes: [{ label: "s along the path (m)", size: 34, labelSize: 16 }, { label: "force (N)", size: 54, labelSize: 16 }],
      hooks: { setCursor: [(u) => markFromCursor(u, "s")] },
    },
    [[], [], [], []],
    se,
  );
  const fit = () => {
    timeChart?.setSize({ width: chartWidth(te), height: HEIGHT });
    sChart?.setSize({ width: chartWidth(se), height: HEIGHT });
  };
  new ResizeObserver(fit).observe(te.parentElement!);

  const scrub = $<HTMLInputElement>("scrub");
  scrub.addEventListener("input", () => scrubTo(Number(scrub.value)));
}

/** Redraws the charts if samples came: at most 30 times a second. */
export function redrawCharts(now: number): void {
  // Every sample reaches the charts' data, which redraw from a min/max
  // envelope of about two points per pixel.
  if (!dirty || now - drawnAt < 33 || !timeChart || !sChart) return;
  dirty = false;
  drawnAt = now;
  const [t, f] = forceNow.arrays();
  const [, fdt] = desiredNow.arrays();
  const [, fm] = measuredNow.arrays();
  // Without data a chart keeps the scales it had (another session's): an
  // empty one spans 1 s and the session's path, no point drawn.
  const none = (to: number) => [[0, to], [null, null], [null, null], [null, null]] as uPlot.AlignedData;
  timeChart.setData(t.length > 0 ? (envelope(t, [f, fdt, fm], timeChart.width) as uPlot.AlignedData) : none(1));
  if (t.length === 0) timeChart.setScale("x", { min: 0, max: 1 });
  // uPlot needs one x for all series: the previous trial on this trial's s.
  const { s, f: fs, fd, prevS, prevF } = forceS;
  const [xs, ys, yd] = envelope(s, [fs, fd], sChart.width);
  const prev = xs.map((x) => interpolate(prevS, prevF, x));
  sChart.setData(xs.length > 0 ? ([xs, ys, yd, prev] as uPlot.AlignedData) : none(emptyS));
  if (xs.length === 0) sChart.setScale("x", { min: 0, max: emptyS });
  // For the browser tests: where the s chart ends now (uPlot commits its
  // scales later).
  document.body.dataset.chartSMax = String(xs.length > 0 ? xs[xs.length - 1] : emptyS);
  document.body.dataset.chartPrevious = String(prev.filter((v) => v != null).length);
}

/** How many samples the charts hold for the trial shown (every one received). */
export function chartSampleCount(): number {
  return forceNow.length;
}

/** Empties every chart (another session is shown): its axes start again from its own data, `s` along its path of `length` (m) until then. */
export function chartClear(length?: number): void {
  forceS = { s: [], f: [], fd: [], prevS: [], prevF: [] };
  for (const b of [forceNow, measuredNow, desiredNow, sNow, xNow]) b.clear();
  showScrub(null);
  emptyS = length && length > 0 ? length : 1;
  dirty = true;
}

/** A trial starts: the last one becomes the faint one. */
export function chartTrialStarted(): void {
  forceS = { s: [], f: [], fd: [], prevS: forceS.s, prevF: forceS.f };
  for (const b of [forceNow, measuredNow, desiredNow, sNow, xNow]) b.clear();
  showScrub(null);
  dirty = true;
}

/**
 * The force as the learner takes it: `fd + ef` (its error from fd is the
 * one it learns from); the measured force where `ef` was not recorded
 * (samples stored before silc kept it).
 */
export function learnedForce(f: number, fd: number, ef: number | null | undefined): number {
  return ef == null || !Number.isFinite(ef) ? f : fd + ef;
}

/** One live sample: time, s, the offset, the measured force, the learner's error and the desired force. */
export function chartSample(t: number, s: number, x: number, f: number, ef: number | null | undefined, fd: number): void {
  const learned = learnedForce(f, fd, ef);
  forceNow.push(t, learned);
  measuredNow.push(t, f);
  desiredNow.push(t, fd);
  sNow.push(t, s);
  xNow.push(t, x);
  forceS.s.push(s);
  forceS.f.push(learned);
  forceS.fd.push(fd);
  dirty = true;
}

/** A recorded trial's force as the learner took it, sample by sample. */
function learnedOf(d: Samples): number[] {
  const learned: number[] = [];
  for (let i = 0; i < d.count; i++) learned.push(learnedForce(d.f_n[i], desired(d.s_m[i]), d.ef_n?.[i]));
  return learned;
}

/**
 * A recorded trial's force, in place of the live one; the scrubber set on
 * it. `previous`: the trial before it, faint behind it on the s chart (a
 * page opened on a session shows its last two trials as a live trial
 * would have); `null` where it has none.
 */
export function chartReplay(d: Samples, previous: Samples | null): void {
  for (const b of [forceNow, measuredNow, desiredNow, sNow, xNow]) b.clear();
  const learned = learnedOf(d);
  for (let i = 0; i < d.count; i++) {
    forceNow.push(d.t_s[i], learned[i]);
    measuredNow.push(d.t_s[i], d.f_n[i]);
    desiredNow.push(d.t_s[i], desired(d.s_m[i]));
    sNow.push(d.t_s[i], d.s_m[i]);
    xNow.push(d.t_s[i], d.x_m[i]);
  }
  forceS = { s: d.s_m, f: learned, fd: d.s_m.map(desired), prevS: previous?.s_m ?? [], prevF: previous ? learnedOf(previous) : [] };
  showScrub(d);
  dirty = true;
}

function showScrub(d: Samples | null): void {
  replayed = d && d.count > 0 ? d : null;
  const row = $("scrub-row");
  row.hidden = replayed === null;
  if (replayed) {
    const scrub = $<HTMLInputElement>("scrub");
    scrub.max = String(replayed.count - 1);
    scrub.value = "0";
    $("scrub-at").textContent = "";
  }
}

/** The replay at sample `i`: the robot's place marked on the workspace, the time chart's cursor on it. */
function scrubTo(i: number): void {
  const d = replayed;
  if (!d || !timeChart) return;
  const k = Math.max(0, Math.min(d.count - 1, i));
  const ef = d.ef_n?.[k];
  const learned = ef == null ? "" : `, ef ${ef.toFixed(3)} N as learned from`;
  $("scrub-at").textContent = `t ${d.t_s[k].toFixed(2)} s, s ${d.s_m[k].toFixed(3)} m, f ${d.f_n[k].toFixed(3)} N measured${learned}`;
  timeChart.setCursor({ left: timeChart.valToPos(d.t_s[k], "x"), top: timeChart.valToPos(learnedForce(d.f_n[k], desired(d.s_m[k]), ef), "y") }, false);
  // After the cursor: its hook would mark the chart's nearest point instead.
  state.mark = { s: d.s_m[k], x: d.x_m[k] };
  state.redraw = true;
}

/** Mean |force error| per trial as the learner took it, with the accept threshold. */
export function showBars(bars: Bar[], threshold: number): void {
  lastBars = { bars, threshold };
  drawBars($<HTMLCanvasElement>("bars"), bars, threshold);
}

/** Redraws the bars at the canvas's new size. */
export function resizeBars(): void {
  if (lastBars) drawBars($<HTMLCanvasElement>("bars"), lastBars.bars, lastBars.threshold);
}
