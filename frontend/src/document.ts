// A form's inputs and the request they make, by the request field each
// input sets (its `data-field`, a path as the server names it:
// `scenario.impedance.mass_kg`, `scenario.path.points[1][0]`): the inputs
// filled from a document, the body built from the inputs changed. No
// field is named here; the paths are the page's, the rules the document's.

import { kindFor, numberRule, steps } from "./schema";
import { unsetMeaning } from "./unset";

/** A form's inputs by name and the request field each sets. */
export type Fields = Record<string, string>;
/** A form's value by input name. */
export type Read = (name: string) => string;

/** The value at `path` in `root`, or `undefined`. */
export function valueAt(root: unknown, path: string): unknown {
  let here = root;
  for (const step of steps(path)) {
    if (here === null || typeof here !== "object") return undefined;
    here = (here as Record<string | number, unknown>)[step];
  }
  return here;
}

/** `root` with `value` at `path`, the objects and lists on the way made. */
export function setAt(root: Record<string, unknown>, path: string, value: unknown): void {
  const s = steps(path);
  let here: Record<string | number, unknown> = root;
  s.forEach((step, i) => {
    if (i === s.length - 1) {
      here[step] = value;
      return;
    }
    if (here[step] === null || typeof here[step] !== "object") here[step] = typeof s[i + 1] === "number" ? [] : {};
    here = here[step] as Record<string | number, unknown>;
  });
}

/** The list a field is inside of (`scenario.path.points[1][0]` → `scenario.path.points`), or `null`. */
export function listOf(path: string): string | null {
  const i = path.indexOf("[");
  return i < 0 ? null : path.slice(0, i);
}

/** The item of its list a field is in (`…points[1][0]` → 1). */
const itemOf = (path: string): number => Number(path.slice(path.indexOf("[") + 1, path.indexOf("]")));

/** Of `fields`, those in the list `list`. */
const inList = (fields: Fields, list: string): [string, string][] => Object.entries(fields).filter(([, p]) => listOf(p) === list);

/**
 * The inputs from a document (`root`: the request's shape, `{scenario: …}`):
 * each number at its field, `off` for a field that may be `null` and is
 * (or is absent where its object is given). A list the form edits whole
 * (a path's two ends, one constant force) fills its inputs only where it
 * has exactly the items they name, each of their shape: otherwise they
 * stay empty, and the document's own list is kept.
 */
export function inputsFrom(root: unknown, fields: Fields): Record<string, string> {
  const out: Record<string, string> = {};
  for (const [input, path] of Object.entries(fields)) {
    const list = listOf(path);
    if (list) {
      const items = valueAt(root, list);
      if (items === undefined) continue;
      const named = new Set(inList(fields, list).map(([, p]) => itemOf(p)));
      if (!Array.isArray(items) || items.length !== named.size) {
        out[input] = "";
        continue;
      }
    }
    const value = valueAt(root, path);
    const parent = path.replace(/(\.[^.[\]]+|\[\d+\])$/, "");
    if (typeof value === "number") out[input] = String(value);
    else if (value == null && numberRule(path)?.nullable && valueAt(root, parent) != null) out[input] = unset(path);
    else if (list) out[input] = "";
  }
  return out;
}

/** How an input shows a field's `null`: `off`, or what it means where that is a number ([`unsetMeaning`]). */
function unset(path: string): string {
  const means = unsetMeaning(path);
  return means === undefined ? "off" : String(means.value);
}

/** An input's value as its field takes it: a number, or `null` for `off` (or empty) where the field may be `null`; where `null` means a number, `off` is 0. */
function valueOf(raw: string, path: string): number | null {
  const r = raw.trim();
  if (r === "off" && unsetMeaning(path) !== undefined) return 0;
  return (r === "off" || r === "") && numberRule(path)?.nullable ? null : r === "" ? NaN : Number(r);
}

/**
 * The body of a request from the inputs `changed` says changed: each at
 * its field. A list the form edits whole is sent whole when any of its
 * inputs changed and all are given (a path's two ends, a constant force
 * with its `kind`, as the document's alternatives say).
 */
export function bodyOf(v: Read, fields: Fields, changed: (input: string) => boolean): Record<string, unknown> {
  const out: Record<string, unknown> = {};
  const lists = new Set<string>();
  for (const [input, path] of Object.entries(fields)) {
    if (!changed(input)) continue;
    const list = listOf(path);
    if (list) lists.add(list);
    else setAt(out, path, valueOf(v(input), path));
  }
  for (const list of lists) {
    const members = inList(fields, list);
    if (members.some(([input]) => v(input).trim() === "")) continue;
    const whole: Record<string, unknown> = {};
    for (const [input, path] of members) setAt(whole, path, valueOf(v(input), path));
    const items = valueAt(whole, list) as unknown[];
    items.forEach((item, i) => {
      if (item === null || typeof item !== "object" || Array.isArray(item)) return;
      const kind = kindFor(`${list}[${i}]`, Object.keys(item)[0]);
      if (kind) items[i] = { kind, ...item };
    });
    setAt(out, list, items);
  }
  return out;
}
