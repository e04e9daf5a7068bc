// Browser test of the login: a server with a token asks the page for it
// once (a wrong one is told so), then the page works through its cookie,
// the live stream included.
//
//   frontend/node_modules/.bin/playwright test -c frontend/playwright.config.mjs login

import { test } from "@playwright/test";
import { mkdtempSync, mkdirSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import assert from "node:assert/strict";
import { sharedPage, shots, startServer } from "./harness.mjs";

test.describe.configure({ mode: "serial" });
mkdirSync(shots, { recursive: true });

let dir, server, addr, page;

const shared = sharedPage(test);

test.beforeAll(async ({ browser }) => {
  dir = mkdtempSync(join(tmpdir(), "silc-login-"));
  server = startServer("127.0.0.1:0", ["--db", join(dir, "silc.db"), "--token", "s3cret", "--sim-time-scale", "max", "--ui", "frontend/dist"]);
  addr = await server.ready;
  // A session to see once logged in.
  const created = await fetch(`${addr}/api/v1/sessions`, {
    method: "POST",
    headers: { "Content-Type": "application/json", Authorization: "Bearer s3cret" },
    body: JSON.stringify({ name: "behind the token", robot_id: 1, preset: "teach-one-obstacle" }),
  });
  assert.equal(created.status, 201);
  page = await shared.open(browser, { viewport: { width: 1280, height: 800 } });
  await page.goto(addr);
});

test.afterAll(async () => {
  await page?.close();
  server?.child.kill();
  if (dir) rmSync(dir, { recursive: true, force: true });
});

test("the page asks for the token, and a wrong one is told so", async () => {
  const dialog = page.locator("#login-dialog");
  await dialog.waitFor({ state: "visible", timeout: 15000 });
  await dialog.getByLabel("Token").fill("wrong");
  await dialog.getByRole("button", { name: "Log in" }).click();
  await page.waitForFunction(() => document.querySelector("#login-dialog .field-error")?.textContent?.includes("not the server's token"));
  await page.screenshot({ path: join(shots, "login.png") });
});

test("the right token opens the session behind it; the cookie is not the page's to read", async () => {
  const dialog = page.locator("#login-dialog");
  await dialog.getByLabel("Token").fill("s3cret");
  await dialog.getByRole("button", { name: "Log in" }).click();
  await dialog.waitFor({ state: "detached", timeout: 15000 });
  await page.waitForFunction(() => [...document.querySelectorAll("option")].some((o) => o.textContent?.includes("behind the token")), null, { timeout: 15000 });
  assert.equal(await page.evaluate(() => document.cookie), "");
});

test("a trial runs and its samples arrive over the live stream", async () => {
  await page.getByRole("button", { name: /Start trial/ }).click();
  await page.waitForFunction(() => Number(document.body.dataset.liveSamples ?? 0) > 100, null, { timeout: 60000 });
});
