// Writes a large synthetic semantic mesh in the layout of `geosem run`'s mesh.ply (binary PLY,
// vertex x y z red green blue label, face vertex_indices red green blue label): an n x n grid of
// a rolling 14 m x 14 m terrain, 2 n^2 triangles, labels in bands (classes 1..8). Used by the
// browser test to orbit a ~300k-triangle mesh (n = 388: 301 088 triangles).
//   node make_grid_ply.mjs OUT.ply N
import fs from 'node:fs';

const [out, nArg] = process.argv.slice(2);
const n = Number(nArg);
if (!out || !(n >= 2)) {
  console.error('usage: node make_grid_ply.mjs OUT.ply N');
  process.exit(2);
}
// 3DRMS class colours (core/class_table.h), ids 1..8.
const COLORS = [[0, 255, 0], [255, 255, 0], [0, 0, 255], [255, 0, 0], [0, 255, 255], [255, 0, 255], [150, 75, 0], [128, 128, 128]];
const nv = (n + 1) * (n + 1), nf = 2 * n * n;
const header = `ply\nformat binary_little_endian 1.0\ncomment synthetic grid (web/test/make_grid_ply.mjs)\n` +
  `element vertex ${nv}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\n` +
  `property uchar green\nproperty uchar blue\nproperty uchar label\nelement face ${nf}\n` +
  `property list uchar int vertex_indices\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n` +
  `property uchar label\nend_header\n`;
const label = (x) => 1 + Math.min(7, Math.floor((x * 8) / (n + 1)));
const vb = Buffer.alloc(nv * 16);
let o = 0;
for (let y = 0; y <= n; ++y)
  for (let x = 0; x <= n; ++x) {
    const u = (14 * x) / n, v = (14 * y) / n;
    vb.writeFloatLE(u, o); vb.writeFloatLE(v, o + 4);
    vb.writeFloatLE(0.4 * Math.sin(u * 0.9) * Math.cos(v * 0.7) + 0.05 * Math.sin(u * 7 + v * 5), o + 8);
    const l = label(x), c = COLORS[l - 1];
    vb[o + 12] = c[0]; vb[o + 13] = c[1]; vb[o + 14] = c[2]; vb[o + 15] = l;
    o += 16;
  }
const fb = Buffer.alloc(nf * 17);
o = 0;
for (let y = 0; y < n; ++y)
  for (let x = 0; x < n; ++x) {
    const a = y * (n + 1) + x, b = a + 1, c = a + n + 1, d = c + 1;
    const l = label(x), col = COLORS[l - 1];
    for (const [i, j, k] of [[a, b, d], [a, d, c]]) {
      fb[o] = 3; fb.writeInt32LE(i, o + 1); fb.writeInt32LE(j, o + 5); fb.writeInt32LE(k, o + 9);
      fb[o + 13] = col[0]; fb[o + 14] = col[1]; fb[o + 15] = col[2]; fb[o + 16] = l;
      o += 17;
    }
  }
fs.writeFileSync(out, Buffer.concat([Buffer.from(header, 'latin1'), vb, fb]));
console.log(`${out}: ${nv} vertices, ${nf} triangles`);
