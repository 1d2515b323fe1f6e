// The 3D viewer of `geosem report` (bundled by esbuild into viewer.js, copied into each report).
// Reads window.GEOSEM_RUNS[k] (data/runK.js: counts, layout and a base64 binary blob written by
// src/geosem/report/viewer_data.cc) and window.GEOSEM_CLASSES (class ids, names, colours from the
// C++ class table), and draws each run into canvas#canvas-K. All views share one camera (linked
// views when two runs are compared). Renders on demand only: nothing is drawn while idle.
import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
// Element ids shared with the page (src/geosem/report/page.cc compiles in the same file).
import ids from './page_ids.json';

const BACKGROUND = 0x20242a;

function status(msg) {
  const el = document.getElementById(ids.viewerStatus);
  if (el) el.textContent = msg;
}

function decodeBase64(s) {
  const bin = atob(s);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; ++i) out[i] = bin.charCodeAt(i);
  return out;
}

// The heat-map ramp of eval ErrorColor: 0 blue, 0.25 cyan, 0.5 green, 0.75 yellow, 1 red; 255 = unknown (magenta).
const RAMP = [[0, 0, 1], [0, 1, 1], [0, 1, 0], [1, 1, 0], [1, 0, 0]];
function heatColor(q, out, i) {
  if (q === 255) { out[i] = 1; out[i + 1] = 0; out[i + 2] = 1; return; }
  const t = (q / 254) * 4;
  const k = Math.min(3, Math.floor(t));
  const f = t - k;
  for (let c = 0; c < 3; ++c) out[i + c] = RAMP[k][c] * (1 - f) + RAMP[k + 1][c] * f;
}

function dequantise(bytes, offset, n, lo, hi) {
  const q = new Uint16Array(bytes.buffer, bytes.byteOffset + offset, n * 3);
  const p = new Float32Array(n * 3);
  for (let i = 0; i < n; ++i)
    for (let c = 0; c < 3; ++c) p[3 * i + c] = lo[c] + (hi[c] - lo[c]) * (q[3 * i + c] / 65535);
  return p;
}

// One level of detail: an indexed BufferGeometry with its colour arrays (class, heat, grey) and
// the face labels used to hide classes. `prefix` '' is the shown mesh, 'lod_' the coarse copy
// drawn while the view moves.
function buildLevel(bytes, run, prefix, nv, nf, material, classColors) {
  const L = run.layout;
  const positions = dequantise(bytes, L[prefix + 'positions'], nv, run.box_min, run.box_max);
  const allIndex = new Uint32Array(bytes.buffer, bytes.byteOffset + L[prefix + 'indices'], nf * 3);
  const vlabels = new Uint8Array(bytes.buffer, bytes.byteOffset + L[prefix + 'vertex_labels'], nv);
  const flabels = new Uint8Array(bytes.buffer, bytes.byteOffset + L[prefix + 'face_labels'], nf);
  const classCol = new Float32Array(nv * 3);
  for (let i = 0; i < nv; ++i) {
    const c = classColors[vlabels[i]] || [0, 0, 0];
    classCol[3 * i] = c[0]; classCol[3 * i + 1] = c[1]; classCol[3 * i + 2] = c[2];
  }
  let heatCol = null;
  if (L[prefix + 'vertex_error'] >= 0) {
    heatCol = new Float32Array(nv * 3);
    const e = new Uint8Array(bytes.buffer, bytes.byteOffset + L[prefix + 'vertex_error'], nv);
    for (let i = 0; i < nv; ++i) heatColor(e[i], heatCol, 3 * i);
  }
  const greyCol = new Float32Array(nv * 3).fill(0.62);
  const geom = new THREE.BufferGeometry();
  geom.setAttribute('position', new THREE.BufferAttribute(positions, 3));
  // One colour attribute per mode, made once: switching modes swaps attributes, never reallocates.
  const colours = {
    classes: new THREE.BufferAttribute(classCol, 3),
    rec_to_gt: heatCol ? new THREE.BufferAttribute(heatCol, 3) : null,
    grey: new THREE.BufferAttribute(greyCol, 3),
  };
  colours.rec_to_gt = colours.rec_to_gt || colours.grey;
  geom.setAttribute('color', colours.classes);
  // Index buffer sized for every face; hiding classes rewrites its prefix and sets the draw range.
  const index = new THREE.BufferAttribute(new Uint32Array(allIndex), 1);
  geom.setIndex(index);
  geom.computeVertexNormals();
  geom.computeBoundingSphere();
  const mesh = new THREE.Mesh(geom, material);
  mesh.frustumCulled = false;  // one object per level: culling would only cost a sphere test
  return { geom, mesh, allIndex, flabels, colours, index, faces: nf, drawn: nf };
}

