// The path's plane: world (m) to canvas (px), the nominal path's frames,
// hit tests.

import type { components } from "./api-types";

export type Point = [number, number];

/** A view: world = (px − offset) / scale, y up. */
export class View {
  constructor(public scale = 400, public ox = 0, public oy = 0) {}

  toPx([x, y]: Point): Point {
    return [this.ox + x * this.scale, this.oy - y * this.scale];
  }

  toWorld([px, py]: Point): Point {
    return [(px - this.ox) / this.scale, (this.oy - py) / this.scale];
  }

  /** Shows the box [min, max] (m) in a canvas of w × h px with a margin. */
  fit(min: Point, max: Point, w: number, h: number, margin = 40): void {
    const dx = Math.max(max[0] - min[0], 1e-3);
    const dy = Math.max(max[1] - min[1], 1e-3);
    this.scale = Math.min((w - 2 * margin) / dx, (h - 2 * margin) / dy);
    const cx = (min[0] + max[0]) / 2;
    const cy = (min[1] + max[1]) / 2;
    this.ox = w / 2 - cx * this.scale;
    this.oy = h / 2 + cy * this.scale;
  }

  /** Zooms by `factor` keeping the point under `px` still. */
  zoomAt(px: Point, factor: number): void {
    const w = this.toWorld(px);
    this.scale = Math.min(Math.max(this.scale * factor, 1), 1e6);
    const p = this.toPx(w);
    this.ox += px[0] - p[0];
    this.oy += px[1] - p[1];
  }
}

/** A grid step of 1, 2 or 5 × 10^k, the smallest not below `raw`. */
export function niceStep(raw: number): number {
  const p = 10 ** Math.floor(Math.log10(raw));
  for (const k of [1, 2, 5, 10]) if (k * p >= raw) return k * p;
  return 10 * p;
}

/**
 * The push a drag means: the hand pulls the robot the way the mouse was
 * dragged, 1 N per centimetre of drag along the normal (from where the
 * button went down), clamped to ± `limit`. The force is the one the robot
 * measures: a pull towards positive offsets reads negative (as a surface
 * below it pressing up reads positive).
 */
export function pushForce(dragAlongNormal: number, limit: number): number {
  return Math.max(-limit, Math.min(limit, -dragAlongNormal * 100));
}

/** A 2-D polyline parameterised by arc length, with a normal per segment. */
export class Polyline {
  readonly cumulative: number[] = [0];
  constructor(readonly points: Point[]) {
    for (let i = 1; i < points.length; i++) {
      const [a, b] = [points[i - 1], points[i]];
      this.cumulative.push(this.cumulative[i - 1] + Math.hypot(b[0] - a[0], b[1] - a[1]));
    }
  }

  get length(): number {
    return this.cumulative[this.cumulative.length - 1];
  }

  /** The point at `s` offset by `offset` along the left normal. */
  at(s: number, offset = 0): Point {
    const c = this.cumulative;
    let i = 1;
    while (i < c.length - 1 && c[i] < s) i++;
    const [a, b] = [this.points[i - 1], this.points[i]];
    const len = c[i] - c[i - 1] || 1;
    const w = Math.min(Math.max((s - c[i - 1]) / len, 0), 1);
    const tx = (b[0] - a[0]) / len;
    const ty = (b[1] - a[1]) / len;
    return [a[0] + (b[0] - a[0]) * w - ty * offset, a[1] + (b[1] - a[1]) * w + tx * offset];
  }
}

/** The points of a learned profile (offsets on a grid) around the path. */
export function profilePoints(path: Polyline, cell: number, values: number[]): Point[] {
  const n = values.length;
  return values.map((v, i) => path.at(i === n - 1 ? path.length : i * cell, v));
}

export interface ShapeLike { kind: "rectangle" | "circle"; center_m: Point; size_m?: Point; radius_m?: number }

/** Whether the world point `p` lies in the shape (grown by `tol` m). */
export function hit(shape: ShapeLike, p: Point, tol = 0): boolean {
  const [cx, cy] = shape.center_m;
  if (shape.kind === "circle") return Math.hypot(p[0] - cx, p[1] - cy) <= (shape.radius_m ?? 0) + tol;
  const [w, h] = shape.size_m ?? [0, 0];
  return Math.abs(p[0] - cx) <= w / 2 + tol && Math.abs(p[1] - cy) <= h / 2 + tol;
}

/** The shape a mouse drag from `a` to `b` draws. */
export function shapeFromDrag(kind: "rectangle" | "circle", a: Point, b: Point): ShapeLike {
  if (kind === "circle") return { kind, center_m: a, radius_m: Math.max(Math.hypot(b[0] - a[0], b[1] - a[1]), 0.002) };
  return {
    kind,
    center_m: [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2],
    size_m: [Math.max(Math.abs(b[0] - a[0]), 0.002), Math.max(Math.abs(b[1] - a[1]), 0.002)],
  };
}

/** A colour from the first trial (pale) to the latest (strong). */
export function ramp(i: number, n: number): string {
  const t = n <= 1 ? 1 : i / (n - 1);
  const hue = 210 - 170 * t;
  return `hsl(${hue.toFixed(0)} 70% ${(70 - 25 * t).toFixed(0)}%)`;
}

/** A function of s as the server describes one (`desired_force_n`, …): the document's. */
export type SpatialFunction = components["schemas"]["SpatialFunction"];

/** Its value at `s` (a table is interpolated and held at its ends). */
export function evaluate(f: SpatialFunction | undefined, s: number): number {
  if (!f) return 0;
  switch (f.kind) {
    case "constant":
      return f.value;
    case "linear":
      return f.intercept + f.slope * s;
    case "sines":
      return (f.offset ?? 0) + f.terms.reduce((a, t) => a + t.amplitude * Math.sin(t.wavenumber * s + (t.phase ?? 0)), 0);
    case "table": {
      const p = f.points;
      if (p.length === 0) return 0;
      if (s <= p[0][0]) return p[0][1];
      for (let i = 1; i < p.length; i++) {
        if (s <= p[i][0]) {
          const w = (s - p[i - 1][0]) / (p[i][0] - p[i - 1][0]);
          return p[i - 1][1] + (p[i][1] - p[i - 1][1]) * w;
        }
      }
      return p[p.length - 1][1];
    }
  }
}

/**
 * A canvas point kept within four canvas sizes of it (`w` × `h` px): a 3 m
 * spike in a learned path draws as a line off the canvas's edge, in its
 * direction, not through a coordinate the canvas cannot stroke.
 */
export function clampPx([x, y]: Point, w: number, h: number): Point {
  const m = 4 * Math.max(w, h);
  return [Math.max(-m, Math.min(m, x)), Math.max(-m, Math.min(m, y))];
}
