// What the forms send and how the server's answers map back onto them: pure
// logic, unit-tested in logic.test.ts.

import type { Preset, SessionIn } from "./api";

/** A form's value by input name. */
export type Read = (name: string) => string;

/** The form input a server field names (`scenario.learning_rate_m_n` → λ). */
export function inputFor(field: string): string | null {
  const map: Record<string, string> = {
    name: "name", robot_id: "robot_id", preset: "preset",
    "scenario.learning_rate_m_n": "learning_rate_m_n", "scenario.impedance.mass_kg": "mass_kg",
    "scenario.impedance.damping_n_s_m": "damping_n_s_m", "scenario.impedance.stiffness_n_m": "stiffness_n_m",
    "safety.force_n.value": "force_limit_n", accept_threshold_n: "accept_threshold_n",
  };
  for (const [input, key] of ROBUSTNESS) map[`scenario.robustness.${key}`] = input;
  if (map[field]) return map[field];
  if (field.startsWith("scenario.path")) return "x0";
  if (field.startsWith("scenario.desired_force_n")) return "desired_force_n";
  return null;
}

/** The form's robustness inputs and the scenario fields they set. */
export const ROBUSTNESS: [string, keyof import("./api").Robustness][] = [
  ["q_filter_m", "q_filter_m"], ["max_change_m", "max_change_per_trial_m"],
  ["deadband_n", "force_deadband_n"], ["soft_start_m", "soft_start_m"],
];

/**
 * The new-session form's inputs from a preset's scenario: its path's ends,
 * λ, the impedance and the desired force; the path's and the force's fields
 * empty where the preset's is not a two-point line or one constant (the
 * preset's own is kept then). Only what the scenario has.
 */
export function presetInputs(p: Preset): Record<string, string> {
  const sc = p.scenario;
  const out: Record<string, string> = {};
  const pts = sc.path?.points;
  if (pts) {
    // A longer path is not the form's to edit: its fields empty, it is kept.
    const [a, b] = pts.length === 2 ? pts.map((q) => q.map(String)) : [["", ""], ["", ""]];
    Object.assign(out, { x0: a[0], y0: a[1], x1: b[0], y1: b[1] });
  }
  if (sc.learning_rate_m_n !== undefined) out.learning_rate_m_n = String(sc.learning_rate_m_n);
  const imp = sc.impedance;
  if (imp?.mass_kg !== undefined) out.mass_kg = String(imp.mass_kg);
  if (imp?.damping_n_s_m !== undefined) out.damping_n_s_m = String(imp.damping_n_s_m);
  if (imp?.stiffness_n_m !== undefined) out.stiffness_n_m = String(imp.stiffness_n_m);
  if (sc.desired_force_n) {
    const fd = sc.desired_force_n;
    out.desired_force_n = fd.length === 1 && fd[0].kind === "constant" ? String(fd[0].value) : "";
  }
  const r = sc.robustness;
  if (r) for (const [input, key] of ROBUSTNESS) out[input] = r[key] == null ? "off" : String(r[key]);
  return out;
}

/**
 * The body of `POST /sessions` from the new-session form: the preset, and
 * as overrides of its scenario only the fields the operator changed from
 * what the preset filled in (`filled`, from `presetInputs`): an untouched
 * form creates the preset's experiment. No safety limits unless the
 * operator typed a force limit: the robot's kind sets them, a session may
 * only tighten them.
 */
export function newSessionBody(v: Read, filled: Record<string, string> = {}): SessionIn {
  const num = (n: string) => (v(n) === "" ? NaN : Number(v(n)));
  const changed = (n: string) => v(n).trim() !== "" && v(n).trim() !== (filled[n] ?? "").trim();
  const overrides: Record<string, unknown> = {};
  if (changed("learning_rate_m_n")) overrides.learning_rate_m_n = num("learning_rate_m_n");
  if (["mass_kg", "damping_n_s_m", "stiffness_n_m"].some(changed)) {
    overrides.impedance = { mass_kg: num("mass_kg"), damping_n_s_m: num("damping_n_s_m"), stiffness_n_m: num("stiffness_n_m") };
  }
  if (changed("desired_force_n")) overrides.desired_force_n = [{ kind: "constant", value: num("desired_force_n") }];
  const ends = ["x0", "y0", "x1", "y1"];
  if (ends.every((n) => v(n).trim() !== "") && ends.some(changed)) {
    overrides.path = { points: [[num("x0"), num("y0")], [num("x1"), num("y1")]] };
  }
  const robustness: Record<string, number | null> = {};
  for (const [input, key] of ROBUSTNESS) {
    if (changed(input)) robustness[key] = v(input).trim() === "off" ? null : num(input);
  }
  if (Object.keys(robustness).length > 0) overrides.robustness = robustness;
  const body: SessionIn = { name: v("name"), robot_id: Number(v("robot_id")), preset: v("preset") };
  if (Object.keys(overrides).length > 0) body.overrides = overrides;
  if (v("accept_threshold_n").trim() !== "") body.accept_threshold_n = num("accept_threshold_n");
  if (v("force_limit_n").trim() !== "") body.safety = { force_n: { value: num("force_limit_n") } };
  return body;
}

/** The query of `GET /accepted-paths/{id}/export` from the export form. */
export function exportQuery(v: Read): URLSearchParams {
  const q = new URLSearchParams({ format: v("format"), max_velocity_m_s: v("v"), max_acceleration_m_s2: v("a"), sample_period_s: v("dt") });
  if (v("j").trim() !== "") q.set("max_jerk_m_s3", v("j"));
  if (v("format") === "ros2-joint-trajectory" && v("arm") !== "") q.set("urdf_name", v("arm"));
  for (const k of ["x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad"]) if (v(k).trim() !== "") q.set(k, v(k));
  return q;
}

/** The file extension of each export format. */
export const EXPORT_EXTENSION: Record<string, string> = { json: "json", csv: "csv", "ros2-path": "yaml", urscript: "script", "ros2-joint-trajectory": "yaml" };
