// Browser test of the operator's page at the robot's side: the empty state,
// plain field errors (several at once, nothing sent), the robot's state, a
// trial's trail, Stop visible at 1024×768 after scrolling and on Escape, a
// parameter edit between trials stored and undone, charts linked to the
// workspace, a replay scrubbed, an export refused with its unreachable
// point marked, distinct ROS 2 file names, the shortcuts' help, a surface
// drawn (and none on a bridge robot), the realistic surface preset's
// in-trial feedback and lead kept from an untouched form and a share out of
// 0–1 refused beside its field. One page through the steps in order.
// Screenshots at 1440×900 and 1024×768 of the empty state, a running trial,
// five trials, the export error and the lab go to target/ui-screenshots/
// (see frontend/README.md).
//
//   frontend/node_modules/.bin/playwright test -c frontend/playwright.config.mjs operator

import { test } from "@playwright/test";
import { spawn } from "node:child_process";
import { mkdtempSync, mkdirSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import assert from "node:assert/strict";
import { bin, sharedPage, shots, startServer } from "./harness.mjs";

test.describe.configure({ mode: "serial" });
mkdirSync(shots, { recursive: true });

const sizes = { wide: { width: 1440, height: 900 }, tablet: { width: 1024, height: 768 } };
let dir, server, addr, page, driver, form, pf, create, both, status, realistic;
const get = async (p) => (await fetch(`${addr}/api/v1${p}`)).json();

const shared = sharedPage(test);

test.beforeAll(async ({ browser }) => {
  dir = mkdtempSync(join(tmpdir(), "silc-op-"));
  server = startServer("127.0.0.1:0", ["--db", join(dir, "silc.db"), "--sim-time-scale", "2", "--robot", "sim,bridge:127.0.0.1:0", "--ui", "frontend/dist"]);
  addr = await server.ready;
  page = await shared.open(browser, { viewport: sizes.wide, acceptDownloads: true });
  /** Both sizes' screenshots of what is shown now; `scroll` puts an element in view first. */
  both = async (name, scroll) => {
    for (const [size, vp] of Object.entries(sizes)) {
      await page.setViewportSize(vp);
      if (scroll) await page.locator(scroll).scrollIntoViewIfNeeded();
      await page.waitForTimeout(150);
      await page.screenshot({ path: join(shots, `${name}-${vp.width}x${vp.height}.png`) });
      void size;
    }
    await page.setViewportSize(sizes.wide);
  };
  status = () => page.locator("#status").textContent();
  await page.goto(addr);
});

test.afterAll(async () => {
  driver?.kill();
  await page?.close();
  server?.child.kill();
  if (dir) rmSync(dir, { recursive: true, force: true });
});

test("the empty state: nothing to start, and the page says how to begin", async () => {
  // 9. The empty state: nothing to start, and the page says how to begin.
  await page.locator("#empty").waitFor();
  assert.ok(await page.locator("#start").isDisabled(), "Start is disabled without a session");
  assert.match(await page.locator("#start-hint").textContent(), /No session yet/);
  await both("empty");
});

test("several plain field errors at once; nothing is sent", async () => {
  // 9. Several plain field errors at once; nothing is sent.
  await page.keyboard.press("n");
  form = page.locator("#session-form");
  await form.waitFor();
  await form.getByLabel("Preset").selectOption("teach-one-obstacle");
  await form.getByLabel("λ (m/N)").fill("");
  await form.getByLabel("m (kg)").fill("-1");
  await form.getByLabel("Q-filter (m)").fill("abc");
  await form.getByRole("button", { name: "Create" }).click();
  await form.locator(".field-error").nth(2).waitFor();
  const errors = await form.locator(".field-error").allTextContents();
  assert.ok(errors.length >= 3, `several errors at once: ${errors}`);
  assert.ok(errors.includes("λ (m/N) needs a number"), errors.join(" | "));
  assert.ok(errors.includes("m (kg) must be greater than 0"), errors.join(" | "));
  assert.ok(errors.every((e) => !/invalid type|line \d+ column/.test(e)), errors.join(" | "));
  assert.equal((await get("/sessions")).length, 0, "nothing was sent");
  await page.screenshot({ path: join(shots, "field-errors.png") });
  await form.getByLabel("Preset").selectOption("surface-fd1");
  await form.getByLabel("Preset").selectOption("teach-one-obstacle");
  await form.getByLabel("Q-filter (m)").fill("0.3");
  await form.getByLabel("Name").fill("at the robot");
  await form.getByRole("button", { name: "Create" }).click();
  await page.locator("#session-dialog").waitFor({ state: "hidden" });
  await page.waitForFunction(() => !document.getElementById("start").disabled);
  assert.equal(await page.locator("#robot-link").textContent(), "simulated");
  assert.equal(await page.locator("#robot-state").textContent(), "idle");
});

test("a trial from its shortcut: the robot running, its trail drawn", async () => {
  // 4 and 7. A trial started with its shortcut: the robot is running, its trail is drawn.
  await page.locator("body").press("s");
  await page.waitForFunction(() => document.getElementById("robot-state").textContent === "running");
  await page.waitForFunction(() => Number(document.body.dataset.trailPoints ?? 0) > 150, null, { timeout: 20000 });
  const orange = await page.evaluate(() => {
    const c = document.getElementById("workspace");
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) if (d[i] > 200 && d[i + 1] > 100 && d[i + 1] < 150 && d[i + 2] < 60) n++;
    return n;
  });
  assert.ok(orange > 200, `the trail is drawn (${orange} orange pixels)`);
  await both("running");
});

