// Browser test of the library and the audit pages on a fleet: two cells'
// servers on one PostgreSQL (the test command runs the browser tests with
// a throwaway one, SILC_PG_URL); a path accepted at cell A is found from
// cell B's page, opened and exported there, and the audit lists it with
// the person's name.
//
//   bash scripts/pg.sh frontend/node_modules/.bin/playwright test -c frontend/playwright.config.mjs library

import { test } from "@playwright/test";
import { spawnSync } from "node:child_process";
import { mkdirSync } from "node:fs";
import { join } from "node:path";
import assert from "node:assert/strict";
import { bin, sharedPage, shots, startServer } from "./harness.mjs";

test.describe.configure({ mode: "serial" });
mkdirSync(shots, { recursive: true });

const pg = process.env.SILC_PG_URL;
const db = pg && `${pg.replace(/\/$/, "")}/silc_library_${process.pid}`;
let cellA, cellB, a, b, page, token;

const shared = sharedPage(test);

function user(args, input = "") {
  const out = spawnSync(bin, ["user", ...args, "--db", db], { input, encoding: "utf8" });
  assert.equal(out.status, 0, out.stderr);
  return out.stdout.trim();
}

async function call(addr, method, path, body) {
  const res = await fetch(`${addr}/api/v1${path}`, {
    method,
    headers: { "Content-Type": "application/json", Authorization: `Bearer ${token}` },
    body: body && JSON.stringify(body),
  });
  return { status: res.status, body: await res.json().catch(() => null) };
}

test.beforeAll(async () => {
  test.skip(!pg, "no SILC_PG_URL: run it through scripts/pg.sh (the test command does)");
  user(["add", "erin", "--role", "engineer"], "erin's password\n");
  token = user(["token", "erin"]);
  cellA = startServer("127.0.0.1:0", ["--db", db, "--cell", "cell-a", "--sim-time-scale", "max", "--ui", "frontend/dist"]);
  cellB = startServer("127.0.0.1:0", ["--db", db, "--cell", "cell-b", "--sim-time-scale", "max", "--ui", "frontend/dist"]);
  [a, b] = await Promise.all([cellA.ready, cellB.ready]);
  // At cell A: a session on its robot, a trial, the path accepted.
  const robots = (await call(a, "GET", "/robots")).body;
  const robot = robots.find((r) => r.name === "cell-a/sim");
  const s = await call(a, "POST", "/sessions", { name: "door seal", robot_id: robot.id, preset: "surface-fd0" });
  assert.equal(s.status, 201);
  assert.equal((await call(a, "POST", `/sessions/${s.body.id}/trials`, {})).status, 202);
  for (let i = 0; i < 300; i++) {
    const t = await call(a, "GET", `/sessions/${s.body.id}/trials/1`);
    if (t.body.status !== "running") break;
    await new Promise((r) => setTimeout(r, 100));
  }
  const accepted = await call(a, "POST", `/sessions/${s.body.id}/accept`, { name: "glue bead" });
  assert.equal(accepted.status, 201, JSON.stringify(accepted.body));
});

test.afterAll(async () => {
  await page?.close();
  cellA?.child.kill();
  cellB?.child.kill();
});

test("the library at cell B finds the path accepted at cell A", async ({ browser }) => {
  page = await shared.open(browser, { viewport: { width: 1280, height: 800 } });
  await page.goto(`${b}/?view=library`);
  const dialog = page.locator("#login-dialog");
  await dialog.waitFor({ state: "visible", timeout: 15000 });
  await dialog.getByLabel("Name").fill("erin");
  await dialog.getByLabel("Password").fill("erin's password");
  await dialog.getByRole("button", { name: "Log in" }).click();
  await dialog.waitFor({ state: "detached" });
  const form = page.locator("#library-form");
  await form.getByLabel("name").fill("GLUE");
  await form.getByLabel("cell").fill("cell-a");
  await form.getByRole("button", { name: "Search" }).click();
  const row = page.locator("#library-table tbody tr");
  await row.first().waitFor();
  assert.equal(await row.count(), 1);
  const text = await row.first().textContent();
  assert.match(text, /“glue bead” v1/);
  assert.match(text, /door seal/);
  assert.match(text, /cell-a\/sim/);
  // The filters are in the URL, to send on.
  assert.match(page.url(), /view=library&q=GLUE&cell=cell-a/);
  await page.screenshot({ path: join(shots, "library.png") });
});

