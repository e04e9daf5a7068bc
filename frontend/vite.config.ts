import { defineConfig } from "vite";

// The server serves `dist/` at `/`; in development Vite proxies the API.
export default defineConfig({
  build: { outDir: "dist", emptyOutDir: true, target: "es2022" },
  server: {
    proxy: { "/api": { target: "http://127.0.0.1:8080", ws: true } },
  },
});
