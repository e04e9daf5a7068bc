// The page's state, shared by the panels, and the small helpers they all
// use: the element lookup, the status line, the alert, the session's path.
// The bottom of the UI's modules: it imports only types and pure logic.

import { ApiError, type Profile, type Robot, type Session, type Trial } from "./api";
import { plainMessage } from "./requests";
import { Polyline, evaluate, type Point } from "./geometry";
import type { LiveClient } from "./live";

export interface State {
  /** The session shown, as the server last answered it. */
  session: Session | null;
  /** Its trials, every epoch. */
  trials: Trial[];
  /** The learned profile of each completed learning trial of this epoch. */
  profiles: Map<number, Profile>;
  /** The trials whose paths the operator hid. */
  hidden: Set<number>;
  /** The latest accepted path's profiles. */
  accepted: Profile["profiles"] | null;
  /** The number of the running trial. */
  running: number | null;
  /** The session's robot kind: `sim` can be pushed, `bridge` not. */
  /** The shown session's robot is simulated (pushed from the browser). */
  robotSimulated: boolean;
  /** The robot now: where along the path, off it, the force. */
  live: { s: number; x: number; f: number } | null;
  /** Where a limit tripped. */
  trip: Point | null;
  /** Where the robot holds after a trial stopped short (until the next one starts). */
  held: { s: number; x: number } | null;
  /** The path of the trial being replayed. */
  replay: Point[] | null;
  /** The session's live socket. */
  link: LiveClient | null;
  /** The session's robot, as the server last answered. */
  robot: Robot | null;
  /** The live trial's trail: where the robot has been, in the path's plane. */
  trail: Point[];
  /** The point a chart's cursor or the replay's scrubber is on: `s` and the offset (m). */
  mark: { s: number; x: number } | null;
  /** Where the latest export found points the target cannot reach: the first `s` and how many. */
  /** An export's points the target cannot reach: how many, the first, and every one by s (m) where the server lists them. */
  unreachable: { firstS: number; count: number; points?: number[] } | null;
  /** The workspace must be redrawn at the next frame. */
  redraw: boolean;
}

export const state: State = {
  session: null, trials: [], profiles: new Map(), hidden: new Set(), accepted: null,
  running: null, robotSimulated: true, live: null, trip: null, held: null, replay: null, link: null,
  robot: null, trail: [], mark: null, unreachable: null, redraw: false,
};

export const $ = <T extends HTMLElement>(id: string) => document.getElementById(id) as T;

/** The status line. */
export function say(text: string, kind: "info" | "error" = "info"): void {
  const el = $("status");
  el.textContent = text;
  el.title = text;
  el.className = kind;
}

/** An error on the status line, with the field the server blamed. */
export function showError(e: unknown): void {
  say(errorText(e), "error");
}

/** An error as the operator reads it. */
export function errorText(e: unknown): string {
  // The server says how over HTTP; the page has its button.
  if (e instanceof ApiError && e.code === "archived") return "the session is archived (kept as it is): Make active again to change it";
  return e instanceof ApiError ? plainMessage(e.message, e.field) : String(e);
}

/** A message that stays until dismissed: an aborted trial, a lost link. */
export function alarm(text: string): void {
  const a = $("alert");
  a.querySelector("span")!.textContent = text;
  a.hidden = false;
}

/** The session's nominal path. */
export function path(): Polyline | null {
  const pts = state.session?.scenario.path.points;
  return pts ? new Polyline(pts.map((p) => [p[0], p[1]] as Point)) : null;
}

/** `fd(s)` of the session's first normal axis. */
export function desired(s: number): number {
  return evaluate(state.session?.scenario.desired_force_n?.[0], s);
}
