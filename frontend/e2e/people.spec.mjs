// Browser test of people and roles: a server with accounts (`silc user
// add`) asks for a name and password; an operator's page runs and stops
// trials but shows no Accept, no new session, no export; an engineer's
// accepts and exports; the audit names each person.
//
//   frontend/node_modules/.bin/playwright test -c frontend/playwright.config.mjs people

import { test } from "@playwright/test";
import { spawnSync } from "node:child_process";
import { mkdtempSync, mkdirSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import assert from "node:assert/strict";
import { bin, sharedPage, shots, startServer } from "./harness.mjs";

test.describe.configure({ mode: "serial" });
mkdirSync(shots, { recursive: true });

let dir, db, server, addr, operator, engineer, erinToken;

const opPage = sharedPage(test);
const engPage = sharedPage(test);

function user(args, input = "") {
  const out = spawnSync(bin, ["user", ...args, "--db", db], { input, encoding: "utf8" });
  assert.equal(out.status, 0, out.stderr);
  return out.stdout.trim();
}

async function logIn(page, name, password) {
  await page.goto(addr);
  const dialog = page.locator("#login-dialog");
  await dialog.waitFor({ state: "visible", timeout: 15000 });
  await dialog.getByLabel("Name").fill(name);
  await dialog.getByLabel("Password").fill(password);
  await dialog.getByRole("button", { name: "Log in" }).click();
  await dialog.waitFor({ state: "detached", timeout: 15000 });
  await page.waitForFunction((n) => document.getElementById("who").textContent.startsWith(n), name);
  await page.waitForFunction(() => [...document.querySelectorAll("#session-select option")].some((o) => o.textContent.includes("glue bead")), null, { timeout: 15000 });
}

test.beforeAll(async () => {
  dir = mkdtempSync(join(tmpdir(), "silc-people-"));
  db = join(dir, "silc.db");
  user(["add", "oscar", "--role", "operator"], "oscar's password\n");
  user(["add", "erin", "--role", "engineer"], "erin's password\n");
  erinToken = user(["token", "erin"]);
  server = startServer("127.0.0.1:0", ["--db", db, "--sim-time-scale", "max", "--ui", "frontend/dist"]);
  addr = await server.ready;
  // The engineer's script makes the session the operator runs.
  const created = await fetch(`${addr}/api/v1/sessions`, {
    method: "POST",
    headers: { "Content-Type": "application/json", Authorization: `Bearer ${erinToken}` },
    body: JSON.stringify({ name: "glue bead", robot_id: 1, preset: "surface-fd0" }),
  });
  assert.equal(created.status, 201);
});

test.afterAll(async () => {
  await operator?.close();
  await engineer?.close();
  server?.child.kill();
  if (dir) rmSync(dir, { recursive: true, force: true });
});

test("a wrong password is told so, and nothing of the page is shown without a login", async ({ browser }) => {
  operator = await opPage.open(browser, { viewport: { width: 1280, height: 800 } });
  await operator.goto(addr);
  const dialog = operator.locator("#login-dialog");
  await dialog.waitFor({ state: "visible", timeout: 15000 });
  await dialog.getByLabel("Name").fill("oscar");
  await dialog.getByLabel("Password").fill("not it at all");
  await dialog.getByRole("button", { name: "Log in" }).click();
  await operator.waitForFunction(() => document.querySelector("#login-dialog .field-error")?.textContent?.includes("wrong name or password"));
  await operator.screenshot({ path: join(shots, "login-name.png") });
});

test("an operator runs a trial; no Accept, no new session, no export in sight", async () => {
  const dialog = operator.locator("#login-dialog");
  await dialog.getByLabel("Password").fill("oscar's password");
  await dialog.getByRole("button", { name: "Log in" }).click();
  await dialog.waitFor({ state: "detached", timeout: 15000 });
  await operator.waitForFunction(() => document.getElementById("who").textContent === "oscar · operator");
  await operator.waitForFunction(() => [...document.querySelectorAll("#session-select option")].some((o) => o.textContent.includes("glue bead")), null, { timeout: 15000 });
  for (const hidden of ["Accept path…", "New session…", "Reset…", "Download", "Run sweep", "Apply changes"]) {
    assert.equal(await operator.getByRole("button", { name: hidden }).isVisible(), false, `${hidden} is shown to an operator`);
  }
  assert.equal(await operator.locator("#export-form").isVisible(), false);
  // The keyboard's A does not accept either.
  await operator.locator("body").press("a");
  assert.equal(await operator.locator("#accept-dialog").isVisible(), false);
  await operator.getByRole("button", { name: /Start trial/ }).click();
  await operator.locator("#history li").first().waitFor();
  await operator.waitForFunction(() => document.querySelector("#history li")?.textContent?.includes("completed"), null, { timeout: 60000 });
  await operator.screenshot({ path: join(shots, "operator.png") });
});

test("an engineer accepts and exports the path", async ({ browser }) => {
  engineer = await engPage.open(browser, { viewport: { width: 1280, height: 800 } });
  await logIn(engineer, "erin", "erin's password");
  assert.equal(await engineer.locator("#who").textContent(), "erin · engineer");
  await engineer.getByRole("button", { name: "Accept path…" }).click();
  await engineer.locator("#accept-form").getByLabel("Name").fill("bead 1");
  await engineer.locator("#accept-form").getByRole("button", { name: "Accept" }).click();
  await engineer.waitForFunction(() => document.getElementById("status").textContent.startsWith("accepted as version 1"));
  const [download] = await Promise.all([engineer.waitForEvent("download"), engineer.getByRole("button", { name: "Download" }).click()]);
  assert.ok(download.suggestedFilename().length > 0);
  await engineer.screenshot({ path: join(shots, "engineer.png") });
});

test("the audit names the person who did each thing; logging out ends the login", async () => {
  const events = await (await fetch(`${addr}/api/v1/events?session_id=1`, { headers: { Authorization: `Bearer ${erinToken}` } })).json();
  const by = (kind) => events.find((e) => e.kind === kind)?.person;
  assert.equal(by("trial_started"), "oscar");
  assert.equal(by("accept"), "erin");
  await operator.getByRole("button", { name: "Log out" }).click();
  await operator.locator("#login-dialog").waitFor({ state: "visible", timeout: 15000 });
});
