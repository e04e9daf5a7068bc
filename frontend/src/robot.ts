/** What the robot panel says of a robot's link, by kind. */
import type { Robot, Trial } from "./api";

/** The simulated robots: always there, pushed from the browser. */
export function isSimulated(kind: string): boolean {
  return kind === "sim" || kind === "arm";
}

export interface LinkView {
  text: string;
  /** `connected`, `warning` (answers, but needs something first) or `disconnected` (the chip's colour). */
  state: "connected" | "warning" | "disconnected";
  title: string;
}

/** A robot driven here: simulated, a bridge driver, or a Franka arm. */
export function linkView(r: Pick<Robot, "kind" | "connected" | "address" | "status">): LinkView {
  if (isSimulated(r.kind)) return { text: "simulated", state: "connected", title: "A simulated robot: always there" };
  if (r.kind === "franka") {
    const at = r.address ?? "its FCI address";
    if (r.connected && r.status === "Reflex")
      return { text: "arm in a reflex", state: "warning", title: `The Franka arm at ${at} stopped in a reflex (a contact above its thresholds); the next trial recovers it first` };
    return r.connected
      ? { text: "arm connected", state: "connected", title: `The Franka arm at ${at} answers${r.status ? ` (mode ${r.status})` : ""}` }
      : { text: "arm not answering", state: "disconnected", title: `The Franka arm at ${at} does not answer${r.status ? `: ${r.status.replace(/\.+$/, "")}` : ""}. silc tries again every second.` };
  }
  return r.connected
    ? { text: "driver connected", state: "connected", title: `The robot's driver is connected to ${r.address ?? "its bridge"}` }
    : { text: "driver not connected", state: "disconnected", title: `The robot's driver has not connected to ${r.address ?? "its bridge"}` };
}

/**
 * The robot's state as the operator reads it: idle, running, holding (the
 * operator stopped it, or silc's own limit did: the robot is fine) or fault
 * (the robot, its link or the server ended the trial). `text` is the chip's.
 */
export function robotState(running: boolean, last: Pick<Trial, "number" | "status" | "abort_reason"> | undefined): { state: "idle" | "running" | "holding" | "fault"; text: string; why: string } {
  if (running) return { state: "running", text: "running", why: "a trial runs" };
  const reason = last?.abort_reason ?? "";
  if (last && last.status === "aborted" && /stopped by the operator/i.test(reason)) return { state: "holding", text: "holding", why: `trial ${last.number} stopped: the robot holds; the next trial starts from its start pose` };
  if (last && last.status === "aborted" && /limit exceeded/i.test(reason)) return { state: "holding", text: "held at a limit", why: `trial ${last.number} stopped at silc's limit (${reason}); the robot holds, and the next trial may start` };
  if (last && (last.status === "aborted" || last.status === "interrupted")) return { state: "fault", text: "fault", why: `trial ${last.number} ${last.status}: ${reason || "no reason given"}` };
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