function buildRun(run, classColors) {
  const bytes = decodeBase64(run.blob);
  if (bytes.length !== run.layout.bytes) throw new Error(`run ${run.name}: blob has ${bytes.length} bytes, expected ${run.layout.bytes}`);
  const L = run.layout;
  const material = new THREE.MeshLambertMaterial({ vertexColors: true, side: THREE.DoubleSide });
  const full = buildLevel(bytes, run, '', run.vertices, run.faces, material, classColors);
  let lod = null;
  if (L.lod_positions >= 0 && run.lod_faces > 0) {
    lod = buildLevel(bytes, run, 'lod_', run.lod_vertices, run.lod_faces, material, classColors);
    lod.mesh.visible = false;
  }
  let points = null;
  if (L.gt_points >= 0 && run.gt_points > 0) {
    const pg = new THREE.BufferGeometry();
    pg.setAttribute('position', new THREE.BufferAttribute(dequantise(bytes, L.gt_points, run.gt_points, run.box_min, run.box_max), 3));
    const col = new Float32Array(run.gt_points * 3);
    const e = new Uint8Array(bytes.buffer, bytes.byteOffset + L.gt_error, run.gt_points);
    for (let i = 0; i < run.gt_points; ++i) heatColor(e[i], col, 3 * i);
    pg.setAttribute('color', new THREE.BufferAttribute(col, 3));
    points = new THREE.Points(pg, new THREE.PointsMaterial({ size: 2, sizeAttenuation: false, vertexColors: true }));
    points.visible = false;
  }
  return { run, full, lod, levels: lod ? [full, lod] : [full], points };
}

function setVisibleClasses(v, visible) {
  for (const lv of v.levels) {
    const idx = lv.index.array;
    let n = 0;
    for (let f = 0; f < lv.flabels.length; ++f) {
      if (!visible.has(lv.flabels[f])) continue;
      idx[n++] = lv.allIndex[3 * f]; idx[n++] = lv.allIndex[3 * f + 1]; idx[n++] = lv.allIndex[3 * f + 2];
    }
    lv.index.needsUpdate = true;
    lv.geom.setDrawRange(0, n);
    lv.drawn = n / 3;
  }
  return v.full.drawn;
}

function setMode(v, mode) {
  for (const lv of v.levels) {
    const col = mode === 'rec_to_gt' ? lv.colours.rec_to_gt : mode === 'gt_to_rec' ? lv.colours.grey : lv.colours.classes;
    if (lv.geom.getAttribute('color') !== col) lv.geom.setAttribute('color', col);
  }
  if (v.points) v.points.visible = mode === 'gt_to_rec';
}

// How long after the last 'end' (mouse up, wheel notch) the full mesh is drawn again: a wheel zoom
// is a burst of start/end pairs that should stay on the coarse level.
const SETTLE_MS = 180;
// While moving, views with a level of detail also draw at this fraction of their resolution
// (software WebGL is fill-bound once the triangles are few); the buffer is resized on start / end
// only, never per frame.
const LOD_PIXEL_SCALE = 0.5;