test("at 1024×768 Stop is on screen and on top; Escape stops; a banner keeps the layout", async () => {
  // 6. At 1024×768, after scrolling the page and the side panel, Stop is on screen and on top; the force chart is beside the workspace.
  await page.setViewportSize(sizes.tablet);
  await page.mouse.wheel(0, 2000);
  await page.locator(".side").evaluate((e) => e.scrollTo(0, e.scrollHeight));
  await page.evaluate(() => window.scrollTo(0, document.body.scrollHeight));
  const onTop = await page.evaluate(() => {
    const b = document.getElementById("stop").getBoundingClientRect();
    const el = document.elementFromPoint(b.left + b.width / 2, b.top + b.height / 2);
    return b.top >= 0 && b.bottom <= innerHeight && b.left >= 0 && b.right <= innerWidth && !!el?.closest("#stop");
  });
  assert.ok(onTop, "Stop is visible and on top after scrolling at 1024×768");
  const chart = await page.locator("#force-time").boundingBox();
  const ws = await page.locator("#workspace").boundingBox();
  assert.ok(chart.y + chart.height <= 768 && ws.y >= 0, `the force chart is on screen with the workspace: ${JSON.stringify({ chart, ws })}`);
  // Escape stops.
  await page.keyboard.press("Escape");
  await page.waitForFunction(() => ["holding", "held at a limit", "fault", "idle"].includes(document.getElementById("robot-state").textContent), null, { timeout: 20000 });
  const t1 = await get("/sessions/1/trials/1");
  assert.notEqual(t1.status, "running");
  // A banner does not push the layout.
  await page.waitForTimeout(500);
  const wsBefore = await page.locator("#workspace").boundingBox();
  await page.evaluate(() => { document.getElementById("alert").hidden = false; document.getElementById("suggest").hidden = false; });
  assert.deepEqual(await page.locator("#workspace").boundingBox(), wsBefore, "banners overlay, the layout stays");
  await page.evaluate(() => { document.getElementById("alert").hidden = true; document.getElementById("suggest").hidden = true; });
  await page.setViewportSize(sizes.wide);
});

test("a parameter edit between trials: checked, stored, in the history, undone", async () => {
  // 4. A parameter edit between trials: checked in the page (two errors at
  // once), then stored, in the change history, and undone.
  pf = page.locator("#params-form");
  await pf.getByLabel("λ (m/N)").fill("0.1");
  await pf.getByLabel("m (kg)").fill("");
  await pf.getByLabel("c (N·s/m)").fill("-2");
  await pf.getByRole("button", { name: "Apply changes" }).click();
  await pf.locator(".field-error").nth(1).waitFor();
  assert.deepEqual(await pf.locator(".field-error").allTextContents(), ["m (kg) needs a number", "c (N·s/m) must be greater than 0"]);
  assert.equal((await get("/sessions/1")).scenario.learning_rate_m_n, 0.08, "nothing sent");
  await pf.getByLabel("m (kg)").fill("1");
  await pf.getByLabel("c (N·s/m)").fill("6");
  await pf.getByLabel("deadband (N)").fill("off");
  await pf.getByRole("button", { name: "Apply changes" }).click();
  await page.waitForFunction(() => document.getElementById("status").textContent.startsWith("parameters changed"));
  const edited = await get("/sessions/1");
  assert.equal(edited.scenario.learning_rate_m_n, 0.1);
  assert.equal(edited.scenario.robustness.force_deadband_n, null);
  assert.equal(edited.scenario.robustness.q_filter_m, 0.3, "the other robustness options kept");
  // The history says every field changed, old → new.
  await page.locator("#changes li").filter({ hasText: "λ (m/N) 0.08 → 0.1" }).first().waitFor({ state: "attached" });
  assert.match(await page.locator("#changes li").first().textContent(), /deadband \(N\) [\d.]+ → off/);
  await page.getByRole("button", { name: /Undo change/ }).click();
  await page.waitForFunction(() => document.getElementById("status").textContent.startsWith("undone"));
  assert.equal((await get("/sessions/1")).scenario.learning_rate_m_n, 0.08, "undone");
  await page.waitForFunction(() => document.querySelector("#params-form [name=learning_rate_m_n]").value === "0.08");
});

