// A fixed-size series buffer for the live chart: appends at full rate,
// keeps the latest `capacity` points, hands uPlot plain arrays.

export class Series {
  private t: Float64Array;
  private y: Float64Array;
  private start = 0;
  private len = 0;

  constructor(readonly capacity: number) {
    this.t = new Float64Array(capacity);
    this.y = new Float64Array(capacity);
  }

  clear(): void {
    this.start = 0;
    this.len = 0;
  }

  push(t: number, y: number): void {
    const i = (this.start + this.len) % this.capacity;
    this.t[i] = t;
    this.y[i] = y;
    if (this.len < this.capacity) this.len++;
    else this.start = (this.start + 1) % this.capacity;
  }

  get length(): number {
    return this.len;
  }

  /** The points in order, as two arrays. */
  arrays(): [number[], number[]] {
    const ts = new Array<number>(this.len);
    const ys = new Array<number>(this.len);
    for (let k = 0; k < this.len; k++) {
      const i = (this.start + k) % this.capacity;
      ts[k] = this.t[i];
      ys[k] = this.y[i];
    }
    return [ts, ys];
  }
}

/**
 * A min/max envelope of `ys` over `xs` in about `buckets` columns: each
 * column keeps its first, lowest and highest points, so peaks survive.
 * Short series come back whole.
 */
export function envelope(xs: number[], ys: number[][], buckets: number): [number[], ...number[][]] {
  if (xs.length <= buckets * 3) return [xs, ...ys];
  const size = Math.ceil(xs.length / buckets);
  const ox: number[] = [];
  const oy: number[][] = ys.map(() => []);
  const y = ys[0];
  for (let start = 0; start < xs.length; start += size) {
    const end = Math.min(start + size, xs.length);
    let lo = start;
    let hi = start;
    for (let i = start; i < end; i++) {
      if (y[i] < y[lo]) lo = i;
      if (y[i] > y[hi]) hi = i;
    }
    const picks = [...new Set([start, lo, hi])].sort((a, b) => a - b);
    for (const i of picks) {
      ox.push(xs[i]);
      ys.forEach((series, k) => oy[k].push(series[i]));
    }
  }
  return [ox, ...oy];
}

/**
 * `ys` over ascending `xs` at `x`, linearly interpolated and held at the
 * ends; null for an empty series.
 */
export function interpolate(xs: number[], ys: number[], x: number): number | null {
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
