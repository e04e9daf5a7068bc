// Mean |force error| per trial as bars, with the convergence threshold.

export interface Bar { label: string; value: number }

/** Bar heights (px) for `bars` in a plot `height` px tall. */
export function barHeights(bars: Bar[], threshold: number, height: number): { top: number; heights: number[] } {
  const top = Math.max(threshold * 1.2, ...bars.map((b) => b.value), 1e-9);
  return { top, heights: bars.map((b) => (b.value / top) * height) };
}

export function drawBars(canvas: HTMLCanvasElement, bars: Bar[], threshold: number): void {
  const r = canvas.getBoundingClientRect();
  canvas.width = Math.max(r.width, 200) * devicePixelRatio;
  canvas.height = Math.max(r.height, 120) * devicePixelRatio;
  const g = canvas.getContext("2d");
  if (!g) return;
  const pad = 24 * devicePixelRatio;
  const h = canvas.height - 2 * pad;
  const w = canvas.width - 2 * pad;
  g.clearRect(0, 0, canvas.width, canvas.height);
  g.font = `${11 * devicePixelRatio}px sans-serif`;
  const { top, heights } = barHeights(bars, threshold, h);
  const bw = bars.length ? Math.min(w / bars.length, 60 * devicePixelRatio) : 0;
  heights.forEach((bh, i) => {
    const x = pad + i * bw;
    g.fillStyle = bars[i].value < threshold ? "#27ae60" : "#2980b9";
    g.fillRect(x + 2, pad + h - bh, bw - 4, bh);
    g.fillStyle = "#333";
    g.fillText(bars[i].label, x + bw / 2 - 4, canvas.height - 6);
    g.fillText(bars[i].value.toFixed(3), x + 2, pad + h - bh - 3);
  });
  const ty = pad + h - (threshold / top) * h;
  g.strokeStyle = "#c0392b";
  g.setLineDash([5, 4]);
  g.beginPath();
  g.moveTo(pad, ty);
  g.lineTo(pad + w, ty);
  g.stroke();
  g.setLineDash([]);
  g.fillStyle = "#c0392b";
  g.fillText(`accept below ${threshold} N`, pad + 4, ty - 4);
}
