// What the browser tests share: the `silc` server they start, and
// Debian's chromium through playwright-core.

import { chromium } from "playwright-core";
import { spawn } from "node:child_process";
import { createInterface } from "node:readline";

export const bin = process.env.SILC_BIN ?? "target/debug/silc";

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

/** Headless chromium (`CHROMIUM`, else Debian's). */
export function launchBrowser() {
  return chromium.launch({
    executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
    headless: true,
    args: ["--no-sandbox", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage"],
  });
}
