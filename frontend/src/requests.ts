// What the forms send and how the server's answers map back onto them: pure
// logic, unit-tested in logic.test.ts.

import type { JointTiming, Preset, Scenario, SessionIn, SessionPatch } from "./api";
import { bodyOf, inputsFrom, type Fields, type Read } from "./document";
import { numberRule, outOfRule } from "./schema";
import { unsetMeaning } from "./unset";

export type { Fields, Read } from "./document";


/** A form's `data-field`s: input name → request field. */
export function formFields(form: HTMLFormElement): Fields {
  const out: Fields = {};
  form.querySelectorAll<HTMLInputElement>("input[data-field], select[data-field]").forEach((e) => {
    if (e.name && e.dataset.field) out[e.name] = e.dataset.field;
  });
  return out;
}

/** A field as the forms name it: a change's `overrides.…` is the document's `scenario.…`. */
const asDocument = (field: string): string => field.replace(/^overrides(?=[.[]|$)/, "scenario");

/** Whether `path` is `within` or a field inside it (`a.b` is within `a`, `a[0]` too). */
const isWithin = (path: string, within: string): boolean =>
  path === within || path.startsWith(`${within}.`) || path.startsWith(`${within}[`);

/**
 * The form input a server field names (`scenario.learning_rate_m_n` → λ):
 * the input that sets it, or the one that sets the nearest field around it
 * (`scenario.impedance.mass_kg[…]` → m), or the first inside it
 * (`scenario.path` → start x).
 */
export function inputFor(field: string, fields: Fields): string | null {
  const f = asDocument(field);
  const entries = Object.entries(fields);
  const around = entries.filter(([, path]) => isWithin(f, path)).sort((a, b) => b[1].length - a[1].length);
  if (around.length > 0) return around[0][0];
  return entries.find(([, path]) => isWithin(path, f))?.[0] ?? null;
}

/**
 * The new-session form's inputs from a preset's scenario (what its fields
 * hold); the path's and the force's empty where the preset's is not a
 * two-point line or one constant (the preset's own is kept then). Only
 * what the scenario has.
 */
export function presetInputs(p: Preset, fields: Fields): Record<string, string> {
  return inputsFrom({ scenario: p.scenario }, fields);
}

/** The inputs of `fields` that set the session's document (`scenario.…`), and the others. */
function byDocument(fields: Fields): [Fields, Fields] {
  const entries = Object.entries(fields);
  const inDoc = (p: string) => p === "scenario" || p.startsWith("scenario.") || p.startsWith("scenario[");
  return [Object.fromEntries(entries.filter(([, p]) => inDoc(p))), Object.fromEntries(entries.filter(([, p]) => !inDoc(p)))];
}

/**
 * The body of `POST /sessions` from the new-session form: the preset, and
 * as overrides of its scenario only the fields the operator changed from
 * what the preset filled in (`filled`, from `presetInputs`; an empty input
 * keeps the preset's): an untouched form creates the preset's experiment.
 * The fields beside the document (the accept threshold, a force limit) as
 * given; no safety limits unless the operator typed one: the robot's kind
 * sets them, a session may only tighten them.
 */
export function newSessionBody(v: Read, fields: Fields, filled: Record<string, string> = {}): SessionIn {
  const [doc, others] = byDocument(fields);
  const changed = (n: string) => v(n).trim() !== "" && v(n).trim() !== (filled[n] ?? "").trim();
  const { scenario } = bodyOf(v, doc, changed);
  const body: SessionIn = { name: v("name"), robot_id: Number(v("robot_id")), preset: v("preset") };
  if (scenario) body.overrides = scenario as Record<string, unknown>;
  return { ...body, ...bodyOf(v, others, (n) => v(n).trim() !== "") };
}

/** The query of `GET /accepted-paths/{id}/export` from the export form. */
export function exportQuery(v: Read): URLSearchParams {
  const q = new URLSearchParams({ format: v("format"), max_velocity_m_s: v("v"), max_acceleration_m_s2: v("a"), sample_period_s: v("dt") });
  if (v("j").trim() !== "") q.set("max_jerk_m_s3", v("j"));
  // The arm goes with a joint trajectory, and with URScript (solved with it,
  // on the same branch); the built-in two-link arm is the joint export's own.
  if (EXPORT_FIELDS[v("format")]?.includes("arm") && v("arm") !== "") {
    q.set("urdf_name", v("arm"));
    if (v("end").trim() !== "") q.set("end_joint", v("end").trim());
    if (v("orientation") !== "") q.set("orientation", v("orientation"));
    setTilt(q, v);
  }
  for (const k of ["x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad"]) if (v(k).trim() !== "") q.set(k, v(k));
  return q;
}

/** The tilt tolerance, where the tool is along the normal and one is typed. */
function setTilt(q: URLSearchParams, v: Read): void {
  if (v("orientation") === "normal" && v("tilt").trim() !== "") q.set("tilt_tolerance_deg", v("tilt").trim());
}

/**
 * The export form's fields each format uses: the others are shown off
 * (disabled, and the form says which it takes). The frame places every
 * format; an arm solves a joint trajectory, and URScript for a UR arm.
 */
export const EXPORT_FIELDS: Record<string, string[]> = {
  json: ["v", "a", "j", "dt", "frame"],
  csv: ["v", "a", "j", "dt", "frame"],
  "ros2-path": ["v", "a", "j", "dt", "frame"],
  urscript: ["arm", "end", "orientation", "tilt", "v", "a", "j", "dt", "frame"],
  "ros2-joint-trajectory": ["arm", "end", "orientation", "tilt", "v", "a", "j", "dt", "frame"],
};

/** The reach query of the export form: the accepted path, the frame and the tool (`v` reads a field). */
export function reachQuery(v: Read, acceptedPath: number): URLSearchParams {
  const q = new URLSearchParams({ accepted_path: String(acceptedPath) });
  for (const k of ["x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad"]) if (v(k).trim() !== "") q.set(k, v(k).trim());
  if (v("end").trim() !== "") q.set("end_joint", v("end").trim());
  if (v("orientation") !== "") q.set("orientation", v("orientation"));
  setTilt(q, v);
  return q;
}

/** A reach answer in words: how much of the path, and how close to a joint's limit. */
export function describeReach(r: { share: number; reachable: number; samples: number; first_unreachable_s_m?: number | null; margin_rad?: number | null; limiting_joint?: string | null; max_tilt_deg?: number | null; max_tilt_at_s_m?: number | null }): string {
  if (r.share >= 1) {
    const margin = r.margin_rad != null ? `, ${r.margin_rad.toFixed(2)} rad from the nearest joint limit${r.limiting_joint ? ` (${r.limiting_joint})` : ""}` : "";
    const tilt = r.max_tilt_deg != null && r.max_tilt_deg > 0.005 && r.max_tilt_at_s_m != null ? `, the tool leaning up to ${r.max_tilt_deg.toFixed(1)}° from the normal (at s = ${r.max_tilt_at_s_m.toFixed(3)} m)` : "";
    return `reach: all of the path${margin}${tilt}`;
  }
  const first = r.first_unreachable_s_m != null ? `; the first point out at s = ${r.first_unreachable_s_m.toFixed(3)} m` : "";
  return `reach: ${Math.floor(r.share * 100)} % of the path (${r.reachable} of ${r.samples} points)${first}`;
}

/**
 * How a joint export holds the arm's joint limits, in words: kept as the
 * Cartesian plan, or re-timed in joint space (slowed where a joint would
 * pass a limit), the joint that comes closest and where. `header`: the
 * export's `x-silc-joint-timing` (JSON); none for other formats.
 */
export function describeJointTiming(header: string | null): string {
  if (!header) return "";
  let t: JointTiming;
  try {
    t = JSON.parse(header) as JointTiming;
  } catch {
    return "";
  }
  const pct = (x: number) => `${Math.round(100 * x)} %`;
  const peak = Math.max(t.peak_velocity_share, t.peak_acceleration_share);
  const how = t.retimed ? "re-timed for the joints' limits" : "the joints within their limits as planned";
  const slowed =
    t.retimed && t.least_speed_share != null && t.least_speed_share < 1 && t.slowest_at_s_m != null
      ? `, slowed to ${pct(t.least_speed_share)} of the planned speed at s = ${t.slowest_at_s_m.toFixed(3)} m`
      : "";
  const tilt = t.tilt && t.tilt.tilted_samples > 0 ? `; the tool leaning from the normal at ${t.tilt.tilted_samples} of ${t.tilt.samples} points, up to ${t.tilt.max_deg.toFixed(1)}° at s = ${t.tilt.at_s_m.toFixed(3)} m` : "";
  return `${how}: ${t.limiting_joint} at ${pct(peak)} of its ${t.limit} limit at s = ${t.at_s_m.toFixed(3)} m${slowed}${tilt}; ${t.duration_s.toFixed(2)} s`;
}

/** What a format's export uses, in words, for the form. */
export function exportUses(format: string, arm: string): string {
  const uses = EXPORT_FIELDS[format] ?? [];
  const parts = ["the limits (v, a, j, period)", "the target frame"];
  if (uses.includes("arm")) {
    parts.push(format === "urscript" ? (arm ? `the arm ${arm} (solved on one branch; a UR arm)` : "an arm if one is chosen (else the controller solves it)") : arm ? `the arm ${arm}, its end and tool` : "the built-in two-link arm");
  }
  return `${format === "urscript" ? "URScript" : format} uses ${parts.join(", ")}`;
}

/** The file extension of each export format. */
export const EXPORT_EXTENSION: Record<string, string> = { json: "json", csv: "csv", "ros2-path": "yaml", urscript: "script", "ros2-joint-trajectory": "yaml" };

// --- plain-language errors and checks before sending ---

/**
 * The words an operator reads for each field: the page's own labels, by
 * the request field an input sets (`data-field`) and by the input's name
 * (see `pageLabels`); set once when the page starts (`setLabels`).
 */
export interface Labels {
  byField: Record<string, string>;
  byName: Record<string, string>;
}

let labels: Labels = { byField: {}, byName: {} };

/** The labels `fieldLabel` reads from now on. */
export function setLabels(l: Labels): void {
  labels = l;
}

/** The page's labels: each input's or select's `<label>` text (without the control's own). */
export function pageLabels(root: ParentNode): Labels {
  const out: Labels = { byField: {}, byName: {} };
  root.querySelectorAll("label").forEach((label) => {
    const control = label.querySelector<HTMLInputElement>("input[name], select[name]");
    if (!control) return;
    const text = [...label.childNodes].filter((n) => n.nodeType === 3).map((n) => n.textContent ?? "").join(" ").replace(/\s+/g, " ").trim();
    if (text === "") return;
    out.byName[control.name] ??= text;
    if (control.dataset.field) out.byField[control.dataset.field] = text;
  });
  return out;
}

/**
 * The label of a field a server or a check names: the page's label of the
 * input that sets it or the nearest field around it
 * (`overrides.impedance.mass_kg` → `m (kg)`; a change's
 * `robustness.force_deadband_n` → `deadband (N)`), or of the input of that
 * name (`y0` → `start y`); else the field's own name in words.
 */
export function fieldLabel(field: string): string {
  const f = asDocument(field);
  for (const path of [f, `scenario.${f}`]) {
    const around = Object.keys(labels.byField).filter((k) => isWithin(path, k)).sort((a, b) => b.length - a.length);
    if (around.length > 0) return labels.byField[around[0]];
  }
  const last = f.split(".").pop()?.replace(/\[\d+\]/g, "") ?? f;
  return labels.byName[last] ?? last.replace(/_/g, " ");
}

/**
 * A name for a new session that no other has: the preset and the time
 * (`teach-one-obstacle 14:05`), numbered on where that is taken too.
 */
export function proposeName(preset: string, taken: Iterable<string>, now: Date): string {
  const names = new Set(taken);
  const hh = String(now.getHours()).padStart(2, "0");
  const mm = String(now.getMinutes()).padStart(2, "0");
  const base = `${preset || "session"} ${hh}:${mm}`;
  if (!names.has(base)) return base;
  for (let k = 2; ; k++) if (!names.has(`${base} (${k})`)) return `${base} (${k})`;
}

/** A value of changed field `field` as read: numbers short, `off` for none (or what none means there), anything long summarised. */
function changedValue(field: string, v: unknown): string {
  if (v === null || v === undefined) return unsetMeaning(field)?.words ?? "off";
  if (typeof v === "number") return String(Number(v.toPrecision(4)));
  if (typeof v === "boolean" || typeof v === "string") return String(v);
  const text = JSON.stringify(v);
  return text.length <= 24 ? text : Array.isArray(v) ? `${v.length} values` : "…";
}

/**
 * A change of parameters in words, every field old → new: `λ (m/N) 0.08 →
 * 0.12, deadband (N) off → 0.3`; the changed parts only where the server
 * listed no fields (changes stored before it did).
 */
/** Who made a change, in words, where it was not a person's own edit ("" where it was). */
export function changedBy(by: { tuning?: { trial: number }; tuner?: { trial: number } } | undefined): string {
  if (by?.tuner) return `the tuner, from trial ${by.tuner.trial}`;
  if (by?.tuning) return `the tuning from trial ${by.tuning.trial}, applied`;
  return "";
}

export function describeFields(fields: { field: string; from: unknown; to: unknown }[] | undefined, changed: string[] = []): string {
  if (!fields || fields.length === 0) return `changed ${changed.join(", ") || "nothing"}`;
  return fields.map((f) => `${fieldLabel(f.field)} ${changedValue(f.field, f.from)} → ${changedValue(f.field, f.to)}`).join(", ");
}

/**
 * A server's message in plain words: `learning_rate_m_n = -1 is out of
 * range: must be > 0` → `λ (m/N) must be greater than 0 (it was -1)`; a
 * serde message (`invalid type: null, expected f64 at line 1 column 85`) →
 * `λ (m/N) needs a number`. Unknown messages pass through, without the
 * parser's line and column.
 */
export function plainMessage(message: string, field: string | null): string {
  const label = field ? fieldLabel(field) : null;
  const range = message.match(/^(?:[\w.]+ = )?(\S+) is out of range: must be (.+)$/);
  if (range) {
    const bound = range[2].replace(/^> /, "greater than ").replace(/^>= /, "at least ").replace(/^< /, "less than ").replace(/^<= /, "at most ");
    return `${label ?? "the value"} must be ${bound} (it was ${range[1]})`;
  }
  if (/^invalid type: (null|string|.*), expected (f64|f32|a number|i64|u64|u32|usize)/.test(message)) return `${label ?? "a field"} needs a number`;
  const clean = message.replace(/ at line \d+ column \d+$/, "");
  return label && !clean.toLowerCase().includes(label.toLowerCase()) ? `${label}: ${clean}` : clean;
}

/**
 * The errors of a form before it is sent, every one at once: input name →
 * plain message; empty: nothing wrong. Each input is checked by the rule
 * the OpenAPI document states for the field it sets (`fields`): a number,
 * its bounds, `off` (or empty) where the field may be `null`. An empty
 * input is also taken where `mayBeEmpty` says so (the preset's own value
 * is kept, the robot's limit applies).
 */
export function checkInputs(v: Read, fields: Fields, mayBeEmpty: (input: string) => boolean = () => false): Record<string, string> {
  const errors: Record<string, string> = {};
  for (const [name, path] of Object.entries(fields)) {
    const rule = numberRule(path);
    if (!rule) continue;
    const raw = v(name).trim();
    const label = fieldLabel(name);
    const off = rule.nullable ? ", or off" : "";
    if (raw === "" && (rule.nullable || mayBeEmpty(name))) continue;
    if (raw === "off" && rule.nullable) continue;
    const wrong = raw === "" ? "needs a number" : outOfRule(Number(raw), rule);
    if (wrong) errors[name] = `${label} ${wrong}${off}`;
  }
  return errors;
}

/** The parameters form's inputs from a session (the desired force empty when it is not one constant). */
export function paramInputs(s: { scenario: Scenario; accept_threshold_n: number }, fields: Fields): Record<string, string> {
  return inputsFrom(s, fields);
}

/**
 * The body of `PATCH /sessions/{id}` from the parameters form: only what
 * differs from `was` (`paramInputs` of the session shown), each at its
 * field (the server merges them into the session's document). Null:
 * nothing changed.
 */
export function paramsPatch(v: Read, was: Record<string, string>, fields: Fields): SessionPatch | null {
  const changed = (n: string) => v(n).trim() !== (was[n] ?? "").trim();
  const { scenario, ...rest } = bodyOf(v, fields, changed);
  const body: SessionPatch = { ...rest };
  if (scenario) body.overrides = scenario as Record<string, unknown>;
  return Object.keys(body).length > 0 ? body : null;
}

// --- the export ---

/**
 * The file name of an export: the session, the version and what it holds,
 * so that the two ROS 2 files differ (`silc-session1-v1-path.yaml`,
 * `silc-session1-v1-joints.yaml`).
 */
export function exportFileName(session: number, version: number, format: string, arm = ""): string {
  const what: Record<string, string> = { "ros2-path": "-path", "ros2-joint-trajectory": "-joints", urscript: "-urscript" };
  // The arm a file was solved for is in its name: two arms' files never share one.
  const safe = arm.replace(/[^A-Za-z0-9_-]+/g, "-").replace(/^-+|-+$/g, "");
  const forArm = safe && (format === "ros2-joint-trajectory" || format === "urscript") ? `-${safe}` : "";
  return `silc-session${session}-v${version}${what[format] ?? ""}${forArm}.${EXPORT_EXTENSION[format] ?? "txt"}`;
}

/** What an export's refusal says of unreachable points: how many, and the first `s` (m). */
export function unreachable(message: string): { count: number; firstS: number } | null {
  const m = message.match(/(\d+) point\(s\)[^]*?the first at s = ([\d.eE+-]+) m/);
  return m ? { count: Number(m[1]), firstS: Number(m[2]) } : null;
}