test("five trials: the bars read apart, every sample charted, the hover mark, a replay scrubbed", async () => {
  // Five trials.
  for (let n = 2; n <= 6; n++) {
    await page.getByRole("button", { name: "▶ Start trial" }).click();
    await page.waitForFunction((k) => document.getElementById("status").textContent.startsWith(`trial ${k} done`), n, { timeout: 40000 });
  }
  // 8. The bars' values read apart; the charts' data has every sample received.
  const values = (await page.locator("#bars").getAttribute("data-values")).split(" ").map(Number);
  const labels = (await page.locator("#bars").getAttribute("data-labels")).split(" ").map(Number);
  const trials = await get("/sessions/1/trials");
  assert.ok(values.length >= 5, `bars: ${values}`);
  values.forEach((v, i) => {
    const mean = trials.find((t) => t.number === labels[i]).mean_abs_force_error_n;
    assert.ok(Math.abs(v - mean) <= 0.05 * mean, `bar ${labels[i]} reads ${v} for ${mean} N`);
  });
  assert.equal(await page.locator("#bars").getAttribute("data-scale"), "log", "bars across decades on a log scale");
  await page.locator("#suggest").waitFor();
  await both("five-trials");

  // 8. Hovering s on the chart marks that point on the workspace.
  const over = await page.locator("#force-s .u-over").boundingBox();
  await page.mouse.move(over.x + over.width * 0.5, over.y + over.height * 0.5);
  await page.waitForFunction(() => document.getElementById("workspace").dataset.mark !== "");
  const marked = Number(await page.locator("#workspace").getAttribute("data-mark"));
  assert.ok(marked > 0.1 && marked < 0.3, `the chart's s marked on the workspace: ${marked}`);
  await page.screenshot({ path: join(shots, "chart-hover-marks-workspace.png") });
  // A replayed trial scrubbed.
  await page.getByRole("button", { name: "replay trial 3" }).click();
  await page.locator("#scrub").waitFor();
  await page.locator("#scrub").fill("1500");
  await page.waitForFunction(() => document.getElementById("scrub-at").textContent.startsWith("t "));
  await page.waitForFunction(() => Number(document.getElementById("workspace").dataset.mark) > 0);
});

test("accept; distinct ROS 2 file names; an export out of reach marked", async () => {
  // 10. Accept (its shortcut), then the ROS 2 files get distinct names.
  await page.evaluate(() => document.activeElement?.blur());
  await page.keyboard.press("a");
  // The dialog says which trial's path it keeps, and how well it did.
  const latest = (await get(`/sessions/${Number(await page.locator("#session-select").inputValue())}/trials`)).filter((t) => t.kind === "learning" && t.status === "completed").pop();
  assert.match(await page.locator("#accept-from").textContent(), new RegExp(`^The path trial ${latest.number} learned: its mean \\|force error\\| [\\d.e-]+ N, (above|within) the accept threshold`));
  await page.locator("#accept-form").getByRole("button", { name: "Accept" }).click();
  await page.waitForFunction(() => document.getElementById("status").textContent.startsWith("accepted as version 1"));
  const ex = page.locator("#export-form");
  const names = [];
  for (const format of ["ros2-path", "ros2-joint-trajectory"]) {
    await ex.getByLabel("Export format").selectOption(format);
    const [d] = await Promise.all([page.waitForEvent("download"), ex.getByRole("button", { name: "Download" }).click()]);
    names.push(d.suggestedFilename());
  }
  assert.deepEqual(names, ["silc-session1-v1-path.yaml", "silc-session1-v1-joints.yaml"]);
  // 9. An export out of the arm's reach: the error beside the form, the point marked on the workspace.
  await ex.getByLabel("Arm for the joint trajectory").selectOption("six-joint-demo");
  await ex.getByText("target frame").click();
  await ex.getByLabel("x (m)").fill("2");
  await ex.getByRole("button", { name: "Download" }).click();
  await page.waitForFunction(() => document.getElementById("export-error").textContent.includes("cannot reach"));
  assert.doesNotMatch(await status(), /cannot reach/, "the header is not where the export's error goes");
  await page.waitForFunction(() => document.getElementById("workspace").dataset.unreachable !== "");
  // Every point the arm cannot reach is marked, as many as the message says.
  const ringed = Number(await page.locator("#workspace").getAttribute("data-unreachable-count"));
  const said = Number((await page.locator("#export-error").textContent()).match(/cannot reach (\d+) point/)[1]);
  assert.ok(ringed > 1 && ringed === said, `${ringed} marked, ${said} said`);
  await both("export-error", "#export-error");
});

