// The browser tests (frontend/e2e/*.spec.mjs) on Debian's chromium through
// @playwright/test: each step of a page's story a test of its own, named
// in the report; the steps of one file in order on one server. Run from
// the repository root (the tests start target/debug/silc and serve
// frontend/dist):
//
//   frontend/node_modules/.bin/playwright test -c frontend/playwright.config.mjs [file]

import { defineConfig } from "@playwright/test";

export default defineConfig({
  testDir: "e2e",
  testMatch: "*.spec.mjs",
  // One file at a time: each starts its own servers, and 2 cores are shared.
  workers: 1,
  fullyParallel: false,
  // A step waits for trials, sweeps and restarts of its own.
  timeout: 180_000,
  expect: { timeout: 15_000 },
  retries: 0,
  reporter: [["list"]],
  outputDir: "../target/playwright",
  use: {
    // A wait without a timeout of its own fails after a minute, naming its step.
    actionTimeout: 60_000,
    viewport: { width: 1280, height: 800 },
    screenshot: "only-on-failure",
    launchOptions: {
      executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
      args: ["--no-sandbox", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage"],
    },
  },
});
