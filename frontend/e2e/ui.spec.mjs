// Browser end-to-end test of the operator's UI: a real server (the debug
// `silc` binary, a fresh SQLite file), Debian's chromium through
// @playwright/test, one page through the steps in order. Saves a
// screenshot of each main view under target/ui-screenshots/.
//
//   frontend/node_modules/.bin/playwright test -c frontend/playwright.config.mjs ui

import { test } from "@playwright/test";
import { mkdtempSync, mkdirSync, rmSync } from "node:fs";
import { readFile } from "node:fs/promises";
import { tmpdir } from "node:os";
import { join } from "node:path";
import assert from "node:assert/strict";
import { sharedPage, shots, startServer as startWith } from "./harness.mjs";

test.describe.configure({ mode: "serial" });
mkdirSync(shots, { recursive: true });

let dir, server, addr, page, form, received, forces;
const startServer = (listen) => startWith(listen, ["--db", join(dir, "silc.db"), "--sim-time-scale", "10", "--ui", "frontend/dist"]);

const shared = sharedPage(test);

test.beforeAll(async ({ browser }) => {
  dir = mkdtempSync(join(tmpdir(), "silc-ui-"));
  server = startServer("127.0.0.1:0");
  addr = await server.ready;
  page = await shared.open(browser, { viewport: { width: 1280, height: 800 } });
  page.on("dialog", (d) => d.accept());
  await page.goto(addr);
});

test.afterAll(async () => {
  console.log(`ui e2e: ${received ?? "?"} live samples, forces ${forces?.map((f) => f.toFixed(4)).join(" ") ?? "?"}`);
  await page?.close();
  server?.child.kill();
  if (dir) rmSync(dir, { recursive: true, force: true });
});

test("a session from the form; a bad value shown at its field first", async () => {
  // Create a session from the form; a bad value is shown at its field first.
  await page.getByRole("button", { name: "New session…" }).click();
  form = page.locator("#session-form");
  await form.getByLabel("Name").fill("UI teaching");
  await form.getByLabel("Preset").selectOption("teach-one-obstacle");
  await form.getByLabel("λ (m/N)").fill("-1");
  await form.getByRole("button", { name: "Create" }).click();
  await page.locator(".field-error").first().waitFor();
  assert.match(await page.locator(".field-error").first().textContent(), /λ \(m\/N\) must be greater than 0/);
  await page.screenshot({ path: join(shots, "new-session.png") });
  await form.getByLabel("λ (m/N)").fill("0.08");
  await form.getByRole("button", { name: "Create" }).click();
  await page.locator("#session-dialog").waitFor({ state: "hidden" });
});

test("an obstacle drawn with the mouse, and one refused by numbers", async () => {
  // Draw an obstacle below the path with the mouse.
  await page.getByRole("button", { name: "Rectangle", exact: true }).click();
  await page.getByLabel("Pass the new obstacle").selectOption("above");
  const box = await page.locator("#workspace").boundingBox();
  const before = await (await fetch(`${addr}/api/v1/sessions/1/obstacles`)).json();
  await page.mouse.move(box.x + box.width * 0.3, box.y + box.height * 0.48);
  await page.mouse.down();
  await page.mouse.move(box.x + box.width * 0.34, box.y + box.height * 0.55, { steps: 5 });
  await page.mouse.up();
  let after = before;
  for (let i = 0; i < 100 && after.length === before.length; i++) {
    await new Promise((r) => setTimeout(r, 50));
    after = await (await fetch(`${addr}/api/v1/sessions/1/obstacles`)).json();
  }
  assert.equal(after.length, before.length + 1);
  await page.getByRole("button", { name: "Select", exact: true }).click();
  // The keyboard's way: by numbers; a bad radius is refused with the reason.
  await page.getByRole("button", { name: "Add by numbers…" }).click();
  const of = page.locator("#obstacle-form");
  await of.getByLabel("Shape").selectOption("circle");
  await of.getByLabel("radius (m)").fill("-1");
  await of.getByRole("button", { name: "Add" }).click();
  await of.locator(".error").filter({ hasText: "radius" }).waitFor();
  await of.getByRole("button", { name: "Cancel" }).click();
});

