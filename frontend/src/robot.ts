/** What the robot panel says of a robot's link: its kind says (the server's `link`). */
import type { Robot, Trial } from "./api";

export interface LinkView {
  text: string;
  /** `connected`, `warning` (answers, but needs something first) or `disconnected` (the chip's colour). */
  state: "connected" | "warning" | "disconnected";
  title: string;
}

/** A robot's link as its kind describes it; a robot another server drives has none here. */
export function linkView(r: Pick<Robot, "link" | "driven_by">): LinkView {
  if (r.link) return r.link;
  return r.driven_by
    ? { text: "driven elsewhere", state: "warning", title: `The robot is driven by ${r.driven_by}` }
    : { text: "not driven here", state: "disconnected", title: "No server of this fleet drives the robot now" };
}

/**
 * The robot's state as the operator reads it: idle, running, holding (the
 * operator stopped it, or silc's own limit did: the robot is fine) or fault
 * (the robot, its link or the server ended the trial). `text` is the chip's.
 */
export function robotState(running: boolean, last: (Pick<Trial, "number" | "status" | "abort_reason"> & { of?: string }) | undefined): { state: "idle" | "running" | "holding" | "fault"; text: string; why: string } {
  if (running) return { state: "running", text: "running", why: "a trial runs" };
  const reason = last?.abort_reason ?? "";
  // The trial, named with its session where it is another's.
  const trial = last ? `trial ${last.number}${last.of === undefined ? "" : ` of “${last.of}”`}` : "";
  if (last && last.status === "aborted" && /^stopped by /i.test(reason)) return { state: "holding", text: "holding", why: `${trial} ${reason}: the robot holds; the next trial starts from its start pose` };
  if (last && last.status === "aborted" && /limit exceeded/i.test(reason)) return { state: "holding", text: "held at a limit", why: `${trial} stopped at silc's limit (${reason}); the robot holds, and the next trial may start` };
  if (last && (last.status === "aborted" || last.status === "interrupted")) return { state: "fault", text: "fault", why: `${trial} ${last.status}: ${reason || "no reason given"}` };
  return { state: "idle", text: "idle", why: "ready for a trial" };
}

/** What the robot runs now, as the header says it: nothing, a trial of the session shown, or one of another session. */
export function robotActivity(r: Pick<Robot, "running"> | null, shownSession: number | null): { busy: boolean; here: boolean; text: string; what: string } {
  const t = r?.running;
  if (!t) return { busy: false, here: false, text: "", what: "" };
  if (t.session_id === shownSession) return { busy: true, here: true, text: `trial ${t.trial} runs`, what: `trial ${t.trial}` };
  const what = `trial ${t.trial} of “${t.session_name}”`;
  return { busy: true, here: false, text: `busy: ${what}`, what };
}

/**
 * Where no session is shown (the library, the audit, a page with none yet):
 * the robots as the header says them, and those Stop stops (every one that
 * runs a trial: the page has no robot of its own).
 */
export function robotsAtAGlance(robots: Pick<Robot, "name" | "kind" | "running">[]): {
  name: string;
  state: "none" | "idle" | "running";
  text: string;
  why: string;
  busy: number[];
} {
  const busy = robots.map((r, i) => (r.running ? i : -1)).filter((i) => i >= 0);
  const name = robots.length === 0 ? "no robot" : robots.length === 1 ? `${robots[0].name} (${robots[0].kind})` : `${robots.length} robots`;
  if (busy.length === 0) {
    return robots.length === 0
      ? { name, state: "none", text: "–", why: "no robot is registered", busy }
      : { name, state: "idle", text: "idle", why: "no robot runs a trial", busy };
  }
  const what = busy.map((i) => `${robots[i].name} runs trial ${robots[i].running!.trial} of “${robots[i].running!.session_name}”`).join("; ");
  return { name, state: "running", text: busy.length === 1 ? "running" : `${busy.length} running`, why: what, busy };
}