test("the shortcuts' help", async () => {
  // 10. The shortcuts' help.
  await page.evaluate(() => document.activeElement?.blur());
  await page.keyboard.press("?");
  await page.locator("#help-dialog").waitFor();
  assert.match(await page.locator("#help-dialog").textContent(), /Start a trial/);
  await page.keyboard.press("Escape");
  await page.locator("#help-dialog").waitFor({ state: "hidden" });
});

test("the lab: a sweep, its heat map and summary", async () => {
  // The lab: a sweep, its heat map and summary.
  const sf = page.locator("#sweep-form");
  await sf.getByLabel("variants").fill("500");
  await sf.getByLabel("Sweep backend").selectOption("cpu");
  await sf.getByRole("button", { name: "Run sweep" }).click();
  await page.waitForFunction(() => document.getElementById("sweep-summary").textContent.includes("Recommended λ"), null, { timeout: 90000 });
  await both("lab", "#heatmap");
});

test("a surface drawn on the simulated robot", async () => {
  // 7. A surface preset on the simulated robot: the surface is drawn; on a bridge robot (no world) nothing.
  create = async (name, robot, preset) => {
    await page.getByRole("button", { name: /New session/ }).click();
    await form.getByLabel("Name").fill(name);
    await form.getByLabel("Robot").selectOption({ label: robot });
    await form.getByLabel("Preset").selectOption(preset);
    await form.getByRole("button", { name: "Create" }).click();
    await page.locator("#session-dialog").waitFor({ state: "hidden" });
    await page.waitForFunction((n) => document.getElementById("session-select").selectedOptions[0]?.dataset.name === n, name);
  };
  await create("pressing", "sim (sim)", "surface-fd1");
  await page.waitForFunction(() => document.getElementById("workspace").dataset.surface === "drawn");
  assert.match(await page.locator("#ws-legend").textContent(), /surface/);
  await page.screenshot({ path: join(shots, "surface.png") });
});

test("the realistic surface preset from an untouched form keeps its share and lead", async () => {
  // 9. The realistic surface preset from an untouched form: its learning
  // between trials (share 0) and its phase lead kept, shown in the summary.
  await create("realistic cell", "sim (sim)", "surface-realistic");
  realistic = (await get("/sessions")).find((x) => x.name === "realistic cell");
  assert.equal(realistic.scenario.robustness.in_trial_feedback, 0, JSON.stringify(realistic.scenario.robustness));
  assert.equal(realistic.scenario.robustness.learning_lead_s, 0.02, JSON.stringify(realistic.scenario.robustness));
  await page.waitForFunction(() => document.getElementById("session-params").textContent.includes("in-trial feedback 0, lead 0.02 s"));
  await page.waitForFunction(() => document.querySelector("#params-form [name=in_trial_feedback]").value === "0");
  assert.equal(await pf.getByLabel("lead (s)").inputValue(), "0.02");
});

