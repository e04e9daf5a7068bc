// The rules of the fields a form sends, as the server's OpenAPI document
// states them (src/api-schemas.ts, generated from it): a field is named by
// its path in the request (`scenario.impedance.mass_kg`,
// `scenario.robustness.learning_lead_s`, `safety.force_n.value`), the same
// path the server names in its errors. No rule is written here twice.

import { SCHEMAS } from "./api-schemas";

/** The part of a JSON Schema the checks read. */
interface Schema {
  $ref?: string;
  type?: string | string[];
  properties?: Record<string, Schema>;
  items?: Schema;
  prefixItems?: Schema[];
  oneOf?: Schema[];
  minimum?: number;
  maximum?: number;
  exclusiveMinimum?: number;
  exclusiveMaximum?: number;
}

const schemas = SCHEMAS as Record<string, Schema>;

/**
 * What a form's field paths start from: a session's body, with its
 * document under `scenario` (a new session's, as the server names it) or
 * `overrides` (a change's), its limits under `safety`.
 */
const ROOT: Schema = {
  properties: {
    ...(schemas.SessionIn?.properties ?? {}),
    scenario: { $ref: "ScenarioConfig" },
    overrides: { $ref: "ScenarioConfig" },
    safety: { $ref: "SafetyConfig" },
  },
};

function resolve(s: Schema | undefined): Schema | undefined {
  let here = s;
  for (let depth = 0; here?.$ref && depth < 32; depth++) here = schemas[here.$ref.replace("#/components/schemas/", "")];
  return here;
}

/** The schema of `key` in `s`: its property, or that of the one alternative of `s` that has it. */
function property(s: Schema | undefined, key: string): Schema | undefined {
  const here = resolve(s);
  if (!here) return undefined;
  if (here.properties?.[key]) return here.properties[key];
  for (const alt of here.oneOf ?? []) {
    const found = property(alt, key);
    if (found) return found;
  }
  return undefined;
}

/** The schema of item `i` of the list `s` (or of its one list alternative). */
function item(s: Schema | undefined, i: number): Schema | undefined {
  const here = resolve(s);
  if (!here) return undefined;
  if (here.prefixItems?.[i]) return here.prefixItems[i];
  if (here.items) return here.items;
  for (const alt of here.oneOf ?? []) {
    const found = item(alt, i);
    if (found) return found;
  }
  return undefined;
}

/** The steps of a path: `a.b[2].c` → `a`, `b`, 2, `c`. */
export function steps(path: string): (string | number)[] {
  const out: (string | number)[] = [];
  for (const m of path.matchAll(/([^.[\]]+)|\[(\d+)\]/g)) out.push(m[2] !== undefined ? Number(m[2]) : m[1]);
  return out;
}

/** The schema of the field at `path`, or `undefined` where the document has none. */
export function schemaAt(path: string): Schema | undefined {
  let here: Schema | undefined = ROOT;
  for (const step of steps(path)) {
    here = typeof step === "number" ? item(here, step) : property(here, step);
    if (!here) return undefined;
  }
  return resolve(here);
}

/** A number's rule: its bounds, whether it may be `null` (off) and whether it is whole. */
export interface NumberRule {
  nullable: boolean;
  integer: boolean;
  minimum?: number;
  exclusiveMinimum?: number;
  maximum?: number;
  exclusiveMaximum?: number;
}

const types = (s: Schema): string[] => (Array.isArray(s.type) ? s.type : s.type ? [s.type] : []);

/** The rule of the number at `path`; `undefined` where the field is not a number. */
export function numberRule(path: string): NumberRule | undefined {
  const s = schemaAt(path);
  if (!s) return undefined;
  const alternatives = [s, ...(s.oneOf ?? []).map(resolve).filter((x): x is Schema => x !== undefined)];
  const number = alternatives.find((a) => types(a).some((t) => t === "number" || t === "integer"));
  if (!number) return undefined;
  return {
    nullable: alternatives.some((a) => types(a).includes("null")),
    integer: types(number).includes("integer"),
    minimum: number.minimum,
    exclusiveMinimum: number.exclusiveMinimum,
    maximum: number.maximum,
    exclusiveMaximum: number.exclusiveMaximum,
  };
}

/** What is wrong with `x` under `rule`, in words (`must be greater than 0`); `null`: nothing. */
export function outOfRule(x: number, rule: NumberRule): string | null {
  const { minimum: lo, maximum: hi, exclusiveMinimum: xlo, exclusiveMaximum: xhi } = rule;
  const range = lo !== undefined && hi !== undefined ? `must be a number from ${lo} to ${hi}` : null;
  if (!Number.isFinite(x)) return range ?? "needs a number";
  if (rule.integer && !Number.isInteger(x)) return "must be a whole number";
  const below = (lo !== undefined && x < lo) || (xlo !== undefined && x <= xlo);
  const above = (hi !== undefined && x > hi) || (xhi !== undefined && x >= xhi);
  if (range && (below || above)) return range;
  if (below) return xlo !== undefined ? `must be greater than ${xlo}` : lo === 0 ? "must be 0 or more" : `must be at least ${lo}`;
  if (above) return hi !== undefined ? `must be at most ${hi}` : `must be less than ${xhi}`;
  return null;
}

/**
 * The `kind` an object at `path` takes to have the field `key`: of the
 * alternatives the document allows there (`SpatialFunction`: constant,
 * linear, …), the one that has `key` (`value` → `constant`); `undefined`
 * where the object has no kind.
 */
export function kindFor(path: string, key: string): string | undefined {
  const s = schemaAt(path);
  const alternatives = s?.properties ? [s] : (s?.oneOf ?? []).map(resolve);
  for (const alt of alternatives) {
    if (!alt?.properties?.[key]) continue;
    const kind = resolve(alt.properties.kind) as { enum?: unknown[] } | undefined;
    return typeof kind?.enum?.[0] === "string" ? kind.enum[0] : undefined;
  }
  return undefined;
}
