// Browser tests of the live view that follows the robot (the operator's UI,
// third version): Stop stops the robot whatever session is shown; the
// headline figure is the learner's; a held push lasts as long as it is
// held; Back returns to the session shown before; a reload mid-trial shows
// every sample from the trial's start. Screenshots of each state under
// target/ui-screenshots/. Each test its own page, in order.
//
//   frontend/node_modules/.bin/playwright test -c frontend/playwright.config.mjs follow

import { test } from "@playwright/test";
import { mkdtempSync, mkdirSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import assert from "node:assert/strict";
import { shots, startServer, watchPage } from "./harness.mjs";

test.describe.configure({ mode: "serial" });
mkdirSync(shots, { recursive: true });

let dir, live, fast, addr, fastAddr, one, two;

const json = async (base, path, method = "GET", body) => {
  const res = await fetch(`${base}/api/v1${path}`, { method, headers: body ? { "Content-Type": "application/json" } : {}, body: body ? JSON.stringify(body) : undefined });
  return { status: res.status, body: await res.json().catch(() => null) };
};
const newSession = async (base, name, preset) => (await json(base, "/sessions", "POST", { name, robot_id: 1, preset })).body.id;
const waitTrial = async (base, s, n, within = 60000) => {
  const until = Date.now() + within;
  for (;;) {
    const t = (await json(base, `/sessions/${s}/trials/${n}`)).body;
    if (t.status !== "running") return t;
    assert.ok(Date.now() < until, `trial ${n} of session ${s} never ended`);
    await new Promise((r) => setTimeout(r, 50));
  }
};
const statusText = (page) => page.locator("#status").textContent();

test.beforeAll(async () => {
  dir = mkdtempSync(join(tmpdir(), "silc-follow-"));
  // Real time: trials last seconds, long enough to stop, push and reload.
  live = startServer("127.0.0.1:0", ["--db", join(dir, "live.db"), "--ui", "frontend/dist"]);
  // As fast as it goes: five trials of a realistic robot in a moment.
  fast = startServer("127.0.0.1:0", ["--db", join(dir, "fast.db"), "--sim-time-scale", "max", "--ui", "frontend/dist"]);
  [addr, fastAddr] = await Promise.all([live.ready, fast.ready]);
  one = await newSession(addr, "one obstacle", "teach-one-obstacle");
  two = await newSession(addr, "two obstacles", "teach-two-obstacles");
});

test.afterAll(() => {
  live?.child.kill();
  fast?.child.kill();
  if (dir) rmSync(dir, { recursive: true, force: true });
});

watchPage(test);

test("stop from another session's view", async ({ page }) => {
  await page.goto(`${addr}/?session=${one}`);
  await page.waitForFunction((id) => document.getElementById("session-select").value === String(id), one);
  // Nothing runs: Stop is there but has nothing to stop.
  assert.ok(await page.locator("#stop").isDisabled(), "Stop is enabled with nothing running");
  // The robot starts a trial of the other session.
  const started = await json(addr, `/sessions/${two}/trials`, "POST", {});
  assert.equal(started.status, 202, JSON.stringify(started.body));
  const n = started.body.number;
  const busy = page.locator("#robot-busy");
  await busy.waitFor({ state: "visible", timeout: 3000 });
  assert.match(await busy.textContent(), new RegExp(`trial ${n} of “two obstacles”`));
  assert.ok(await page.locator("#start").isDisabled(), "Start is offered while the robot is busy elsewhere");
  assert.match(await page.locator("#start-hint").textContent(), /stop it|wait/);
  await page.locator("#stop").waitFor({ state: "visible" });
  assert.ok(await page.locator("#stop").isEnabled(), "Stop is disabled while the robot runs another session's trial");
  await page.screenshot({ path: join(shots, "robot-busy-in-another-session.png") });
  // Escape stops the robot: the other session's trial ends within 1 s.
  const asked = Date.now();
  await page.keyboard.press("Escape");
  const t = await waitTrial(addr, two, n, 5000);
  const took = Date.now() - asked;
  assert.equal(t.status, "aborted");
  assert.equal(t.abort_reason, "stopped by the operator");
  assert.ok(took < 1000, `the trial ended ${took} ms after Escape`);
  // The header follows: the robot is free, Start is back, and the status
  // line no longer says it is stopping.
  await busy.waitFor({ state: "hidden", timeout: 3000 });
  await page.waitForFunction((n) => document.getElementById("status").textContent === `trial ${n} of another session stopped: the robot holds`, n, { timeout: 3000 });
  // The robot's state is the robot's: it holds, on this session's page too.
  await page.waitForFunction(() => document.getElementById("robot-state").textContent === "holding", null, { timeout: 3000 });
  assert.match(await page.locator("#robot-state").getAttribute("title"), new RegExp(`^trial ${n} of “two obstacles” stopped by the operator`));
  const robot = (await json(addr, "/robots")).body.find((r) => r.id === 1);
  assert.deepEqual(
    [robot.last_trial.session_id, robot.last_trial.trial, robot.last_trial.status, robot.last_trial.abort_reason],
    [two, n, "aborted", "stopped by the operator"],
  );
  await page.waitForFunction(() => !document.getElementById("start").disabled, null, { timeout: 3000 });
  // And the link to the busy session opens it, as a page Back returns from.
  await json(addr, `/sessions/${two}/trials`, "POST", {});
  await busy.waitFor({ state: "visible", timeout: 3000 });
  await busy.click();
  await page.waitForFunction((id) => document.getElementById("session-select").value === String(id), two);
  await page.waitForFunction(() => document.getElementById("robot-state").textContent === "running");
  await page.getByRole("button", { name: "■ Stop" }).click();
  await page.waitForFunction(() => document.getElementById("robot-state").textContent === "holding", null, { timeout: 5000 });
  // Its own session's trial: the end says it, and stays (a second later too).
  await page.waitForFunction(() => /^trial \d+ aborted: stopped by the operator$/.test(document.getElementById("status").textContent), null, { timeout: 3000 });
  await page.waitForTimeout(1000);
  assert.match(await statusText(page), /^trial \d+ aborted: stopped by the operator$/);
  await page.goBack();
  await page.waitForFunction((id) => document.getElementById("session-select").value === String(id), one);
});

test("stop from the library's and the audit's pages", async ({ page }) => {
  for (const view of ["library", "audit"]) {
    await page.goto(`${addr}/?view=${view}`);
    // Nothing runs: the header names the robot, idle, and Stop waits.
    await page.waitForFunction(() => document.getElementById("robot-state").textContent === "idle", null, { timeout: 3000 });
    assert.match(await page.locator("#robot-name").textContent(), /sim/);
    assert.ok(await page.locator("#stop").isDisabled(), `${view}: Stop is enabled with nothing running`);
    const started = await json(addr, `/sessions/${two}/trials`, "POST", {});
    assert.equal(started.status, 202, JSON.stringify(started.body));
    const n = started.body.number;
    // Seen within a poll: running, which trial of which session, Stop offered.
    await page.waitForFunction(() => !document.getElementById("stop").disabled, null, { timeout: 3000 });
    assert.equal(await page.locator("#robot-state").textContent(), "running");
    assert.match(await page.locator("#robot-busy").textContent(), new RegExp(`trial ${n} of “two obstacles”`));
    await page.screenshot({ path: join(shots, `stop-from-the-${view}.png`) });
    const asked = Date.now();
    if (view === "library") await page.keyboard.press("Escape");
    else await page.getByRole("button", { name: "■ Stop" }).click();
    const t = await waitTrial(addr, two, n, 5000);
    assert.equal(t.status, "aborted", `${view}: the trial went on`);
    assert.equal(t.abort_reason, "stopped by the operator");
    assert.ok(Date.now() - asked < 1000, `${view}: the trial ended ${Date.now() - asked} ms after the stop`);
    assert.match(await statusText(page), new RegExp(`stopping trial ${n} of “two obstacles” on sim`));
    await page.waitForFunction(() => document.getElementById("stop").disabled, null, { timeout: 3000 });
  }
});

test("a double click on Start starts one trial and says nothing went wrong", async ({ page }) => {
  await page.goto(`${addr}/?session=${one}`);
  await page.waitForFunction((id) => document.getElementById("session-select").value === String(id), one);
  await page.waitForFunction(() => !document.getElementById("start").disabled, null, { timeout: 5000 });
  const before = (await json(addr, `/sessions/${one}/trials`)).body.length;
  await page.locator("#start").dblclick();
  // And S pressed after it, as a hurried operator does.
  await page.waitForTimeout(100);
  await page.keyboard.press("s");
  await page.waitForFunction(() => document.getElementById("robot-state").textContent === "running", null, { timeout: 5000 });
  await page.waitForTimeout(500);
  assert.ok(await page.locator("#alert").isHidden(), `an alarm: ${await page.locator("#alert").textContent()}`);
  assert.match(await statusText(page), /^trial \d+ running/);
  const trials = (await json(addr, `/sessions/${one}/trials`)).body;
  assert.equal(trials.length, before + 1, "one trial started");
  await page.keyboard.press("Escape");
  await waitTrial(addr, one, trials[trials.length - 1].number, 5000);
});

test("a new session opens with Start in sight and charts of its own", async ({ page }) => {
  await page.setViewportSize({ width: 1024, height: 768 });
  await page.goto(`${addr}/?session=${one}`);
  await page.waitForFunction(() => !document.getElementById("start").disabled, null, { timeout: 5000 });
  // The right column scrolled down to the export form, as after an export.
  await page.locator(".panel.side").evaluate((e) => e.scrollTo(0, e.scrollHeight));
  await page.getByRole("button", { name: "New session…" }).click();
  const form = page.locator("#session-form");
  // The form proposes a name no session has, after the preset chosen.
  await form.getByLabel("Preset").selectOption("surface-fd1");
  await page.waitForFunction(() => /^surface-fd1 \d\d:\d\d/.test(document.querySelector("#session-form [name=name]").value));
  const proposed = await form.getByLabel("Name").inputValue();
  const names = (await json(addr, "/sessions")).body.map((x) => x.name);
  assert.ok(!names.includes(proposed), `proposed ${proposed} among ${names.join(", ")}`);
  await form.getByRole("button", { name: "Create" }).click();
  await page.locator("#session-dialog").waitFor({ state: "hidden" });
  await page.waitForFunction((n) => document.getElementById("session-select").selectedOptions[0]?.dataset.name === n, proposed);
  // The list shows the new session before the session itself has loaded
  // (and the column scrolled back up): give the load its moment.
  await page
    .waitForFunction(() => {
      const s = document.getElementById("start").getBoundingClientRect();
      const p = document.querySelector(".panel.side").getBoundingClientRect();
      return s.top >= p.top && s.bottom <= p.bottom;
    }, null, { timeout: 5000 })
    .catch(() => {});
  const start = await page.locator("#start").boundingBox();
  const side = await page.locator(".panel.side").boundingBox();
  assert.ok(start && start.y >= side.y && start.y + start.height <= side.y + side.height, `Start out of sight: ${JSON.stringify({ start, side })}`);
  // Its charts are its own: the s axis along its path (2π m), not the
  // 0.4 m of the session shown before.
  await page.waitForFunction(() => Math.abs(Number(document.body.dataset.chartSMax) - 2 * Math.PI) < 1e-6, null, { timeout: 5000 }).catch(async (e) => { throw new Error(`s chart ends at ${await page.evaluate(() => document.body.dataset.chartSMax)}: ${e}`); });
  // The list tells sessions apart: name, robot, trials.
  assert.match(await page.locator("#session-select").locator("option:checked").textContent(), / · sim · 0 trials$/);
  await page.screenshot({ path: join(shots, "new-session-start-in-sight.png") });
});

test("Back returns to the previous session", async ({ page }) => {
  await page.goto(`${addr}/?session=${one}`);
  await page.waitForFunction((id) => document.getElementById("session-select").value === String(id), one);
  await page.locator("#session-select").selectOption(String(two));
  await page.waitForFunction((id) => new URL(location.href).searchParams.get("session") === String(id), two);
  await page.goBack();
  await page.waitForFunction((id) => document.getElementById("session-select").value === String(id), one);
  assert.equal(new URL(page.url()).searchParams.get("session"), String(one));
  await page.goForward();
  await page.waitForFunction((id) => document.getElementById("session-select").value === String(id), two);
});

test("an archived session is kept as it is until it is made active again", async ({ page }) => {
  // Archived from the page, asked first.
  await page.goto(`${addr}/?session=${one}`);
  await page.waitForFunction((id) => document.getElementById("session-select").value === String(id), one);
  await page.waitForFunction(() => !document.getElementById("archive").disabled, null, { timeout: 5000 });
  await page.getByRole("button", { name: "Archive…" }).click();
  await page.locator("dialog.ask").getByRole("button", { name: "Archive", exact: true }).click();
  await page.waitForFunction(() => document.getElementById("status").textContent.startsWith("the session is archived"), null, { timeout: 3000 });
  assert.equal((await json(addr, `/sessions/${one}`)).body.status, "archived");
  assert.ok(await page.locator("#archive").isDisabled(), "Archive offered on an archived session");
  const again = page.getByRole("button", { name: "Make active again" });
  await again.waitFor({ state: "visible", timeout: 3000 });
  // Its obstacles stay as they are, and no accept is suggested.
  for (const del of await page.locator("#obstacle-list button").all()) assert.ok(await del.isDisabled(), "an obstacle's delete offered on an archived session");
  assert.ok(await page.locator("#suggest").isHidden(), "accept suggested on an archived session");
  assert.ok(await page.locator("#start").isDisabled(), "Start is offered on an archived session");
  assert.ok(await page.locator("#reset").isDisabled(), "Reset is offered on an archived session");
  assert.match(await page.locator("#start-hint").textContent(), /archived: kept as it is/);
  await page.screenshot({ path: join(shots, "archived-session.png") });
  // What would change it is not offered; refused, in the page's words.
  for (const sel of ['[data-tool="rectangle"]', '[data-tool="circle"]', "#add-obstacle", "#tuning-run"]) assert.ok(await page.locator(`.layout ${sel}`).first().isDisabled(), `${sel} offered on an archived session`);
  await page.locator('#params-form [data-field="scenario.learning_rate_m_n"]').fill("0.05");
  assert.ok(await page.locator("#params-apply").isDisabled(), "Apply changes offered on an archived session");
  const refused = await page.evaluate(async (id) => (await fetch(`/api/v1/sessions/${id}/tuning`, { method: "POST" })).status, one);
  assert.equal(refused, 409);
  await again.click();
  await page.waitForFunction(() => !document.getElementById("start").disabled, null, { timeout: 3000 });
  assert.equal((await json(addr, `/sessions/${one}`)).body.status, "active");
  assert.ok(await again.isHidden(), "Make active again stays on an active session");
  assert.equal(await statusText(page), "the session is active again");
  // Archived from elsewhere while shown: said as such, the list too.
  assert.equal((await json(addr, `/sessions/${one}`, "PATCH", { status: "archived" })).status, 200);
  await page.waitForFunction(() => document.getElementById("status").textContent === "the session was archived elsewhere: it is kept as it is", null, { timeout: 3000 });
  await page.waitForFunction(() => / \(archived\)$/.test(document.getElementById("session-select").selectedOptions[0]?.textContent ?? ""), null, { timeout: 3000 });
  assert.equal((await json(addr, `/sessions/${one}`, "PATCH", { status: "active" })).status, 200);
  await page.waitForFunction(() => document.getElementById("status").textContent === "the session was made active again elsewhere", null, { timeout: 3000 });
});

test("two tabs, one truth", async ({ page }) => {
  const other = await page.context().newPage();
  try {
    await page.goto(`${addr}/?session=${one}`);
    await other.goto(`${addr}/?session=${one}`);
    for (const p of [page, other]) await p.waitForFunction(() => document.getElementById("last-change").textContent !== "", null, { timeout: 5000 });
    const lambda = (p) => p.locator("#params-form").locator('input[name="learning_rate_m_n"]');
    const was = Number(await lambda(other).inputValue());
    const now = Number((was * 1.5).toPrecision(3));
    // Tab A changes λ from its form.
    await lambda(page).fill(String(now));
    const answered = page.waitForResponse((r) => r.request().method() === "PATCH");
    await page.locator("#params-apply").click();
    assert.equal((await answered).status(), 200);
    const sent = Date.now();
    // Tab B shows it within 1 s, and says what changed, old → new.
    await other.waitForFunction((v) => Number(document.querySelector('#params-form input[name="learning_rate_m_n"]').value) === v, now, { timeout: 1000 });
    const took = Date.now() - sent;
    await other.waitForFunction(() => /λ \(m\/N\) [\d.]+ → [\d.]+/.test(document.getElementById("last-change").textContent), null, { timeout: 2000 });
    await other.screenshot({ path: join(shots, "two-tabs-change-seen.png") });
    console.log(`follow e2e: tab B showed the change ${took} ms after the server took it from tab A`);
    assert.ok(took < 1000, `${took} ms`);
    // Undo in tab B: tab A follows back.
    await other.getByRole("button", { name: "↶ Undo change" }).click();
    await page.waitForFunction((v) => Number(document.querySelector('#params-form input[name="learning_rate_m_n"]').value) === v, was, { timeout: 1000 });
    // Tab B types m and has not applied it when tab A changes k: B keeps
    // its m (and says so), shows A's k, and Apply sends its m.
    const field = (p, name) => p.locator("#params-form").locator(`input[name="${name}"]`);
    const k = Number(await field(page, "stiffness_n_m").inputValue());
    await field(other, "mass_kg").fill("2");
    await field(page, "stiffness_n_m").fill(String(k + 1));
    await page.locator("#params-apply").click();
    await other.waitForFunction((v) => Number(document.querySelector('#params-form input[name="stiffness_n_m"]').value) === v, k + 1, { timeout: 2000 });
    assert.equal(await field(other, "mass_kg").inputValue(), "2", "tab B's typing was thrown away");
    assert.match(await other.locator("#params-form .error").textContent(), /Not applied yet, kept: m \(kg\)/);
    const patched = other.waitForResponse((r) => r.request().method() === "PATCH");
    await other.locator("#params-apply").click();
    assert.equal((await patched).status(), 200);
    const s = (await json(addr, `/sessions/${one}`)).body;
    assert.deepEqual([s.scenario.impedance.mass_kg, s.scenario.impedance.stiffness_n_m], [2, k + 1]);
    // A trial started in tab A: tab B lists it running and offers no Start.
    const started = page.waitForResponse((r) => r.request().method() === "POST" && /\/trials$/.test(r.url()));
    await page.locator("#start").click();
    const n = (await (await started).json()).number;
    await other.waitForFunction((n) => new RegExp(`#${n} learning — running`).test(document.getElementById("history").textContent), n, { timeout: 2000 });
    assert.ok(await other.locator("#start").isDisabled(), "tab B offers Start while tab A's trial runs");
    // The newest trial is in sight at the end of the list.
    const inSight = await other.evaluate(() => {
      const h = document.getElementById("history");
      return h.scrollTop + h.clientHeight >= h.scrollHeight - 4;
    });
    assert.ok(inSight, "the list does not show its newest trial");
    await page.keyboard.press("Escape");
    await waitTrial(addr, one, n, 5000);
  } finally {
    await other.close();
  }
});

test("a demonstration is drawn as it is recorded", async ({ page }) => {
  const s = await newSession(addr, "demonstrate", "teach-two-obstacles");
  await page.goto(`${addr}/?session=${s}`);
  await page.waitForFunction(() => !document.getElementById("demo").disabled, null, { timeout: 5000 });
  await page.getByRole("button", { name: "Demonstrate (follow me)" }).click();
  await page.locator("dialog.ask").getByRole("button", { name: "Demonstrate only" }).click();
  // Drawn while it is recorded …
  await page.waitForFunction(() => Number(document.body.dataset.trailPoints ?? 0) > 50, null, { timeout: 10000 });
  await page.screenshot({ path: join(shots, "demonstration-live.png") });
  // … and kept drawn once it ends.
  await page.waitForFunction(() => document.getElementById("status").textContent.startsWith("demonstration"), null, { timeout: 15000 });
  await page.waitForFunction(() => Number(document.body.dataset.replayPoints ?? 0) > 50, null, { timeout: 5000 });
  await page.screenshot({ path: join(shots, "demonstration.png") });
  // Within its obstacles' clearance: never through either (the samples, as stored).
  const t = (await json(addr, `/sessions/${s}/trials/1`)).body;
  assert.equal(t.status, "completed");
  const d = (await json(addr, `/sessions/${s}/trials/1/samples`)).body;
  const obstacles = (await json(addr, `/sessions/${s}`)).body.obstacles;
  for (let i = 0; i < d.count; i += 10) {
    const [x, y] = [0.5 + d.s_m[i], d.x_m[i]];
    for (const o of obstacles) {
      const c = o.shape.center_m;
      const inside = o.shape.kind === "circle" ? Math.hypot(x - c[0], y - c[1]) <= o.shape.radius_m : Math.abs(x - c[0]) <= o.shape.size_m[0] / 2 && Math.abs(y - c[1]) <= o.shape.size_m[1] / 2;
      assert.ok(!inside, `through obstacle ${o.id} at s = ${d.s_m[i]}`);
    }
  }
  // Used as the initial path: said so, not as a change made elsewhere.
  await page.getByRole("button", { name: "Demonstrate (follow me)" }).click();
  await page.locator("dialog.ask").getByRole("button", { name: "Demonstrate and use it" }).click();
  await page.waitForFunction(() => document.getElementById("status").textContent === "the demonstrated path is the session's initial path now: learning starts again from it", null, { timeout: 20000 });
});

test("a reload mid-trial shows every sample from the start", async ({ page }) => {
  await page.goto(`${addr}/?session=${one}`);
  await page.waitForFunction(() => !document.getElementById("start").disabled, null, { timeout: 5000 });
  await page.getByRole("button", { name: "▶ Start trial" }).click();
  await page.waitForFunction(() => Number(document.body.dataset.chartSamples ?? 0) > 500, null, { timeout: 10000 });
  await page.reload();
  await page.waitForFunction(() => /running: joined it/.test(document.getElementById("status").textContent), null, { timeout: 5000 });
  // The charts hold the trial from its start, and go on growing.
  await page.waitForFunction(() => Number(document.body.dataset.chartSamples ?? 0) > 1500, null, { timeout: 10000 });
  const first = await page.evaluate(() => Number(document.body.dataset.chartSamples));
  await page.screenshot({ path: join(shots, "reload-mid-trial.png") });
  const trials = (await json(addr, `/sessions/${one}/trials`)).body;
  const n = trials.find((t) => t.status === "running").number;
  // Its row counts the samples as they come.
  const counted = async () => Number((await page.locator("#history [data-live-count]").textContent()).match(/(\d+) samples so far/)[1]);
  const before = await counted();
  await page.waitForFunction((b) => Number(document.querySelector("#history [data-live-count]")?.textContent.match(/(\d+) samples so far/)?.[1] ?? 0) > b, before, { timeout: 5000 });
  const t = await waitTrial(addr, one, n);
  await page.waitForFunction(() => document.getElementById("status").textContent.includes("done"), null, { timeout: 5000 });
  const charted = await page.evaluate(() => Number(document.body.dataset.chartSamples));
  assert.ok(charted >= first, `${charted} after ${first}`);
  assert.equal(charted, t.samples, `the charts hold ${charted} of the trial's ${t.samples} samples`);
});

test("a held push lasts as long as it is held", async ({ page }) => {
  const pushes = [];
  page.on("websocket", (ws) => ws.on("framesent", (f) => {
    const m = JSON.parse(f.payload);
    if (m.type === "push") pushes.push({ at: Date.now(), f: m.force_n[0] });
  }));
  await page.goto(`${addr}/?session=${one}`);
  await page.waitForFunction(() => !document.getElementById("start").disabled, null, { timeout: 5000 });
  await page.getByRole("button", { name: "▶ Start trial" }).click();
  // The page opens on the last trial's samples: wait for this one to run.
  await page.waitForFunction(() => document.getElementById("robot-state").textContent === "running", null, { timeout: 10000 });
  await page.waitForFunction(() => Number(document.body.dataset.chartSamples ?? 0) > 300, null, { timeout: 10000 });
  const box = await page.locator("#workspace").boundingBox();
  const [x, y] = [box.x + box.width * 0.5, box.y + box.height * 0.5];
  await page.mouse.move(x, y);
  await page.mouse.down();
  // Dragged up, then held still for 1.5 s.
  await page.mouse.move(x, y - 10, { steps: 3 });
  const heldFrom = Date.now();
  await new Promise((r) => setTimeout(r, 1500));
  const heldTo = Date.now();
  const shown = await page.evaluate(() => Number(document.getElementById("workspace").dataset.push));
  await page.screenshot({ path: join(shots, "held-push.png") });
  await page.mouse.up();
  const held = pushes.filter((p) => p.at >= heldFrom && p.at <= heldTo);
  assert.ok(held.length >= 10, `${held.length} pushes sent while held`);
  const gaps = held.slice(1).map((p, i) => p.at - held[i].at);
  assert.ok(Math.max(...gaps) < 250, `a gap of ${Math.max(...gaps)} ms: the server's 250 ms hold ran out`);
  assert.ok(held.every((p) => p.f === held[0].f && p.f < 0), `the same pull all along: ${held.map((p) => p.f).join(" ")}`);
  assert.ok(Math.abs(shown - held[0].f) < 0.006, `the arrow says ${shown} N, the robot gets ${held[0].f} N`);
  // Let go: a zero push at once.
  await page.waitForFunction(() => document.getElementById("workspace").dataset.push === undefined);
  assert.equal(pushes[pushes.length - 1].f, 0, "the release ends the push at once");
  // A push that outlasts the trial just ends: no error.
  await page.mouse.move(x, y);
  await page.mouse.down();
  await page.mouse.move(x, y - 5, { steps: 2 });
  const n = (await json(addr, `/sessions/${one}/trials`)).body.find((t) => t.status === "running")?.number;
  if (n !== undefined) await waitTrial(addr, one, n);
  await new Promise((r) => setTimeout(r, 500));
  await page.mouse.up();
  assert.doesNotMatch(await statusText(page), /no trial is running/);
});

test("a session opened shows its last trial over the one before; Fit view holds every path and the surface", async ({ page }) => {
  const s = await newSession(fastAddr, "surface", "surface-fd1");
  for (let n = 1; n <= 3; n++) {
    assert.equal((await json(fastAddr, `/sessions/${s}/trials`, "POST", {})).status, 202);
    await waitTrial(fastAddr, s, n);
  }
  await page.goto(`${fastAddr}/?session=${s}`);
  await page.waitForFunction(() => document.querySelectorAll("#trial-toggles li").length >= 3, null, { timeout: 10000 });
  // Opened afresh, the s chart has trial 3 and trial 2 faint behind it, as
  // after a live trial (it had no previous trial until one ran here).
  await page.waitForFunction(() => Number(document.body.dataset.chartPrevious ?? 0) > 50, null, { timeout: 5000 }).catch(async (e) => { throw new Error(`previous trial on the s chart: ${await page.evaluate(() => document.body.dataset.chartPrevious)} points: ${e}`); });
  await page.screenshot({ path: join(shots, "opened-with-previous-trial.png") });
  // Zoomed away first, then Fit view.
  const box = await page.locator("#workspace").boundingBox();
  await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  for (let i = 0; i < 8; i++) await page.mouse.wheel(0, -200);
  await page.getByRole("button", { name: "Fit view" }).click();
  assert.equal(await page.locator("#workspace").getAttribute("data-outside"), "0", "every drawn point in view");
  // The words under the charts say which side the surface pushes from, as drawn.
  assert.match(await page.locator(".chart-hint").textContent(), /as by a surface shaded above the path/);
  await page.screenshot({ path: join(shots, "surface-fit.png") });
});

test("each arm's export from the form's own placement", async ({ page }) => {
  const s = await newSession(fastAddr, "to export", "teach-one-obstacle");
  for (let n = 1; n <= 3; n++) {
    assert.equal((await json(fastAddr, `/sessions/${s}/trials`, "POST", {})).status, 202);
    await waitTrial(fastAddr, s, n);
  }
  assert.equal((await json(fastAddr, `/sessions/${s}/accept`, "POST", {})).status, 201);
  await page.goto(`${fastAddr}/?session=${s}`);
  await page.locator("#history li.accepted").first().waitFor();
  const ex = page.locator("#export-form");
  // A format that takes no arm says so, the arm shown off.
  await ex.getByLabel("Export format").selectOption("csv");
  assert.ok(await ex.getByLabel("Arm for the joint trajectory").isDisabled());
  assert.doesNotMatch(await page.locator("#export-uses").textContent(), /arm/);
  const names = new Set();
  for (const [format, arm] of [["ros2-joint-trajectory", "panda"], ["ros2-joint-trajectory", "ur5"], ["ros2-joint-trajectory", "ur10"], ["urscript", "ur5"]]) {
    await ex.getByLabel("Export format").selectOption(format);
    await ex.getByLabel("Arm for the joint trajectory").selectOption(arm);
    // Placed where the arm reaches it comfortably, and the form says so.
    await page.waitForFunction(() => /^reach: all of the path, [\d.]+ rad from the nearest joint limit/.test(document.getElementById("export-reach").textContent), null, { timeout: 10000 });
    const [d] = await Promise.all([page.waitForEvent("download", { timeout: 20000 }), ex.getByRole("button", { name: "Download" }).click()]);
    assert.equal(await page.locator("#export-error").textContent(), "", `${format} for ${arm} refused`);
    names.add(d.suggestedFilename());
    assert.match(d.suggestedFilename(), new RegExp(arm));
    if (format === "urscript") {
      const text = await (await import("node:fs/promises")).readFile(await d.path(), "utf8");
      assert.match(text, /movej\(\[-?[\d.]+(, -?[\d.e-]+){5}\]/, "the first movej is a joint target");
    }
  }
  assert.equal(names.size, 4, [...names].join(" "));
  // Out of the arm's reach: URScript is refused as the joint export is.
  await ex.getByText("target frame").click();
  await ex.getByLabel("x (m)").fill("3");
  // The reach follows the frame as it is edited.
  await page.waitForFunction(() => /^reach: 0 % of the path/.test(document.getElementById("export-reach").textContent), null, { timeout: 10000 });
  await ex.getByRole("button", { name: "Download" }).click();
  await page.waitForFunction(() => document.getElementById("export-error").textContent.includes("cannot reach"));
  await page.locator("#export-form").screenshot({ path: join(shots, "export-form.png") });
  // Along the normal where the exact pose leaves the UR5's joint limits: a
  // tilt tolerance (offered only along the normal) reaches all of it, the
  // tool leaning, and the export says how far.
  await ex.getByLabel("Export format").selectOption("ros2-joint-trajectory");
  for (const [label, value] of [["x (m)", "-0.1"], ["y (m)", "-0.3"], ["z (m)", "0.3"]]) await ex.getByLabel(label, { exact: true }).fill(value);
  const tilt = ex.getByLabel("Tilt tolerance from the normal (degrees)");
  assert.ok(await tilt.isDisabled(), "a tilt only along the normal");
  await ex.getByLabel("Tool orientation").selectOption("normal");
  await page.waitForFunction(() => /^reach: \d+ % of the path/.test(document.getElementById("export-reach").textContent), null, { timeout: 10000 });
  assert.ok(await tilt.isEnabled());
  await tilt.fill("10");
  await page.waitForFunction(() => /^reach: all of the path, .*the tool leaning up to [\d.]+° from the normal/.test(document.getElementById("export-reach").textContent), null, { timeout: 10000 });
  await Promise.all([page.waitForEvent("download", { timeout: 20000 }), ex.getByRole("button", { name: "Download" }).click()]);
  await page.waitForFunction(() => /the tool leaning from the normal at \d+ of \d+ points, up to [\d.]+°/.test(document.getElementById("status").textContent), null, { timeout: 20000 });
  await page.locator("#export-form").screenshot({ path: join(shots, "export-form-tilt.png") });
});

test("the headline figure is the learner's", async ({ page }) => {
  const s = await newSession(fastAddr, "realistic", "teach-realistic");
  await page.goto(`${fastAddr}/?session=${s}`);
  for (let n = 1; n <= 5; n++) {
    await page.waitForFunction(() => !document.getElementById("start").disabled, null, { timeout: 10000 });
    await page.getByRole("button", { name: "▶ Start trial" }).click();
    await page.waitForFunction((k) => document.getElementById("status").textContent.startsWith(`trial ${k} done`), n, { timeout: 30000 });
  }
  // The history's figures, as the operator reads them.
  await page.waitForFunction(() => [...document.querySelectorAll("#history li")].filter((li) => li.textContent.includes("mean |ef|")).length === 5);
  const figures = await page.$$eval("#history li", (lis) => lis.map((li) => Number(li.textContent.match(/mean \|ef\| ([\d.e-]+) N/)?.[1])).filter((f) => Number.isFinite(f)));
  assert.equal(figures.length, 5, figures.join(" "));
  assert.ok(figures[4] <= 0.2 * figures[0], `the headline falls ≥ 80 % by trial 5: ${figures.join(" ")}`);
  // The measured figure, bias and all, beside it.
  assert.match(await page.locator("#history").textContent(), /measured 0\.[3-9]/);
  // And the force before the simulated sensor, said to be known only here.
  assert.match(await page.locator("#history").textContent(), /true 0\.\d+ N \(simulation only\)/);
  await page.locator("#suggest").waitFor({ state: "visible", timeout: 5000 });
  await page.screenshot({ path: join(shots, "learners-figure.png") });
});

test("a rename elsewhere is said as a rename and shown in the session menu", async ({ page }) => {
  const s = await newSession(addr, "door seal", "teach-one-obstacle");
  await page.goto(`${addr}/?session=${s}`);
  await page.waitForFunction((id) => document.getElementById("session-select").value === String(id), s);
  assert.equal((await json(addr, `/sessions/${s}`, "PATCH", { name: "door seal, left" })).status, 200);
  await page.waitForFunction(() => document.getElementById("status").textContent.startsWith("renamed elsewhere"), null, { timeout: 5000 }).catch(async (e) => { throw new Error(`${await statusText(page)}: ${e}`); });
  assert.equal(await statusText(page), "renamed elsewhere: “door seal, left” (was “door seal”)");
  const shown = await page.locator("#session-select option:checked").textContent();
  assert.match(shown, /door seal, left/);
});

test("a new session opens without a failed request", async ({ page }) => {
  const failed = [];
  page.on("console", (m) => { if (m.type() === "error") failed.push(m.text()); });
  page.on("response", (r) => { if (r.status() >= 400) failed.push(`${r.status()} ${r.url()}`); });
  const s = await newSession(addr, "fresh", "teach-one-obstacle");
  await page.goto(`${addr}/?session=${s}`);
  await page.waitForFunction(() => !document.getElementById("start").disabled, null, { timeout: 5000 });
  await page.waitForTimeout(500);
  assert.deepEqual(failed, [], "no request answered 4xx/5xx, nothing in the console");
});