test("a share above 1 refused beside its field in both forms; the form fits at 1024×768", async () => {
  // A share above 1: the error beside the field, nothing sent (in both forms).
  const sessionsBefore = (await get("/sessions")).length;
  await page.getByRole("button", { name: /New session/ }).click();
  await form.getByLabel("Name").fill("too much feedback");
  await form.getByLabel("Preset").selectOption("surface-realistic");
  assert.equal(await form.getByLabel("in-trial feedback (0–1)").inputValue(), "0", "the preset's share filled in");
  assert.equal(await form.getByLabel("lead (s)").inputValue(), "0.02", "the preset's lead filled in");
  await form.getByLabel("in-trial feedback (0–1)").fill("1.5");
  await form.getByRole("button", { name: "Create" }).click();
  const beside = form.locator("[name=in_trial_feedback] + .field-error");
  await beside.waitFor();
  assert.equal(await beside.textContent(), "in-trial feedback (0–1) must be a number from 0 to 1, or off");
  assert.equal(await form.locator(".field-error").count(), 1, (await form.locator(".field-error").allTextContents()).join(" | "));
  assert.equal((await get("/sessions")).length, sessionsBefore, "nothing was sent");
  // The form, its robustness fields and Create fit at 1024×768.
  await page.setViewportSize(sizes.tablet);
  await page.waitForTimeout(150);
  await page.screenshot({ path: join(shots, "new-session-1024x768.png") });
  const create1024 = await form.getByRole("button", { name: "Create" }).boundingBox();
  const share1024 = await form.getByLabel("in-trial feedback (0–1)").boundingBox();
  assert.ok(share1024.x + share1024.width <= 1024 && create1024.y + create1024.height <= 768, `the form fits at 1024×768: ${JSON.stringify({ share1024, create1024 })}`);
  await page.setViewportSize(sizes.wide);
  await page.locator("#session-cancel").click();
  await page.locator("#session-dialog").waitFor({ state: "hidden" });
  await pf.getByLabel("in-trial feedback (0–1)").fill("1.5");
  await pf.getByRole("button", { name: "Apply changes" }).click();
  await pf.locator("[name=in_trial_feedback] + .field-error").waitFor();
  assert.equal(await pf.locator("[name=in_trial_feedback] + .field-error").textContent(), "in-trial feedback (0–1) must be a number from 0 to 1, or off");
  await both("params-form", "#params-form");
  assert.equal((await get(`/sessions/${realistic.id}`)).updated_at, realistic.updated_at, "nothing was sent");
  await pf.getByLabel("in-trial feedback (0–1)").fill("0");
});

test("a bridge robot: no surface, no start until its driver connects", async () => {
  await create("on the cell", "bridge-1 (bridge)", "surface-fd1");
  await page.waitForFunction(() => document.getElementById("robot-link").textContent === "driver not connected");
  assert.equal(await page.locator("#workspace").getAttribute("data-surface"), "", "no surface without a world");
  // No trial starts on a real robot that does not answer; the hint says why.
  assert.equal(await page.locator("#start").isDisabled(), true, "start on a robot that does not answer");
  assert.match(await page.locator("#start-hint").textContent(), /driver not connected: a trial starts once it answers/);
  // 4. A driver connects: the robot's panel says so, and a trial may start.
  const robots = await get("/robots");
  const bridge = robots.find((r) => r.kind === "bridge");
  driver = spawn(bin, ["robot-sim", "--connect", bridge.address, "--scenario", "surface-fd1"], { stdio: "ignore" });
  await page.waitForFunction(() => document.getElementById("robot-link").textContent === "driver connected", null, { timeout: 15000 });
  assert.equal(await page.locator("#robot-link").getAttribute("data-state"), "connected");
  await page.waitForFunction(() => !document.getElementById("start").disabled, null, { timeout: 5000 });
});

test("a robot's name is text, never markup; a Franka arm is offered a teaching preset", async () => {
  // 5. A robot's name is text, never markup; a Franka arm is offered a
  // teaching preset (a surface task is not for it yet).
  const post = (body) => fetch(`${addr}/api/v1/robots`, { method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify(body) });
  const hostile = `<img src=x onerror="window.__xss=1">`;
  assert.equal((await post({ kind: "sim", name: hostile })).status, 201);
  assert.equal((await post({ kind: "franka", name: "fr3", address: "127.0.0.1:1" })).status, 201);
  await page.getByRole("button", { name: /New session/ }).click();
  await page.locator("#session-dialog").waitFor({ state: "visible" });
  await form.getByLabel("Robot").locator("option", { hasText: "fr3 (franka)" }).waitFor({ state: "attached" });
  const offered = await form.getByLabel("Robot").locator("option").allTextContents();
  assert.ok(offered.includes(`${hostile} (sim)`), offered.join(" | "));
  assert.equal(await page.evaluate(() => window.__xss), undefined, "a robot's name ran as markup");
  await form.getByLabel("Preset").selectOption("surface-fd0");
  await form.getByLabel("Robot").selectOption({ label: "fr3 (franka)" });
  const picked = await form.getByLabel("Preset").inputValue();
  assert.ok(!picked.startsWith("surface"), `a Franka arm got ${picked}`);
  assert.match(await page.locator("#preset-description").textContent(), /Picked for fr3: surface presets are not for a franka robot yet/);
  await page.locator("#session-cancel").click();
});
