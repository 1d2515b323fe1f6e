// Opens a generated report in headless Chromium (Debian /usr/bin/chromium through playwright-core;
// WebGL via SwiftShader) and checks it: no console errors, the WebGL canvas drew non-background
// pixels in each colour mode, the triangle count shown equals the PLY's, class toggles change
// what is drawn; keeps screenshots and prints orbit frame times. With --expect-lod (a mesh large
// enough for the level of detail): a drag draws the coarse level and the full mesh is drawn again
// when it ends, the shown triangle count stays the PLY's meanwhile, and a scripted orbit is timed
// on both levels (frame_ms_full_*: still-level orbit, the "before"; frame_ms_lod_*: moving).
//   node report_e2e.mjs REPORT_DIR MESH.PLY ARTIFACT_DIR [--orbit N] [--expect-lod]
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { chromium } from 'playwright-core';

const [reportDir, plyPath, artDir, ...rest] = process.argv.slice(2);
const orbitAt = rest.indexOf('--orbit');
const orbitFrames = orbitAt >= 0 ? Number(rest[orbitAt + 1]) : 30;
const expectLod = rest.includes('--expect-lod');
if (!reportDir || !plyPath || !artDir) {
  console.error('usage: node report_e2e.mjs REPORT_DIR MESH.PLY ARTIFACT_DIR [--orbit N]');
  process.exit(2);
}
const failures = [];
const check = (ok, what) => {
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}`);
  if (!ok) failures.push(what);
};

const header = fs.readFileSync(plyPath).subarray(0, 8192).toString('latin1');
const plyFaces = Number((header.match(/element face (\d+)/) || [])[1]);
const runs = fs.readdirSync(path.join(reportDir, 'data')).filter((f) => /^run\d+\.js$/.test(f)).length;

const userDataDir = fs.mkdtempSync(path.join(os.tmpdir(), 'geosem-chromium-'));
const t0 = Date.now();
const context = await chromium.launchPersistentContext(userDataDir, {
  executablePath: process.env.GEOSEM_CHROMIUM || '/usr/bin/chromium',
  headless: true,
  viewport: { width: 1280, height: 900 },
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--disable-background-networking',
         '--disable-component-update', '--disable-sync', '--no-first-run', '--use-angle=swiftshader',
         '--enable-unsafe-swiftshader'],
});
let summary = {};
try {
  const page = context.pages()[0] || (await context.newPage());
  const errors = [];
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  page.on('pageerror', (e) => errors.push(String(e)));
  // Anything but file:// would be a network fetch: count them.
  const remote = [];
  page.on('request', (r) => { if (!r.url().startsWith('file://') && !r.url().startsWith('data:')) remote.push(r.url()); });
  const tLoad = Date.now();
  await page.goto('file://' + path.resolve(reportDir, 'index.html'));
  await page.waitForFunction(() => document.body.dataset.viewerReady === '1', null, { timeout: 120000 });
  const loadMs = Date.now() - tLoad;
  check(remote.length === 0, `no network requests (${remote.join(' ') || 'none'})`);
  for (let k = 0; k < runs; ++k) {
    const shown = Number(await page.textContent(`#tri-count-${k}`));
    check(shown === plyFaces, `run ${k}: triangle count shown ${shown} == PLY ${plyFaces}`);
    const frac = await page.evaluate((k) => window.geosemViewer.nonBackgroundFraction(k), k);
    check(frac > 0.02, `run ${k}: canvas drew non-background pixels (${(100 * frac).toFixed(1)} %)`);
  }
  await page.locator('#canvas-0').screenshot({ path: path.join(artDir, 'viewer_classes.png') });
  for (const mode of ['rec_to_gt', 'gt_to_rec']) {
    await page.check(`input[name=colour-mode][value=${mode}]`);
    const frac = await page.evaluate(() => window.geosemViewer.nonBackgroundFraction(0));
    check(frac > 0.02, `mode ${mode}: canvas drew non-background pixels (${(100 * frac).toFixed(1)} %)`);
    await page.locator('#canvas-0').screenshot({ path: path.join(artDir, `viewer_${mode}.png`) });
  }
  await page.check('input[name=colour-mode][value=classes]');
  const before = await page.textContent('#frame-info-0');
  await page.uncheck('input.class-toggle[data-class="1"]');
  const after = await page.textContent('#frame-info-0');
  check(before !== after, `hiding Grass changes the triangles drawn (${before} -> ${after})`);
  await page.check('input.class-toggle[data-class="1"]');
  // Linked views: a drag on the first canvas moves the second one too (shared camera).
  if (runs > 1) {
    const px = () => page.evaluate(() => window.geosemViewer.nonBackgroundFraction(1));
    const a = await px();
    const box = await page.locator('#canvas-0').boundingBox();
    await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
    await page.mouse.down();
    await page.mouse.move(box.x + box.width / 2 + 150, box.y + box.height / 2 + 40, { steps: 5 });
    await page.mouse.up();
    const b = await px();
    check(a !== b, `dragging view 0 changes view 1 (${a.toFixed(4)} -> ${b.toFixed(4)})`);
  }
  const med = (v) => { const s = [...v].sort((x, y) => x - y); return s[Math.floor(s.length / 2)] || 0; };
  const p90 = (v) => { const s = [...v].sort((x, y) => x - y); return s[Math.floor(0.9 * (s.length - 1))] || 0; };
  const hasLod = await page.evaluate(() => Boolean((window.geosemViewer.hasLod || [])[0]));
  const lodSummary = {};
  if (expectLod) {
    check(hasLod, 'the data file has a level of detail for moving views');
    const lodTris = await page.evaluate(() => window.geosemViewer.lodTriangles[0]);
    check(lodTris > 0 && lodTris < plyFaces / 2, `LOD has ${lodTris} triangles (PLY ${plyFaces})`);
    // A real drag: the coarse level draws while the button is down, the full one after it is released.
    const box = await page.locator('#canvas-0').boundingBox();
    const draws0 = await page.evaluate(() => ({ ...window.geosemViewer.draws }));
    await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
    await page.mouse.down();
    await page.mouse.move(box.x + box.width / 2 + 120, box.y + box.height / 2 + 30, { steps: 6 });
    await page.waitForFunction((n) => window.geosemViewer.draws.lod > n, draws0.lod, { timeout: 10000 }).catch(() => {});
    const during = await page.evaluate(() => ({ level: window.geosemViewer.level, last: document.body.dataset.lastLevel,
                                                draws: { ...window.geosemViewer.draws } }));
    check(during.level === 'lod' && during.last === 'lod' && during.draws.lod > draws0.lod,
          `while dragging the LOD draws (level ${during.level}, last drawn ${during.last}, LOD frames ${during.draws.lod - draws0.lod})`);
    const shownDuring = Number(await page.textContent('#tri-count-0'));
    check(shownDuring === plyFaces, `while the LOD draws the triangle count shown is still the PLY's (${shownDuring} == ${plyFaces})`);
    await page.screenshot({ path: path.join(artDir, 'viewer_lod_drag.png') });
    await page.mouse.up();
    await page.waitForFunction(() => window.geosemViewer.level === 'full' && document.body.dataset.lastLevel === 'full',
                               null, { timeout: 10000 }).catch(() => {});
    const afterUp = await page.evaluate(() => ({ level: window.geosemViewer.level, last: document.body.dataset.lastLevel }));
    check(afterUp.level === 'full' && afterUp.last === 'full', `after the drag the full mesh is drawn again (${afterUp.last})`);
    // Scripted orbits: still (full level, what every frame cost before the LOD) and moving (LOD).
    const still = await page.evaluate((n) => window.geosemViewer.orbit(n), orbitFrames);
    const moving = await page.evaluate((n) => window.geosemViewer.orbit(n, { moving: true }), orbitFrames);
    check(moving.drawn.lod >= orbitFrames + 1 && moving.drawn.full === 0,
          `moving orbit drew the LOD in every frame (${moving.drawn.lod} LOD, ${moving.drawn.full} full)`);
    check(still.drawn.full >= orbitFrames + 1 && still.drawn.lod === 0, `still orbit drew the full mesh (${still.drawn.full} frames)`);
    await page.waitForFunction(() => document.body.dataset.lastLevel === 'full', null, { timeout: 10000 }).catch(() => {});
    check(await page.evaluate(() => document.body.dataset.lastLevel === 'full'), 'after the orbit the full mesh is drawn again');
    check(med(moving.gap) < med(still.gap), `LOD frames are faster (median ${med(moving.gap).toFixed(1)} ms vs ${med(still.gap).toFixed(1)} ms)`);
    Object.assign(lodSummary, {
      lod_triangles: lodTris,
      frame_ms_full_median: med(still.gap), frame_ms_full_p90: p90(still.gap),
      render_ms_full_median: med(still.work), render_ms_full_p90: p90(still.work),
      frame_ms_lod_median: med(moving.gap), frame_ms_lod_p90: p90(moving.gap),
      render_ms_lod_median: med(moving.work), render_ms_lod_p90: p90(moving.work),
    });
  }
  const orbit = expectLod ? null : await page.evaluate((n) => window.geosemViewer.orbit(n), orbitFrames);
  await page.screenshot({ path: path.join(artDir, 'report_page.png'), fullPage: true });
  check(errors.length === 0, `no console errors${errors.length ? ': ' + errors.join(' | ') : ''}`);
  summary = {
    triangles_ply: plyFaces,
    triangles_drawn: await page.evaluate(() => window.geosemViewer.trianglesDrawn),
    load_ms: loadMs,
    has_lod: hasLod,
    orbit_frames: orbitFrames,
    ...(orbit ? { frame_interval_ms_median: med(orbit.gap), frame_interval_ms_p90: p90(orbit.gap),
                  render_ms_median: med(orbit.work), render_ms_p90: p90(orbit.work) } : lodSummary),
    total_ms: Date.now() - t0,
  };
  console.log(JSON.stringify(summary));
  fs.writeFileSync(path.join(artDir, 'browser_summary.json'), JSON.stringify(summary, null, 2) + '\n');
} finally {
  await context.close();
  fs.rmSync(userDataDir, { recursive: true, force: true });
}
if (failures.length) {
  console.error(`${failures.length} check(s) failed`);
  process.exit(1);
}
