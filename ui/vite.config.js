// The dashboard is served by the API under /ui (app/main.py mounts ui/dist there).
import { defineConfig } from 'vite';

export default defineConfig({
  base: '/ui/',
  build: {
    outDir: 'dist',
    emptyOutDir: true,
    chunkSizeWarningLimit: 1200, // three.js alone is ~700 kB; the viewer is its own chunk, loaded on the job page
  },
  server: {
    // `npm run dev`: the page on vite's port, the API on the usual one
    proxy: { '/v1': 'http://127.0.0.1:8000' },
  },
});