test("five trials with the simulated teacher: live data, falling bars", async () => {
  // Five trials with the simulated teacher; the live view receives data.
  for (let n = 1; n <= 5; n++) {
    await page.getByRole("button", { name: "▶ Start trial" }).click();
    await page.waitForFunction((k) => document.getElementById("status").textContent.startsWith(`trial ${k} done`), n, { timeout: 30000 });
    if (n === 3) await page.screenshot({ path: join(shots, "workspace-trials.png") });
  }
  received = Number(await page.evaluate(() => document.body.dataset.liveSamples ?? "0"));
  assert.ok(received > 1000, `live samples received: ${received}`);
  await page.waitForFunction(() => [...document.querySelectorAll("#history li")].filter((li) => li.textContent.includes("mean |ef|")).length === 5);
  const means = await page.locator("#history li").allTextContents();
  forces = means.map((t) => Number(t.match(/mean \|ef\| ([\d.e+-]+)/)?.[1])).filter((x) => !Number.isNaN(x));
  assert.equal(forces.length, 5);
  assert.ok(forces[4] < forces[0] * 0.2, `the bars fall: ${forces}`);
  await page.screenshot({ path: join(shots, "bars-and-force.png") });
});

test("the tuning lab: a sweep, its heat map, the recommended λ applied", async () => {
  // The tuning lab: a sweep on the environment these trials show, its heat
  // map, and the recommended λ applied to the session.
  const sweepForm = page.locator("#sweep-form");
  await sweepForm.getByLabel("variants").fill("500");
  await sweepForm.getByLabel("Sweep backend").selectOption("cpu");
  await sweepForm.getByRole("button", { name: "Run sweep" }).click();
  await page.waitForFunction(() => document.getElementById("sweep-summary").textContent.includes("Recommended λ"), null, { timeout: 60000 });
  const summary = await page.locator("#sweep-summary").textContent();
  assert.match(summary, /environment estimated from trials/);
  const painted = await page.evaluate(() => {
    const c = document.getElementById("heatmap");
    const d = c.getContext("2d").getImageData(c.width / 2, c.height / 2, 1, 1).data;
    return d[3] > 0;
  });
  assert.ok(painted, "the heat map is drawn");
  assert.ok(await page.locator("#estimate").isVisible(), "the estimated stiffness along the path is shown");
  await page.locator("#estimate").scrollIntoViewIfNeeded();
  await page.locator("#estimate").screenshot({ path: join(shots, "estimate.png") });
  await page.locator("#heatmap").scrollIntoViewIfNeeded();
  await page.locator("#heatmap").hover();
  assert.match(await page.locator("#heatmap").getAttribute("title"), /λ .* m\/N, speed change/);
  await page.screenshot({ path: join(shots, "tuning-lab.png"), fullPage: true });
  const recommended = Number(summary.match(/Recommended λ = ([\d.e+-]+)/)[1]);
  await page.getByRole("button", { name: /Apply λ/ }).click();
  await page.waitForFunction(() => document.getElementById("status").textContent.startsWith("λ set to"));
  const patched = await (await fetch(`${addr}/api/v1/sessions/1`)).json();
  assert.ok(Math.abs(patched.scenario.learning_rate_m_n - recommended) / recommended < 0.01, `λ now ${patched.scenario.learning_rate_m_n}`);
});

