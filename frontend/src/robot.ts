/** What the robot panel says of a robot's link, by kind. */
import type { Robot } from "./api";

/** The simulated robots: always there, pushed from the browser. */
export function isSimulated(kind: string): boolean {
  return kind === "sim" || kind === "arm";
}

export interface LinkView {
  text: string;
  /** `connected` or `disconnected` (the chip's colour). */
  state: "connected" | "disconnected";
  title: string;
}

/** A robot driven here: simulated, a bridge driver, or a Franka arm. */
export function linkView(r: Pick<Robot, "kind" | "connected" | "address" | "status">): LinkView {
  if (isSimulated(r.kind)) return { text: "simulated", state: "connected", title: "A simulated robot: always there" };
  if (r.kind === "franka") {
    const at = r.address ?? "its FCI address";
    return r.connected
      ? { text: r.status === "Reflex" ? "arm in a reflex" : "arm connected", state: "connected", title: `The Franka arm at ${at} answers${r.status ? ` (mode ${r.status})` : ""}${r.status === "Reflex" ? "; the next trial recovers it first" : ""}` }
      : { text: "arm not answering", state: "disconnected", title: `The Franka arm at ${at} does not answer${r.status ? `: ${r.status.replace(/\.+$/, "")}` : ""}. silc tries again every second.` };
  }
  return r.connected
    ? { text: "driver connected", state: "connected", title: `The robot's driver is connected to ${r.address ?? "its bridge"}` }
    : { text: "driver not connected", state: "disconnected", title: `The robot's driver has not connected to ${r.address ?? "its bridge"}` };
}
