// What the browser tests share: the `silc` server they start, the page a
// file's steps go through, and Debian's chromium for what runs outside
// @playwright/test (the frame benchmark).

import { chromium } from "playwright-core";
import { spawn } from "node:child_process";
import { createInterface } from "node:readline";

export const bin = process.env.SILC_BIN ?? "target/debug/silc";

/** Where the screenshots of each main view go. */
export const shots = process.env.SILC_SCREENSHOTS ?? "target/ui-screenshots";

/**
 * Starts `silc serve --addr LISTEN ARGS…`; `ready` resolves to the address
 * it says it listens on.
 */
export function startServer(listen, args) {
  const child = spawn(bin, ["serve", "--addr", listen, ...args], { stdio: ["ignore", "ignore", "pipe"] });
  const ready = new Promise((resolve, reject) => {
    createInterface({ input: child.stderr }).on("line", (l) => {
      const m = l.match(/silc listening on (http:\/\/\S+)/);
      if (m) resolve(m[1]);
    });
    child.on("exit", (c) => reject(new Error(`server exited ${c}`)));
  });
  return { child, ready };
}

/**
 * The page the steps of a file share, opened in `beforeAll` with
 * `open(browser, options)`: what it raises fails the step it raised it in,
 * and a failing step says the page's status line and keeps a screenshot.
 * Call it where the file's tests are declared (hooks are declared there).
 */
export function sharedPage(test) {
  const raised = [];
  let page = null;
  test.afterEach(async ({}, info) => {
    if (!page) return;
    if (info.status !== info.expectedStatus) {
      await info.attach("page", { body: await page.screenshot().catch(() => Buffer.from("")), contentType: "image/png" });
      console.error(`${info.title}: status:`, await page.locator("#status").textContent().catch(() => "?"));
    }
    const errors = raised.splice(0);
    if (errors.length > 0) throw new Error(`the page raised: ${errors.join("; ")}`);
  });
  return {
    async open(browser, options) {
      page = await browser.newPage(options);
      page.on("pageerror", (e) => raised.push(String(e)));
      // The page's own errors (a refused request it shows is not one).
      page.on("console", (m) => {
        if (m.type() === "error" && !m.text().startsWith("Failed to load resource")) console.error("console:", m.text());
      });
      return page;
    },
  };
}

/** As [`sharedPage`], for tests that each have a page of their own (`{ page }`). */
export function watchPage(test) {
  const raised = new WeakMap();
  test.beforeEach(async ({ page }) => {
    const errors = [];
    raised.set(page, errors);
    page.on("pageerror", (e) => errors.push(String(e)));
  });
  test.afterEach(async ({ page }, info) => {
    if (info.status !== info.expectedStatus) {
      console.error(`${info.title}: status:`, await page.locator("#status").textContent().catch(() => "?"));
    }
    const errors = raised.get(page) ?? [];
    if (errors.length > 0) throw new Error(`the page raised: ${errors.join("; ")}`);
  });
}

/** Headless chromium (`CHROMIUM`, else Debian's), for scripts outside the test runner. */
export function launchBrowser() {
  return chromium.launch({
    executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
    headless: true,
    args: ["--no-sandbox", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage"],
  });
}
