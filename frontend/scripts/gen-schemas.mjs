// Writes src/api-schemas.ts from openapi.json: the schemas of what the
// forms send (a session's document, its limits, the bodies that carry
// them), reachable from the roots below, without their descriptions. The
// forms' checks read their rules from it (src/schema.ts): one definition of
// each rule, the server's.
import { readFileSync, writeFileSync } from "node:fs";

const ROOTS = ["SessionIn", "SessionPatch", "ScenarioConfig", "TeachingSession", "SafetyConfig"];
const doc = JSON.parse(readFileSync(new URL("../openapi.json", import.meta.url), "utf8"));
const all = doc.components.schemas;

/** A schema without what the checks do not read (its words, its examples). */
function strip(s) {
  if (Array.isArray(s)) return s.map(strip);
  if (s === null || typeof s !== "object") return s;
  const out = {};
  for (const [k, v] of Object.entries(s)) {
    if (k === "description" || k === "example" || k === "examples" || k === "title") continue;
    out[k] = k === "properties" ? Object.fromEntries(Object.entries(v).map(([p, ps]) => [p, strip(ps)])) : strip(v);
  }
  return out;
}

const kept = {};
const refs = (s, found) => {
  if (Array.isArray(s)) s.forEach((x) => refs(x, found));
  else if (s && typeof s === "object") {
    if (typeof s.$ref === "string") found.push(s.$ref.replace("#/components/schemas/", ""));
    Object.values(s).forEach((x) => refs(x, found));
  }
};
const todo = [...ROOTS];
while (todo.length > 0) {
  const name = todo.pop();
  if (kept[name] || !all[name]) continue;
  kept[name] = strip(all[name]);
  const found = [];
  refs(kept[name], found);
  todo.push(...found);
}
const missing = ROOTS.filter((r) => !all[r]);
if (missing.length > 0) throw new Error(`openapi.json has no schema ${missing.join(", ")}`);
const sorted = Object.fromEntries(Object.keys(kept).sort().map((k) => [k, kept[k]]));
writeFileSync(
  new URL("../src/api-schemas.ts", import.meta.url),
  `// Generated from openapi.json by scripts/gen-schemas.mjs (\`npm run gen:api\`): do not edit.\n` +
    `export const SCHEMAS: Record<string, unknown> = ${JSON.stringify(sorted)};\n`,
);
