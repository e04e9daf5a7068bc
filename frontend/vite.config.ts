import { defineConfig } from "vitest/config";

// The server serves `dist/` at `/`; in development Vite proxies the API.
export default defineConfig({
  build: { outDir: "dist", emptyOutDir: true, target: "es2022" },
  // The unit tests; the browser tests (e2e/*.spec.mjs) are @playwright/test's.
  test: { include: ["src/**/*.test.ts"] },
  server: {
    proxy: { "/api": { target: "http://127.0.0.1:8080", ws: true } },
  },
});