test("exported from there; its session opens with its trials", async () => {
  const row = page.locator("#library-table tbody tr").first();
  // The formats are the session page's export form's, a joint trajectory too.
  const offered = await row.getByLabel(/Export format/).locator("option").evaluateAll((os) => os.map((o) => o.value));
  const form = await page.locator('#export-form select[name="format"] option').evaluateAll((os) => os.map((o) => o.value));
  assert.deepEqual(offered, form);
  assert.ok(offered.includes("ros2-joint-trajectory"), offered.join(", "));
  await row.getByLabel(/Export format/).selectOption("csv");
  const [download] = await Promise.all([page.waitForEvent("download"), row.getByRole("button", { name: "Download" }).click()]);
  assert.match(download.suggestedFilename(), /-v1\.csv$/);
  await row.getByRole("link", { name: "door seal" }).click();
  await page.waitForFunction(() => document.querySelector("#history li")?.textContent?.includes("#1"), null, { timeout: 15000 });
  assert.match(await page.locator("#history").textContent(), /accepted path v1 “glue bead”/);
});

test("the audit lists it with the person's name, linking to the session", async () => {
  await page.goto(`${b}/?view=audit&person=erin`);
  const rows = page.locator("#audit-table tbody tr");
  await rows.first().waitFor();
  const all = await rows.allTextContents();
  const accept = all.find((t) => t.includes("accepted path v1"));
  assert.ok(accept, all.join("\n"));
  assert.match(accept, /erin/);
  assert.match(accept, /door seal/);
  assert.match(accept, /cell-a/);
  assert.ok(all.every((t) => t.includes("erin")), "only erin's");
  await page.screenshot({ path: join(shots, "audit.png") });
  await page.locator("#audit-form").getByLabel("what").selectOption("trial_started");
  await page.locator("#audit-form").getByRole("button", { name: "Show" }).click();
  await page.waitForFunction(() => [...document.querySelectorAll("#audit-table tbody tr")].every((r) => r.textContent.includes("started trial")));
});

test("an audit longer than a page shows its older events on Show older", async () => {
  // 110 renames of one session: more than a page (100) of its events.
  const s = await call(a, "POST", "/sessions", { name: "renamed often", robot_id: 1, preset: "surface-fd0" });
  assert.equal(s.status, 201, JSON.stringify(s.body));
  for (let k = 0; k < 110; k++) assert.equal((await call(a, "PATCH", `/sessions/${s.body.id}`, { name: `renamed ${k}` })).status, 200);
  const every = (await call(b, "GET", "/events?limit=1000")).body.map((e) => e.id);
  assert.ok(every.length > 110 && every.length < 200, `${every.length} events`);
  await page.goto(`${b}/?view=audit`);
  const rows = page.locator("#audit-table tbody tr");
  await page.waitForFunction(() => document.querySelectorAll("#audit-table tbody tr").length === 100);
  assert.match(await page.locator("#audit-count").textContent(), /100 event\(s\), newest first; there may be older ones/);
  await page.getByRole("button", { name: "Show older" }).click();
  await page.waitForFunction((n) => document.querySelectorAll("#audit-table tbody tr").length === n, every.length);
  assert.ok(await page.getByRole("button", { name: "Show older" }).isHidden(), "nothing older");
  const ids = await rows.evaluateAll((trs) => trs.map((tr) => Number(tr.dataset.event)));
  assert.deepEqual(ids, every, "every event once, newest first");
  await page.screenshot({ path: join(shots, "audit-older.png") });
});
