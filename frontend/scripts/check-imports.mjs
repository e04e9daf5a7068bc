// Fails on an import cycle among the UI's modules (src/*.ts, tests left
// out) and prints each module's layer: 1 imports nothing of ours, main.ts
// comes last.
//
//   node scripts/check-imports.mjs [src]

import { readdirSync, readFileSync } from "node:fs";

const dir = process.argv[2] ?? "src";
const mods = readdirSync(dir).filter((f) => f.endsWith(".ts") && !f.endsWith(".test.ts")).map((f) => f.slice(0, -3));
const imports = /(?:import|export)\s[^;]*?from\s+"\.\/([\w.-]+)"|import\(\s*"\.\/([\w.-]+)"\s*\)/g;
const deps = Object.fromEntries(
  mods.map((m) => [m, [...new Set([...readFileSync(`${dir}/${m}.ts`, "utf8").matchAll(imports)].map((x) => (x[1] ?? x[2]).replace(/\.ts$/, "")))]]),
);
const layer = {};
const open = [];
let cycles = 0;
function visit(m) {
  if (layer[m] !== undefined) return layer[m];
  if (open.includes(m)) {
    console.error(`import cycle: ${[...open.slice(open.indexOf(m)), m].join(" → ")}`);
    cycles++;
    return 0;
  }
  open.push(m);
  const l = 1 + Math.max(0, ...(deps[m] ?? []).filter((d) => deps[d]).map(visit));
  open.pop();
  return (layer[m] = l);
}
mods.forEach(visit);
if (process.env.VERBOSE) for (const m of [...mods].sort((a, b) => layer[a] - layer[b] || a.localeCompare(b))) console.log(`${layer[m]} ${m} ← ${deps[m].join(", ")}`);
if (cycles) process.exit(1);
console.log(`imports: ${mods.length} modules, no cycles`);