function main() {
  const runs = window.GEOSEM_RUNS || [];
  const classColors = [];
  for (const c of window.GEOSEM_CLASSES || []) classColors[c.id] = c.color.map((x) => x / 255);
  const camera = new THREE.PerspectiveCamera(50, 1, 0.01, 1000);
  camera.up.set(0, 0, 1);
  const views = [];
  const box = new THREE.Box3();
  runs.forEach((run, k) => {
    if (!run) return;
    const canvas = document.getElementById(`${ids.canvas}${k}`);
    if (!canvas) return;
    const v = buildRun(run, classColors);
    const scene = new THREE.Scene();
    scene.background = new THREE.Color(BACKGROUND);
    scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 1.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.4);
    sun.position.set(0.4, -0.6, 1);
    scene.add(sun);
    for (const lv of v.levels) scene.add(lv.mesh);
    if (v.points) scene.add(v.points);
    // No antialiasing (it is multisampling, a context attribute: off for both levels), no shadows,
    // no depth-sorted transparency; ask for the discrete GPU where there is one.
    const renderer = new THREE.WebGLRenderer({ canvas, antialias: false, powerPreference: 'high-performance',
                                               stencil: false, preserveDrawingBuffer: false });
    renderer.shadowMap.enabled = false;
    const pixelRatio = Math.min(window.devicePixelRatio || 1, 2);
    renderer.setPixelRatio(pixelRatio);
    const controls = new OrbitControls(camera, canvas);
    controls.enableDamping = false;
    Object.assign(v, { k, scene, renderer, controls, canvas, pixelRatio });
    v.full.geom.computeBoundingBox();
    box.union(v.full.geom.boundingBox);  // the mesh, not the (larger) GT cloud
    views.push(v);
  });
  if (views.length === 0) { status('no mesh to show'); return; }

  // Level drawn: 'full' when still, 'lod' while the view moves (for views that have one).
  let level = 'full';
  const stats = { full: 0, lod: 0, last: 'full' };  // frames drawn per level (window.geosemViewer.draws)
  function showInfo() {
    for (const v of views) {
      const info = document.getElementById(`${ids.frameInfo}${v.k}`);
      if (!info) continue;
      const lv = level === 'lod' && v.lod ? v.lod : v.full;
      info.textContent = lv === v.lod ? `(viewer: ${lv.drawn} triangles drawn while moving; ${v.full.drawn} when still)`
                                      : `(viewer: ${lv.drawn} triangles drawn)`;
    }
  }
  function setLevel(l) {
    if (l === level) return;
    level = l;
    for (const v of views) {
      if (!v.lod) continue;
      v.full.mesh.visible = l === 'full';
      v.lod.mesh.visible = l === 'lod';
      v.renderer.setPixelRatio(l === 'lod' ? v.pixelRatio * LOD_PIXEL_SCALE : v.pixelRatio);
    }
    showInfo();
    requestRender();  // the resize cleared the canvas: redraw before the next paint
  }
  let pending = false;
  function renderAll() {
    for (const v of views) v.renderer.render(v.scene, camera);
    const drew = level === 'lod' && views.some((v) => v.lod) ? 'lod' : 'full';
    ++stats[drew];
    stats.last = drew;
    document.body.dataset.lastLevel = drew;
  }
  function frame() { pending = false; renderAll(); }
  function requestRender() {
    if (pending) return;
    pending = true;
    requestAnimationFrame(frame);
  }
  let settleTimer = 0;
  function settle() { settleTimer = 0; setLevel('full'); requestRender(); }
  function interactionStart() {
    if (settleTimer) { clearTimeout(settleTimer); settleTimer = 0; }
    setLevel('lod');
  }
  function interactionEnd() {
    if (settleTimer) clearTimeout(settleTimer);
    settleTimer = setTimeout(settle, SETTLE_MS);
  }
  function resize() {
    for (const v of views) {
      const w = v.canvas.clientWidth, h = v.canvas.clientHeight;
      if (w && h) v.renderer.setSize(w, h, false);
    }
    const c = views[0].canvas;
    camera.aspect = c.clientWidth && c.clientHeight ? c.clientWidth / c.clientHeight : 1;
    camera.updateProjectionMatrix();
    requestRender();
  }
  const centre = box.getCenter(new THREE.Vector3());
  const radius = Math.max(0.1, box.getSize(new THREE.Vector3()).length() / 2);
  const home = new THREE.Vector3(0, -1.1 * radius, 0.9 * radius);
  function resetView() {
    camera.position.copy(centre).add(home);
    camera.near = radius / 500; camera.far = radius * 20;
    camera.updateProjectionMatrix();
    for (const v of views) { v.controls.target.copy(centre); v.controls.update(); }
    requestRender();
  }
  // Linked views: whichever controls moved, the others take its target; the camera is shared.
  for (const v of views) {
    v.controls.addEventListener('change', () => {
      for (const o of views) if (o !== v) o.controls.target.copy(v.controls.target);
      requestRender();
    });
    v.controls.addEventListener('start', interactionStart);
    v.controls.addEventListener('end', interactionEnd);
  }
  new ResizeObserver(resize).observe(views[0].canvas);
  window.addEventListener('resize', resize);

  const visible = new Set((window.GEOSEM_CLASSES || []).map((c) => c.id));
  document.querySelectorAll(`input.${ids.classToggle}`).forEach((el) =>
    el.addEventListener('change', () => {
      const id = Number(el.dataset.class);
      if (el.checked) visible.add(id); else visible.delete(id);
      for (const v of views) setVisibleClasses(v, visible);
      showInfo();
      requestRender();
    }));
  document.querySelectorAll(`input[name=${ids.colourMode}]`).forEach((el) =>
    el.addEventListener('change', () => {
      for (const v of views) setMode(v, el.value);
      requestRender();
    }));
  const reset = document.getElementById(ids.resetView);
  if (reset) reset.addEventListener('click', resetView);

  resize();
  resetView();
  showInfo();
  renderAll();

  // Hooks for the browser test and for measuring: frame times of an orbit, background pixels,
  // frames drawn per level.
  const axis = new THREE.Vector3(0, 0, 1);
  const orbitTarget = new THREE.Vector3(), orbitOffset = new THREE.Vector3();
  const px = new Uint8Array(4);
  window.geosemViewer = {
    views: views.length,
    hasLod: views.map((v) => Boolean(v.lod)),
    lodTriangles: views.map((v) => (v.lod ? v.lod.faces : 0)),
    get trianglesDrawn() { return views.map((v) => v.full.drawn); },
    get level() { return level; },
    draws: stats,
    // Orbits the camera by `frames` steps, one per animation frame; returns per-frame times (ms)
    // between animation frames and the CPU+GPU time of each render (readPixels waits for it).
    // `moving`: as a drag does (controls 'start' before, 'end' after), so the coarse level draws.
    orbit(frames = 60, { moving = false } = {}) {
      return new Promise((resolve) => {
        const gap = [], work = [];
        let last = null, i = 0;
        orbitTarget.copy(views[0].controls.target);
        orbitOffset.copy(camera.position).sub(orbitTarget);
        const gl = views[0].renderer.getContext();
        const before = { full: stats.full, lod: stats.lod };
        if (moving) views[0].controls.dispatchEvent({ type: 'start' });
        function step(t) {
          if (last !== null) gap.push(t - last);
          last = t;
          orbitOffset.applyAxisAngle(axis, (2 * Math.PI) / frames);
          camera.position.copy(orbitTarget).add(orbitOffset);
          camera.lookAt(orbitTarget);
          const t0 = performance.now();
          renderAll();
          gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
          work.push(performance.now() - t0);
          if (++i <= frames) { requestAnimationFrame(step); return; }
          const drawn = { full: stats.full - before.full, lod: stats.lod - before.lod };
          if (moving) views[0].controls.dispatchEvent({ type: 'end' });
          resetView();
          resolve({ gap, work, drawn });
        }
        requestAnimationFrame(step);
      });
    },
    // Fraction of canvas pixels of view k that differ from the background after a render.
    nonBackgroundFraction(k = 0) {
      const v = views[k];
      renderAll();
      const gl = v.renderer.getContext();
      const w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
      const buf = new Uint8Array(w * h * 4);
      gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, buf);
      const br = (BACKGROUND >> 16) & 255, bgc = (BACKGROUND >> 8) & 255, bb = BACKGROUND & 255;
      let n = 0;
      for (let i = 0; i < buf.length; i += 4)
        if (Math.abs(buf[i] - br) > 3 || Math.abs(buf[i + 1] - bgc) > 3 || Math.abs(buf[i + 2] - bb) > 3) ++n;
      return n / (w * h);
    },
    setMode(mode) { for (const v of views) setMode(v, mode); renderAll(); },
  };
  document.body.dataset.viewerReady = '1';
  status('');
}

try {
  main();
} catch (e) {
  console.error('geosem viewer:', e);
  status(`viewer error: ${e.message}`);
}
