// Builds the viewer page into one folder that `render --viewer` / `swap --viewer` copy next to their
// outputs. Relative asset paths: the page is served from any folder by a plain static server.
import { defineConfig } from 'vite';

export default defineConfig({
  root: 'src',
  base: './',
  build: {
    outDir: process.env.GH_VIEWER_OUT_DIR || '../dist',
    emptyOutDir: true,
    // One script file and no source maps: the bundle is copied into every output folder.
    sourcemap: false,
    chunkSizeWarningLimit: 4096,
    modulePreload: false,
  },
  logLevel: 'warn',
});
