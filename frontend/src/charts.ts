// The force charts (uPlot): the live force against time and against s, the
// previous trial faint behind; and mean |force error| per trial as bars.

import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import type { Samples } from "./api";
import { drawBars, type Bar } from "./bars";
import { Series, envelope, interpolate } from "./buffer";
import { $, desired } from "./state";

let timeChart: uPlot | null = null;
let sChart: uPlot | null = null;
const forceNow = new Series(20_000);
const desiredNow = new Series(20_000);
/** This trial's force against s, and the previous trial's. */
let forceS: { s: number[]; f: number[]; fd: number[]; prevS: number[]; prevF: number[] } = { s: [], f: [], fd: [], prevS: [], prevF: [] };
let dirty = false;
let drawnAt = 0;
let lastBars: { bars: Bar[]; threshold: number } | null = null;

export function initCharts(): void {
  timeChart = new uPlot(
    {
      width: 420, height: 170, title: "force (N) against time (s)",
      scales: { x: { time: false } },
      series: [{}, { label: "force f", stroke: "#c0392b", width: 1.5 }, { label: "desired fd", stroke: "#27ae60", width: 1, dash: [6, 4] }],
      axes: [{}, { size: 64 }],
    },
    [[], [], []],
    $("force-time"),
  );
  sChart = new uPlot(
    {
      width: 420, height: 170, title: "force (N) against s (m)",
      scales: { x: { time: false } },
      series: [{}, { label: "this trial", stroke: "#c0392b", width: 1.5 }, { label: "desired fd", stroke: "#27ae60", width: 1, dash: [6, 4] }, { label: "previous trial", stroke: "rgba(0,0,0,0.25)", width: 1 }],
      axes: [{}, { size: 64 }],
    },
    [[], [], [], []],
    $("force-s"),
  );
}

/** Redraws the charts if samples came: at most 30 times a second. */
export function redrawCharts(now: number): void {
  // Every sample reaches the charts, which redraw from a min/max envelope of
  // about two points per pixel.
  if (!dirty || now - drawnAt < 33 || !timeChart || !sChart) return;
  dirty = false;
  drawnAt = now;
  const [t, f] = forceNow.arrays();
  const [, fdt] = desiredNow.arrays();
  timeChart.setData(envelope(t, [f, fdt], 840) as uPlot.AlignedData);
  // uPlot needs one x for all series: the previous trial on this trial's s.
  const { s, f: fs, fd, prevS, prevF } = forceS;
  const [xs, ys, yd] = envelope(s, [fs, fd], 840);
  const prev = xs.map((x) => interpolate(prevS, prevF, x));
  sChart.setData([xs, ys, yd, prev] as uPlot.AlignedData);
}

/** A trial starts: the last one becomes the faint one. */
/** Empties every chart (another session is shown). */
export function chartClear(): void {
  forceS = { s: [], f: [], fd: [], prevS: [], prevF: [] };
  forceNow.clear();
  desiredNow.clear();
  dirty = true;
}

export function chartTrialStarted(): void {
  forceS = { s: [], f: [], fd: [], prevS: forceS.s, prevF: forceS.f };
  forceNow.clear();
  desiredNow.clear();
}

/** One live sample: time, s, the force and the desired force. */
export function chartSample(t: number, s: number, f: number, fd: number): void {
  forceNow.push(t, f);
  desiredNow.push(t, fd);
  forceS.s.push(s);
  forceS.f.push(f);
  forceS.fd.push(fd);
  dirty = true;
}

/** A recorded trial's force, in place of the live one. */
export function chartReplay(d: Samples): void {
  forceNow.clear();
  desiredNow.clear();
  for (let i = 0; i < d.count; i++) {
    forceNow.push(d.t_s[i], d.f_n[i]);
    desiredNow.push(d.t_s[i], desired(d.s_m[i]));
  }
  forceS = { s: d.s_m, f: d.f_n, fd: d.s_m.map(desired), prevS: forceS.prevS, prevF: forceS.prevF };
  dirty = true;
}

/** Mean |force error| per trial, with the accept threshold. */
export function showBars(bars: Bar[], threshold: number): void {
  lastBars = { bars, threshold };
  drawBars($<HTMLCanvasElement>("bars"), bars, threshold);
}

/** Redraws the bars at the canvas's new size. */
export function resizeBars(): void {
  if (lastBars) drawBars($<HTMLCanvasElement>("bars"), lastBars.bars, lastBars.threshold);
}
