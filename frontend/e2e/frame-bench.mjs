// The UI's frame time in Debian's chromium: 20 trial paths of 5 000 points
// and a 1 kHz live stream (see `frameBench` in src/frame.ts). Prints the
// 95th percentile. Needs a server serving the build:
//
//   node frontend/e2e/frame-bench.mjs [http://127.0.0.1:8080]

import { chromium } from "playwright-core";
import { spawn } from "node:child_process";
import { existsSync, mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { createInterface } from "node:readline";

let addr = process.argv[2];
let server;
const dir = mkdtempSync(join(tmpdir(), "silc-bench-"));
if (!addr) {
  server = spawn(process.env.SILC_BIN ?? (existsSync("target/release/silc") ? "target/release/silc" : "target/debug/silc"), ["serve", "--addr", "127.0.0.1:0", "--db", join(dir, "b.db"), "--ui", "frontend/dist"], { stdio: ["ignore", "ignore", "pipe"] });
  addr = await new Promise((resolve) => {
    createInterface({ input: server.stderr }).on("line", (l) => {
      const m = l.match(/silc listening on (http:\/\/\S+)/);
      if (m) resolve(m[1]);
    });
  });
}
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
  headless: true,
  args: ["--no-sandbox", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage"],
});
try {
  const page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
  await page.goto(`${addr}/?bench`);
  const { intervals, work, sent, charted } = await page.evaluate(() => window.silcFrameBench(8));
  const q = (xs, p) => [...xs].sort((a, b) => a - b)[Math.min(xs.length - 1, Math.floor(p * xs.length))];
  const f = (xs) => `p50 ${q(xs, 0.5).toFixed(1)} ms, p95 ${q(xs, 0.95).toFixed(1)} ms, max ${q(xs, 1).toFixed(1)} ms`;
  console.log(`20 paths × 5 000 points and a 1 kHz stream, ${intervals.length} frames:`);
  console.log(`  frame interval (vsync-bound): ${f(intervals)}`);
  console.log(`  drawing per frame: ${f(work)}`);
  console.log(`  samples sent ${sent}, in the charts' data ${charted}${sent === charted ? " (none dropped)" : " — SAMPLES DROPPED"}`);
  if (sent !== charted) process.exitCode = 1;
} finally {
  await browser.close();
  server?.kill();
  rmSync(dir, { recursive: true, force: true });
}
