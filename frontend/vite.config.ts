import preact from "@preact/preset-vite";
import { defineConfig } from "vitest/config";

// `npm run dev` proxies /api to a backend started with `backseat serve` (default port 8000)
// so the session cookie stays same-origin, as it is when FastAPI serves frontend/dist.
const apiTarget = process.env.BACKSEAT_API_URL ?? "http://127.0.0.1:8000";

export default defineConfig({
  plugins: [preact()],
  build: { outDir: "dist", emptyOutDir: true, sourcemap: true },
  server: { proxy: { "/api": { target: apiTarget, changeOrigin: false, ws: true } } }, // ws: the Drive page's socket
  test: { environment: "node", include: ["src/**/*.test.ts"] },
});