test("accept; after a reload the accepted path is in the history", async () => {
  // Accept; after a reload the accepted path is in the history.
  await page.getByRole("button", { name: "Accept path…" }).click();
  await page.locator("#accept-form").getByLabel("Name").fill("around the block");
  await page.locator("#accept-form").getByLabel("Comment").fill("five trials, force below threshold");
  await page.locator("#accept-form").getByRole("button", { name: "Accept" }).click();
  await page.waitForFunction(() => document.getElementById("status").textContent.startsWith("accepted as version 1"));
  await page.reload();
  await page.locator("#history li.accepted").first().waitFor();
  assert.match(await page.locator("#history li.accepted").first().textContent(), /accepted path v1 “around the block”/);
  await page.waitForFunction(() => document.getElementById("sweep-summary").textContent.startsWith("Sweep 1:"));
  await page.screenshot({ path: join(shots, "history.png") });
});

test("the server restarts: the page reconnects by itself", async () => {
  // The server restarts: the page reconnects by itself and shows it all.
  server.child.kill("SIGKILL");
  await page.waitForFunction(() => document.getElementById("status").textContent.includes("reconnecting"));
  server = startServer(addr.replace("http://", ""));
  await server.ready;
  await page.waitForFunction(() => document.getElementById("status").textContent === "connected", null, { timeout: 20000 });
  await page.locator("#history li.accepted").first().waitFor();
});

test("exports: URScript, joints for the demo arm, out of its reach refused", async () => {
  // Export the accepted path as URScript, timed.
  const [download] = await Promise.all([
    page.waitForEvent("download"),
    page.locator("#export-form").getByLabel("Export format").selectOption("urscript").then(() => page.getByRole("button", { name: "Download" }).click()),
  ]);
  assert.match(download.suggestedFilename(), /\.script$/);
  // And as joints for the six-joint demo arm, placed in front of it, jerk-limited.
  const exportForm = page.locator("#export-form");
  await exportForm.getByLabel("Export format").selectOption("ros2-joint-trajectory");
  await exportForm.getByLabel("Arm for the joint trajectory").selectOption("six-joint-demo");
  await exportForm.getByLabel("j max (m/s³)").fill("5");
  await exportForm.getByText("target frame").click();
  await exportForm.getByLabel("x (m)").fill("-0.2");
  await exportForm.getByLabel("z (m)").fill("0.3");
  const [joints] = await Promise.all([page.waitForEvent("download"), page.getByRole("button", { name: "Download" }).click()]);
  assert.match(joints.suggestedFilename(), /\.yaml$/);
  const yaml = await readFile(await joints.path(), "utf8");
  assert.match(yaml, /joint_names: \[j1, j2, j3, j4, j5, j6\]/);
  // Out of its reach: the error says so.
  await exportForm.getByLabel("x (m)").fill("2");
  await page.getByRole("button", { name: "Download" }).click();
  await page.waitForFunction(() => document.getElementById("export-error").textContent.includes("cannot reach"));
  await exportForm.getByLabel("x (m)").fill("0");
});

test("a replay, and the tablet size", async () => {
  // Replay trial 2: its path drawn, its force charted.
  await page.getByRole("button", { name: "replay trial 2" }).click();
  await page.waitForFunction(() => document.getElementById("status").textContent.startsWith("replaying trial 2"));
  // The tablet size: everything still reachable.
  await page.setViewportSize({ width: 1024, height: 768 });
  await page.getByRole("button", { name: "■ Stop" }).waitFor();
  await page.screenshot({ path: join(shots, "tablet.png"), fullPage: true });
  await page.setViewportSize({ width: 1280, height: 800 });
});

test("undo takes the lab's λ back", async () => {
  // Undo the last change: the λ the lab applied goes back.
  await page.getByRole("button", { name: "↶ Undo change" }).click();
  // The undo says what it took back, old → new.
  await page.waitForFunction(() => /^undone: λ \(m\/N\) 0\.08 → [\d.]+/.test(document.getElementById("status").textContent));
  const undone = await (await fetch(`${addr}/api/v1/sessions/1`)).json();
  assert.equal(undone.scenario.learning_rate_m_n, 0.08, "λ back to the preset's");
});

