// Bundles src/viewer.js (three.js included) into one minified script: node build.mjs OUT.js
import * as esbuild from 'esbuild';

const out = process.argv[2] || 'dist/viewer.js';
await esbuild.build({
  entryPoints: [new URL('./src/viewer.js', import.meta.url).pathname],
  bundle: true,
  minify: true,
  format: 'iife',
  target: 'es2020',
  outfile: out,
  logLevel: 'warning',
  legalComments: 'eof',
});
