// Browser test of the tuner (advise): after the first trial on a robot the
// session's parameters were not chosen for (20 ms late, an 8 Hz
// controller; the paper's soft damping and a high λ), the page shows the
// identified robot (its position measured and modelled) and the
// recommended parameters beside the current ones; Apply changes them, in
// the change history, and Undo takes them back.
//
//   frontend/node_modules/.bin/playwright test -c frontend/playwright.config.mjs tuner

import { test } from "@playwright/test";
import { mkdtempSync, mkdirSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import assert from "node:assert/strict";
import { sharedPage, shots, startServer } from "./harness.mjs";

test.describe.configure({ mode: "serial" });
mkdirSync(shots, { recursive: true });

let dir, server, addr, page, id;
const shared = sharedPage(test);
const api = async (method, path, body) => {
  const r = await fetch(`${addr}/api/v1${path}`, { method, headers: { "Content-Type": "application/json" }, body: body && JSON.stringify(body) });
  return { status: r.status, body: await r.json().catch(() => null) };
};

test.beforeAll(async ({ browser }) => {
  dir = mkdtempSync(join(tmpdir(), "silc-tuner-"));
  server = startServer("127.0.0.1:0", ["--db", join(dir, "silc.db"), "--sim-time-scale", "max", "--ui", "frontend/dist"]);
  addr = await server.ready;
  const robots = (await api("GET", "/robots")).body;
  const robot = robots.find((r) => r.kind === "sim").id;
  const created = await api("POST", "/sessions", {
    name: "a new robot", robot_id: robot, preset: "teach-realistic",
    overrides: { learning_rate_m_n: 0.2, impedance: { damping_n_s_m: 6 } },
  });
  assert.equal(created.status, 201, JSON.stringify(created.body));
  id = created.body.id;
  page = await shared.open(browser, { viewport: { width: 1280, height: 800 } });
  await page.goto(`${addr}/?session=${id}`);
});

test.afterAll(async () => {
  await page?.close();
  server?.child.kill();
  if (dir) rmSync(dir, { recursive: true, force: true });
});

test("before a trial the tuner says what it will do", async () => {
  await page.waitForFunction(() => document.body.dataset.tuning === "none");
  assert.equal(await page.locator("#tuning-mode").inputValue(), "advise");
  assert.match(await page.locator("#tuning-summary").textContent(), /After the first completed trial the tuner identifies the robot/);
});

test("after trial 1: the identified robot, its plot and the recommendation", async () => {
  await page.getByRole("button", { name: "▶ Start trial" }).click();
  await page.waitForFunction(() => document.body.dataset.tuning === "ready", null, { timeout: 150_000 });
  const summary = await page.locator("#tuning-summary").textContent();
  assert.match(summary, /From trial 1: The robot answers (1[5-9]|2[0-5]) ms late with a \d+ ms (second-order )?lag/);
  // The simulated robot realises the impedance it is told: found so.
  assert.match(summary, /It realises a stiffness of [\d.]+ N\/m \((0\.[89]\d|1\.[01]\d)× the session's\)(, a damping[^;]*|; its damping and mass cannot be told[^;]*); within 20 % of the session's, which the tuner keeps/);
  assert.match(summary, /Recommended \(\d+ candidates/);
  assert.ok(await page.locator("#tuning-plot canvas").first().isVisible(), "the measured and modelled position are plotted");
  const rows = page.locator("#tuning-changes tbody tr");
  assert.ok((await rows.count()) > 0, "the changed parameters are listed");
  assert.match((await rows.allTextContents()).join(" "), /c \(N·s\/m\)6\d/, "the damping the person chose is among them");
  await page.locator("#tuner").scrollIntoViewIfNeeded();
  await page.locator("#tuner").screenshot({ path: join(shots, "tuner.png") });
});

test("Apply changes the parameters, in the history; Undo takes them back", async () => {
  const tuning = (await api("GET", `/sessions/${id}/tuning`)).body;
  const recommended = tuning.report.recommended.candidate.learning_rate_m_n;
  await page.getByRole("button", { name: "Apply the recommendation" }).click();
  await page.waitForFunction(() => document.getElementById("status").textContent.includes("recommendation from trial 1 applied"));
  assert.equal((await api("GET", `/sessions/${id}`)).body.scenario.learning_rate_m_n, recommended);
  await page.waitForFunction((v) => Number(document.querySelector('[data-field="scenario.learning_rate_m_n"]').value) === v, recommended);
  assert.ok(await page.locator("#tuning-apply").isHidden(), "applied once");
  assert.match(await page.locator("#tuning-summary").textContent(), /Applied by the operator/);
  // The table says what was and what is now, no longer a recommendation.
  assert.deepEqual(await page.locator("#tuning-changes thead th").allTextContents(), ["parameter", "before", "applied"]);
  await page.getByRole("button", { name: "↶ Undo change" }).click();
  await page.waitForFunction(() => document.getElementById("status").textContent.startsWith("undone:"));
  assert.equal((await api("GET", `/sessions/${id}`)).body.scenario.learning_rate_m_n, 0.2);
});

test("Identify the robot… says what the robot will do first, and the tuner identifies it from that trial", async () => {
  await page.getByRole("button", { name: "Identify the robot…" }).click();
  const dialog = page.locator("dialog.ask");
  await dialog.waitFor();
  const said = await dialog.textContent();
  assert.match(said, /moves [\d.]+ mm along the first normal and back \(a step held for 1 s\), then a chirp of [\d.]+ mm from 0.5 to [\d.]+ Hz/);
  assert.match(said, /Nothing is learned/);
  await dialog.screenshot({ path: join(shots, "identify.png") });
  await dialog.getByRole("button", { name: "Identify", exact: true }).click();
  await page.waitForFunction(() => /#2 identification — completed/.test(document.getElementById("history").textContent), null, { timeout: 150_000 });
  const trial = (await api("GET", `/sessions/${id}/trials/2`)).body;
  assert.equal(trial.kind, "identification");
  // Nothing learned, so no profile of its own: its recorded path stays drawn.
  await page.waitForFunction(() => Number(document.body.dataset.replayPoints ?? 0) > 0, null, { timeout: 5000 });
  await page.waitForFunction(() => document.body.dataset.tuning === "ready" && document.getElementById("tuning-summary").textContent.startsWith("From trial 2:"), null, { timeout: 150_000 });
  assert.match(await page.locator("#tuning-summary").textContent(), /From trial 2: The robot answers (1[5-9]|2[0-5]) ms late/);
});

test("auto: Start waits for the tuner, whose change is said as the tuner's", async () => {
  await page.locator("#tuning-mode").selectOption("auto");
  await page.waitForFunction(() => document.getElementById("status").textContent === "tuning auto");
  await page.getByRole("button", { name: "▶ Start trial" }).click();
  // The trial ends; the tuner works on it: no trial is offered meanwhile.
  await page.waitForFunction(() => document.body.dataset.tuning === "running", null, { timeout: 150_000 });
  assert.ok(await page.locator("#start").isDisabled(), "Start is offered while the tuner works (the server would refuse it)");
  assert.match(await page.locator("#start-hint").textContent(), /the tuner is working/);
  // Applied by itself: said as the tuner's, in the status line, the history and the audit.
  await page.waitForFunction(() => /^the tuner, from trial \d+ applied its recommendation: /.test(document.getElementById("status").textContent), null, { timeout: 150_000 });
  await page.waitForFunction(() => !document.getElementById("start").disabled, null, { timeout: 5000 });
  assert.match(await page.locator("#last-change").textContent(), /^last: the tuner, from trial \d+: /);
  await page.goto(`${addr}/?view=audit`);
  const row = page.locator("#audit-table tr", { hasText: "applied its recommendation from trial" }).first();
  await row.waitFor({ timeout: 10_000 });
  assert.match(await row.textContent(), /the tuner/);
  await page.screenshot({ path: join(shots, "audit-the-tuner.png") });
});