test("discard the last trial", async () => {
  // Discard the last trial: it stays in the history, marked, and the
  // session's profile is the one before it.
  await page.getByRole("button", { name: "discard trial 5" }).click();
  await page.waitForFunction(() => document.getElementById("status").textContent.startsWith("trial 5 discarded"));
  const t5 = await (await fetch(`${addr}/api/v1/sessions/1/trials/5`)).json();
  assert.ok(t5.discarded_at, `trial 5 discarded: ${JSON.stringify(t5)}`);
  await page.locator("#history li.discarded").first().waitFor();
  assert.ok(await page.getByRole("button", { name: "discard trial 4" }).isVisible(), "now trial 4 is the latest that counts");
});

test("reset, and a cancelled demonstration starts nothing", async () => {
  // Reset (confirmed): learning starts again.
  // Cancel cancels: a demonstration asked about and cancelled starts nothing.
  const trialsBefore = (await (await fetch(`${addr}/api/v1/sessions/1/trials`)).json()).length;
  await page.getByRole("button", { name: "Demonstrate (follow me)" }).click();
  await page.locator("dialog.ask").getByRole("button", { name: "Cancel" }).click();
  await page.locator("dialog.ask").waitFor({ state: "detached" });
  await new Promise((r) => setTimeout(r, 500));
  assert.equal((await (await fetch(`${addr}/api/v1/sessions/1/trials`)).json()).length, trialsBefore, "cancel started a trial");
  await page.getByRole("button", { name: "Reset…" }).click();
  await page.locator("dialog.ask").getByRole("button", { name: "Reset", exact: true }).click();
  await page.waitForFunction(() => document.getElementById("status").textContent.startsWith("reset"));
  const session = await (await fetch(`${addr}/api/v1/sessions/1`)).json();
  assert.equal(session.epoch, 1);
});

test("a bridge robot's session from an untouched form; the URL names the session", async () => {
  // A session on a bridge robot from an untouched form: the preset's
  // experiment as it is, and the robot kind's collaborative limits.
  const cell = await (await fetch(`${addr}/api/v1/robots`, { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify({ name: "cell", kind: "bridge", address: "127.0.0.1:0" }) })).json();
  assert.ok(cell.id, `bridge robot registered: ${JSON.stringify(cell)}`);
  await page.getByRole("button", { name: "New session…" }).click();
  await form.getByLabel("Name").fill("on the cell");
  await form.getByLabel("Robot").selectOption({ label: "cell (bridge)" });
  await form.getByLabel("Preset").selectOption("surface-fd1");
  await form.getByRole("button", { name: "Create" }).click();
  await page.locator("#session-dialog").waitFor({ state: "hidden" });
  const onCell = (await (await fetch(`${addr}/api/v1/sessions`)).json()).find((x) => x.name === "on the cell");
  assert.equal(onCell.safety.force_n.value, 40, JSON.stringify(onCell.safety));
  assert.equal(onCell.safety.speed_m_s.value, 0.5);
  assert.equal(onCell.safety.reference_step_m.value, 0.0005);
  assert.equal(onCell.safety.reference_rate.speed_m_s, 0.25);
  assert.equal(onCell.scenario.learning_rate_m_n, 0.35, "the preset's λ, not the form's defaults");
  assert.equal(onCell.scenario.desired_force_n[0].value, 1, "the preset's fd");
  await page.waitForFunction(() => document.getElementById("session-params").textContent.includes("reference rate 0.25 m/s"));
  await page.locator("#session-params").screenshot({ path: join(shots, "session-params.png") });
  // The URL names the session shown: back on the first one, a reload opens
  // it again (not the newest).
  await page.locator("#session-select").selectOption("1");
  await page.waitForFunction(() => new URL(location.href).searchParams.get("session") === "1");
  await page.reload();
  await page.waitForFunction(() => document.getElementById("session-select").value === "1");
});
