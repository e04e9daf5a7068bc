// Browser test of the login: a server with a token asks the page for it
// once (a wrong one is told so), then the page works through its cookie,
// the live stream included.
//
//   node frontend/e2e/login.e2e.mjs            (from the repository root)

import { launchBrowser, startServer } from "./harness.mjs";
import { mkdtempSync, mkdirSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import assert from "node:assert/strict";

const shots = process.env.SILC_SCREENSHOTS ?? "target/ui-screenshots";
mkdirSync(shots, { recursive: true });
const dir = mkdtempSync(join(tmpdir(), "silc-login-"));
const server = startServer("127.0.0.1:0", ["--db", join(dir, "silc.db"), "--token", "s3cret", "--sim-time-scale", "max", "--ui", "frontend/dist"]);
const child = server.child;
const addr = await server.ready;
// A session to see once logged in.
const created = await fetch(`${addr}/api/v1/sessions`, {
  method: "POST",
  headers: { "Content-Type": "application/json", Authorization: "Bearer s3cret" },
  body: JSON.stringify({ name: "behind the token", robot_id: 1, preset: "teach-one-obstacle" }),
});
assert.equal(created.status, 201);

const browser = await launchBrowser();
let failed = false;
try {
  const page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
  page.on("pageerror", (e) => { console.error("page error:", e); failed = true; });
  await page.goto(addr);
  const dialog = page.locator("#login-dialog");
  await dialog.waitFor({ state: "visible", timeout: 15000 });
  await dialog.getByLabel("Token").fill("wrong");
  await dialog.getByRole("button", { name: "Log in" }).click();
  await page.waitForFunction(() => document.querySelector("#login-dialog .field-error")?.textContent?.includes("not the server's token"));
  await page.screenshot({ path: join(shots, "login.png") });
  await dialog.getByLabel("Token").fill("s3cret");
  await dialog.getByRole("button", { name: "Log in" }).click();
  await dialog.waitFor({ state: "detached", timeout: 15000 });
  // The page loaded the session behind the token, and the cookie is not
  // readable by the page.
  await page.waitForFunction(() => [...document.querySelectorAll("option")].some((o) => o.textContent?.includes("behind the token")), null, { timeout: 15000 });
  assert.equal(await page.evaluate(() => document.cookie), "");
  // A trial runs and its samples arrive over the live stream.
  await page.getByRole("button", { name: /Start trial/ }).click();
  await page.waitForFunction(() => Number(document.body.dataset.liveSamples ?? 0) > 100, null, { timeout: 60000 });
  if (failed) throw new Error("the page raised an error");
  console.log("login e2e: ok");
} finally {
  await browser.close();
  child.kill();
  rmSync(dir, { recursive: true, force: true });
}
