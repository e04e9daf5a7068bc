// Mean |force error| per trial as bars, with the convergence threshold: on
// a log scale when the bars span more than a decade, each bar's value
// written with enough digits that 0.0002 and 0.003 read apart.

/** One trial's bar; `aborted`: the trial did not run to its end (drawn grey, marked ✕: it learned nothing). */
export interface Bar { label: string; value: number; aborted?: boolean }

/** A force (N) with 2 significant digits, never rounded to zero: 0.00021, 0.003, 0.87, 12. */
export function formatForce(x: number): string {
  if (!Number.isFinite(x)) return String(x);
  if (x === 0) return "0";
  const a = Math.abs(x);
  if (a < 1e-4 || a >= 1e5) return x.toExponential(1);
  return String(Number(x.toPrecision(2)));
}

/** Whether the bars need a log scale: they span more than a decade. */
export function useLog(bars: Bar[], threshold: number): boolean {
  const vs = bars.map((b) => b.value).filter((v) => v > 0);
  if (vs.length < 2) return false;
  return Math.max(...vs, threshold) / Math.min(...vs, threshold) > 10;
}

/** Bar heights (px) for `bars` in a plot `height` px tall; on a log scale from a decade below the smallest. */
export function barHeights(bars: Bar[], threshold: number, height: number, log = false): { top: number; bottom: number; heights: number[]; y: (v: number) => number } {
  const top = Math.max(threshold * 1.2, ...bars.map((b) => b.value), 1e-9);
  if (!log) {
    const y = (v: number) => (Math.max(v, 0) / top) * height;
    return { top, bottom: 0, heights: bars.map((b) => y(b.value)), y };
  }
  const positive = bars.map((b) => b.value).filter((v) => v > 0);
  const lo = 10 ** Math.floor(Math.log10(Math.min(...positive, threshold)) - 0.3);
  const hi = top * 1.3;
  const y = (v: number) => (Math.log10(Math.max(v, lo) / lo) / Math.log10(hi / lo)) * height;
  return { top: hi, bottom: lo, heights: bars.map((b) => y(b.value)), y };
}

export function drawBars(canvas: HTMLCanvasElement, bars: Bar[], threshold: number): void {
  const r = canvas.getBoundingClientRect();
  const dpr = devicePixelRatio;
  canvas.width = Math.max(r.width, 200) * dpr;
  canvas.height = Math.max(r.height, 120) * dpr;
  const g = canvas.getContext("2d");
  if (!g) return;
  const left = 44 * dpr;
  // A row on top for the threshold's legend, clear of every bar's value.
  const pad = 28 * dpr;
  const h = canvas.height - pad - 20 * dpr;
  const w = canvas.width - left - pad;
  g.clearRect(0, 0, canvas.width, canvas.height);
  g.font = `${11 * dpr}px sans-serif`;
  if (bars.length === 0) {
    g.fillStyle = "#777";
    g.fillText("No learning trial yet: each one's mean |force error| appears here.", left, canvas.height / 2);
    canvas.dataset.values = "";
    return;
  }
  const log = useLog(bars, threshold);
  const { bottom, top, heights, y } = barHeights(bars, threshold, h, log);
  // The axis: N, with decades on a log scale.
  g.fillStyle = "#555";
  g.strokeStyle = "#eee";
  g.lineWidth = 1;
  const ticks = log
    ? Array.from({ length: Math.round(Math.log10(top / bottom)) + 1 }, (_, k) => bottom * 10 ** k).filter((t) => t <= top)
    : [0, top / 2, top];
  for (const t of ticks) {
    const ty = pad + h - y(t);
    if (ty < pad + 6 * dpr) continue;
    g.beginPath(); g.moveTo(left, ty); g.lineTo(left + w, ty); g.stroke();
    g.fillText(formatForce(t), 2 * dpr, ty + 4 * dpr);
  }
  g.fillText(log ? "N (log)" : "N", 2 * dpr, 11 * dpr);
  const bw = bars.length ? Math.min(w / bars.length, 60 * dpr) : 0;
  heights.forEach((bh, i) => {
    const x = left + i * bw;
    const aborted = bars[i].aborted === true;
    g.fillStyle = aborted ? "#bbb" : bars[i].value < threshold ? "#27ae60" : "#2980b9";
    g.fillRect(x + 2, pad + h - bh, bw - 4, bh);
    g.fillStyle = aborted ? "#c0392b" : "#333";
    const label = aborted ? `${bars[i].label}✕` : bars[i].label;
    g.fillText(label, x + bw / 2 - g.measureText(label).width / 2, canvas.height - 4 * dpr);
    g.fillStyle = "#333";
    g.fillText(formatForce(bars[i].value), x + 2, Math.max(pad + h - bh - 3, 24 * dpr));
  });
  const ty = pad + h - y(threshold);
  g.strokeStyle = "#c0392b";
  g.setLineDash([5, 4]);
  g.beginPath();
  g.moveTo(left, ty);
  g.lineTo(left + w, ty);
  g.stroke();
  g.setLineDash([]);
  // Its legend in the top row: a dashed sample and the words.
  g.fillStyle = "#c0392b";
  const label = `accept below ${threshold} N`;
  const lx = left + w - g.measureText(label).width - 2;
  g.fillText(label, lx, 11 * dpr);
  g.setLineDash([5, 4]);
  g.beginPath();
  g.moveTo(lx - 28 * dpr, 7 * dpr);
  g.lineTo(lx - 6 * dpr, 7 * dpr);
  g.stroke();
  g.setLineDash([]);
  canvas.dataset.scale = log ? "log" : "linear";
  canvas.dataset.values = bars.map((b) => formatForce(b.value)).join(" ");
  canvas.dataset.labels = bars.map((b) => b.label).join(" ");
  canvas.dataset.aborted = bars.filter((b) => b.aborted).map((b) => b.label).join(" ");
}
