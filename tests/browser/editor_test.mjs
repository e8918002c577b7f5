// Headless-browser test of the web editor against a running `vecset serve`:
// load the snowman demo, render the front view (the 3-D view's camera must be the one the server
// placed for it, its X-Vecset-Camera header, and the picture laid over the 3-D view must line up
// with it), paint a mask over the top of the object and paint that area white in the edited
// view; undo and redo (buttons, Ctrl+Z, Ctrl+Shift+Z) after Clear, Invert and Reset, [ and ] for
// the brush size, the mask kept when the same view is rendered again and a question before a new
// view drops it; an advanced parameter (from the schema's edit parameters) refused out of its
// range and then set, run the edit, wait for it, and check that the parameter reached the job,
// the 3-D view, the result download, the report (its warnings shown), the model's camera and
// toy-model notice (shown with no object or one of our own, not with a toy-world object), the job history a page at a time, a two-view edit (the view kept, a second
// painted at elevation 15, both in the job), files dropped on the page (a broken mesh
// refused with its error shown, a GLB opened, a picture as the mask), the 50 undo steps, and the
// console.
// Usage: node tests/browser/editor_test.mjs <server-url> <artefact-dir>
// (tests/browser/run.sh starts the server and runs this.) CHROMIUM: the browser's path.
import fs from 'node:fs';
import path from 'node:path';
import { createRequire } from 'node:module';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const require = createRequire(path.join(here, '..', '..', 'web', 'package.json'));
const puppeteer = require('puppeteer-core');

const [url, artefacts] = process.argv.slice(2);
if (!url || !artefacts) {
  console.error('usage: node tests/browser/editor_test.mjs <server-url> <artefact-dir>');
  process.exit(2);
}
fs.mkdirSync(artefacts, { recursive: true });

const JOB_TIMEOUT_MS = 10 * 60 * 1000;
const STEP_TIMEOUT_MS = 60 * 1000;
const t0 = Date.now();
const timings = [];
const failures = [];
const consoleErrors = [];
const logLines = [];
const renderCameras = []; // { body, camera, status } of every POST /api/v1/render, in order
const jobPosts = []; // the status of every POST /api/v1/jobs, in order
// Paths whose 4xx answers a step asks for (Chromium logs each as a console error).
const refusalsExpected = new Set();
const EYE_TOLERANCE = 1e-3;

function log(msg) {
  const line = `[browser ${((Date.now() - t0) / 1000).toFixed(1).padStart(6)} s] ${msg}`;
  console.log(line);
  logLines.push(line);
}

// A toy model's notice (above the object and before the run) is shown exactly when `shown` is
// expected, which is never for a general model.
async function checkNotice(page, schema, shown, when) {
  const expected = shown && schema.domain.domain !== 'general';
  for (const id of ['#domain-notice', '#run-notice']) {
    const is = await visible(page, id);
    log(`${id} ${is ? 'shown' : 'hidden'} ${when}`);
    check(is === expected, `${id} is ${is ? 'shown' : 'hidden'} ${when}`);
    if (expected) {
      const t = await text(page, id);
      check(t.includes(schema.domain.notice), `${id} says "${t}", not the schema's notice`);
    }
  }
}

async function step(name, fn) {
  const start = Date.now();
  log(`${name} ...`);
  try {
    const out = await fn();
    const s = (Date.now() - start) / 1000;
    timings.push({ name, seconds: s, ok: true });
    log(`${name}: ok (${s.toFixed(1)} s)`);
    return out;
  } catch (e) {
    const s = (Date.now() - start) / 1000;
    timings.push({ name, seconds: s, ok: false });
    failures.push(`${name}: ${e.message}`);
    log(`${name}: FAILED (${s.toFixed(1)} s): ${e.message}`);
    throw e;
  }
}

function check(cond, message) {
  if (!cond) throw new Error(message);
}

// Share of the 3-D view's pixels that differ from its background (the top-left pixel), read
// from the WebGL canvas (preserveDrawingBuffer) after two animation frames.
async function viewportCoverage(page) {
  return page.evaluate(
    () =>
      new Promise((resolve) => {
        requestAnimationFrame(() =>
          requestAnimationFrame(() => {
            const c = document.querySelector('#viewport canvas');
            const tmp = document.createElement('canvas');
            tmp.width = c.width;
            tmp.height = c.height;
            const ctx = tmp.getContext('2d', { willReadFrequently: true });
            ctx.drawImage(c, 0, 0);
            const d = ctx.getImageData(0, 0, tmp.width, tmp.height).data;
            const bg = [d[0], d[1], d[2]];
            let n = 0;
            for (let i = 0; i < d.length; i += 4) {
              if (Math.abs(d[i] - bg[0]) + Math.abs(d[i + 1] - bg[1]) + Math.abs(d[i + 2] - bg[2]) > 24)
                n += 1;
            }
            resolve({ share: n / (tmp.width * tmp.height), width: tmp.width, height: tmp.height });
          }),
        );
      }),
  );
}

// The object's top in the picture on `selector` (non-white pixels), in canvas pixels.
async function objectTop(page, selector) {
  return page.$eval(selector, (c) => {
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    const ink = (x, y) => {
      const i = 4 * (y * c.width + x);
      return 765 - d[i] - d[i + 1] - d[i + 2] > 60;
    };
    let top = -1;
    for (let y = 0; y < c.height && top < 0; y += 1) {
      for (let x = 0; x < c.width; x += 1) {
        if (ink(x, y)) {
          top = y;
          break;
        }
      }
    }
    if (top < 0) return null;
    let x0 = c.width;
    let x1 = -1;
    for (let y = top; y < Math.min(c.height, top + 24); y += 1) {
      for (let x = 0; x < c.width; x += 1) {
        if (ink(x, y)) {
          x0 = Math.min(x0, x);
          x1 = Math.max(x1, x);
        }
      }
    }
    return { top, x0, x1, width: c.width, height: c.height };
  });
}

// A zigzag stroke with the mouse over the box (canvas pixels) on the canvas `selector`.
async function paintBox(page, selector, box) {
  const rect = await page.$eval(selector, (c) => {
    const r = c.getBoundingClientRect();
    return { left: r.left, top: r.top, width: r.width, height: r.height, cw: c.width, ch: c.height };
  });
  const toClient = (x, y) => [rect.left + (x * rect.width) / rect.cw, rect.top + (y * rect.height) / rect.ch];
  const rows = [];
  for (let y = box.y0; y <= box.y1; y += 8) rows.push(y);
  await page.mouse.move(...toClient(box.x0, rows[0]));
  await page.mouse.down();
  rows.forEach((y, k) => {
    rows[k] =
      k % 2 === 0
        ? [
            [box.x0, y],
            [box.x1, y],
          ]
        : [
            [box.x1, y],
            [box.x0, y],
          ];
  });
  for (const [[xa, ya], [xb, yb]] of rows) {
    for (let s = 0; s <= 8; s += 1) {
      const x = xa + ((xb - xa) * s) / 8;
      const y = ya + ((yb - ya) * s) / 8;
      await page.mouse.move(...toClient(x, y));
    }
  }
  await page.mouse.up();
}

// Whether the element is shown: not hidden, laid out with a size and not transparent.
async function visible(page, selector) {
  return page.$eval(selector, (e) => {
    const r = e.getBoundingClientRect();
    const style = getComputedStyle(e);
    return !e.hidden && r.width > 0 && r.height > 0 && style.visibility !== 'hidden' && style.opacity !== '0';
  });
}

// The object's bounding box (client pixels) in the 3-D view (pixels unlike the background, the
// top-left pixel) and in the picture laid over it (pixels unlike white), read after two
// animation frames.
async function overlayBoxes(page) {
  return page.evaluate(
    () =>
      new Promise((resolve) => {
        requestAnimationFrame(() =>
          requestAnimationFrame(() => {
            const box = (source, w, h, rect, isObject) => {
              const tmp = document.createElement('canvas');
              tmp.width = w;
              tmp.height = h;
              const ctx = tmp.getContext('2d', { willReadFrequently: true });
              ctx.drawImage(source, 0, 0, w, h);
              const d = ctx.getImageData(0, 0, w, h).data;
              let x0 = w;
              let y0 = h;
              let x1 = -1;
              let y1 = -1;
              for (let y = 0; y < h; y += 1) {
                for (let x = 0; x < w; x += 1) {
                  const i = 4 * (y * w + x);
                  if (!isObject(d, i)) continue;
                  x0 = Math.min(x0, x);
                  x1 = Math.max(x1, x);
                  y0 = Math.min(y0, y);
                  y1 = Math.max(y1, y);
                }
              }
              if (x1 < 0) return null;
              const sx = rect.width / w;
              const sy = rect.height / h;
              return {
                left: rect.left + x0 * sx,
                right: rect.left + (x1 + 1) * sx,
                top: rect.top + y0 * sy,
                bottom: rect.top + (y1 + 1) * sy,
                pixel: Math.max(sx, sy),
              };
            };
            const c = document.querySelector('#viewport canvas');
            const img = document.querySelector('#view-overlay');
            let bg = null;
            const view = box(c, c.width, c.height, c.getBoundingClientRect(), (d, i) => {
              if (!bg) bg = [d[0], d[1], d[2]];
              const diff = Math.abs(d[i] - bg[0]) + Math.abs(d[i + 1] - bg[1]) + Math.abs(d[i + 2] - bg[2]);
              return diff > 24;
            });
            const picture = box(
              img,
              img.naturalWidth,
              img.naturalHeight,
              img.getBoundingClientRect(),
              (d, i) => 765 - d[i] - d[i + 1] - d[i + 2] > 24,
            );
            resolve({ view, picture, shown: !img.hidden });
          }),
        );
      }),
  );
}

// An OBJ (with vertex colours) far from its origin and larger than the demos: a sphere and a box
// beside it. The model's camera then looks at a point off the origin, from farther away.
function offCentreObj() {
  const v = [];
  const f = [];
  const colour = '0.8 0.35 0.2';
  const [cx, cy, cz, r] = [1.1, 0.5, -0.6, 0.7];
  const rings = 16;
  const segments = 24;
  for (let i = 0; i <= rings; i += 1) {
    const phi = (Math.PI * i) / rings;
    for (let j = 0; j < segments; j += 1) {
      const th = (2 * Math.PI * j) / segments;
      const s = r * Math.sin(phi);
      v.push([cx + s * Math.cos(th), cy + r * Math.cos(phi), cz + s * Math.sin(th)]);
    }
  }
  for (let i = 0; i < rings; i += 1) {
    for (let j = 0; j < segments; j += 1) {
      const a = i * segments + j + 1;
      const b = i * segments + ((j + 1) % segments) + 1;
      f.push([a, a + segments, b + segments], [a, b + segments, b]);
    }
  }
  const base = v.length;
  const [bx, by, bz, h] = [1.95, 0.9, -0.6, 0.25];
  for (const dx of [-h, h]) {
    for (const dy of [-h, h]) for (const dz of [-h, h]) v.push([bx + dx, by + dy, bz + dz]);
  }
  for (const q of [
    [0, 1, 3, 2],
    [4, 6, 7, 5],
    [0, 4, 5, 1],
    [2, 3, 7, 6],
    [0, 2, 6, 4],
    [1, 5, 7, 3],
  ]) {
    const [a, b, c, d] = q.map((k) => base + k + 1);
    f.push([a, b, c], [a, c, d]);
  }
  const lines = v.map((p) => `v ${p.map((x) => x.toFixed(5)).join(' ')} ${colour}`);
  for (const t of f) lines.push(`f ${t.join(' ')}`);
  return `${lines.join('\n')}\n`;
}

async function text(page, selector) {
  return page.$eval(selector, (e) => e.textContent.trim());
}

// The error or note shown at the top of the panel ('' when none).
async function shownMessage(page) {
  return page.$eval('#message', (e) => (e.hidden ? '' : e.textContent.trim()));
}

// A fingerprint of the mask (its pixels in the mask) or of the edited view (all its pixels).
async function signature(page, which) {
  return page.evaluate((w) => {
    const ed = window.vecsetEditor;
    const ctx = w === 'mask' ? ed.mask.maskCtx : ed.edited.ctx;
    const d = ctx.getImageData(0, 0, ctx.canvas.width, ctx.canvas.height).data;
    let n = 0;
    let h = 2166136261;
    for (let i = 0; i < d.length; i += 4) {
      if (w === 'mask') {
        if (d[i + 3] < 128) continue;
        n += 1;
        h = Math.imul(h ^ (i >> 2), 16777619) >>> 0;
      } else {
        h = Math.imul(h ^ ((d[i] << 16) | (d[i + 1] << 8) | d[i + 2]), 16777619) >>> 0;
      }
    }
    return `${n}:${h}`;
  }, which);
}

async function keyWith(page, modifiers, key) {
  for (const m of modifiers) await page.keyboard.down(m);
  await page.keyboard.press(key);
  for (const m of [...modifiers].reverse()) await page.keyboard.up(m);
}

// Sets an input's value as typed and sends its input and change events.
async function setValue(page, selector, value) {
  await page.$eval(
    selector,
    (e, v) => {
      e.value = v;
      e.dispatchEvent(new Event('input', { bubbles: true }));
      e.dispatchEvent(new Event('change', { bubbles: true }));
    },
    value,
  );
}

// Drops a file (bytes as base64) on the element, as a drag from the desktop would: dragenter,
// dragover and drop with a DataTransfer holding it. `events`: the ones to send.
async function dropFile(page, selector, name, type, base64, events = ['dragenter', 'dragover', 'drop']) {
  await page.$eval(
    selector,
    (el, n, t, b64, kinds) => {
      const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
      const dt = new DataTransfer();
      dt.items.add(new File([bytes], n, { type: t }));
      const r = el.getBoundingClientRect();
      const at = { clientX: r.left + r.width / 2, clientY: r.top + r.height / 2 };
      for (const kind of kinds)
        el.dispatchEvent(new DragEvent(kind, { bubbles: true, cancelable: true, dataTransfer: dt, ...at }));
    },
    name,
    type,
    base64,
    events,
  );
}

// Waits for the question before painting is dropped and answers it (ok: the confirm button).
async function answerConfirm(page, ok) {
  await page.waitForSelector('#confirm[open]', { timeout: STEP_TIMEOUT_MS });
  const question = await text(page, '#confirm-text');
  log(
    `asked: "${question}"; answering ${ok ? await text(page, '#confirm-ok') : await text(page, '#confirm-cancel')}`,
  );
  await page.click(ok ? '#confirm-ok' : '#confirm-cancel');
  await page.waitForFunction(() => !document.querySelector('#confirm').open, { timeout: STEP_TIMEOUT_MS });
  return question;
}

function colourRenders() {
  return renderCameras.filter((r) => r.body && r.body.pass === 'color').length;
}

// Clicks "Render view" and waits for the colour render it asks for and the button back.
async function renderAgain(page) {
  const before = colourRenders();
  await page.click('#render-view');
  const deadline = Date.now() + STEP_TIMEOUT_MS;
  while (colourRenders() === before) {
    if (Date.now() > deadline) throw new Error('no colour render after "Render view"');
    await new Promise((r) => setTimeout(r, 100));
  }
  await page.waitForFunction(() => !document.querySelector('#render-view').disabled, {
    timeout: STEP_TIMEOUT_MS,
  });
}

async function shot(page, name, element) {
  const file = path.join(artefacts, name);
  if (element) {
    const handle = await page.$(element);
    await handle.screenshot({ path: file });
  } else {
    await page.screenshot({ path: file });
  }
  log(`saved ${file}`);
}

// Sets the view inputs and renders the view; waits for the picture.
async function renderAt(page, azimuth, elevation) {
  for (const [id, v] of [
    ['#azimuth', String(azimuth)],
    ['#elevation', String(elevation)],
  ]) {
    await page.$eval(
      id,
      (e, val) => {
        e.value = val;
        e.dispatchEvent(new Event('change', { bubbles: true }));
      },
      v,
    );
  }
  await page.click('#render-view');
  await page.waitForFunction(
    (label) =>
      document.querySelector('#view-label').textContent.includes(label) &&
      !document.querySelector('#render-view').disabled,
    { timeout: STEP_TIMEOUT_MS },
    `azimuth ${azimuth}°, elevation ${elevation}°`,
  );
  const error = await page.$eval('#message', (e) => (e.hidden ? '' : e.textContent.trim()));
  check(!error, `error shown: ${error}`);
}

// The 3-D view's camera against the X-Vecset-Camera header of the last colour render: the same
// projection (the model's), eye, target and up within EYE_TOLERANCE, the same angle or height.
async function checkViewerCamera(page, schema) {
  const rendered = renderCameras.filter((r) => r.body && r.body.pass === 'color' && r.status === 200);
  check(rendered.length > 0, 'no POST /api/v1/render of the colour view was seen');
  const { body, camera } = rendered[rendered.length - 1];
  check(camera, 'the render answered without an X-Vecset-Camera header');
  log(`render ${JSON.stringify(body)} -> X-Vecset-Camera ${JSON.stringify(camera)}`);
  check(
    camera.projection === schema.camera.projection,
    `the render's camera is ${camera.projection}, the model's ${schema.camera.projection}`,
  );
  const got = await page.evaluate(() => window.vecsetEditor.viewer.cameraState());
  log(`viewer camera ${JSON.stringify(got)}`);
  check(
    got.projection === camera.projection,
    `viewer projection ${got.projection}, header ${camera.projection}`,
  );
  for (const key of ['eye', 'target', 'up']) {
    const err = Math.max(...camera[key].map((v, k) => Math.abs(v - got[key][k])));
    check(
      err < EYE_TOLERANCE,
      `viewer ${key} ${got[key]} differs from the header's ${camera[key]} by ${err}`,
    );
  }
  if (camera.projection === 'orthographic')
    check(
      Math.abs(got.ortho_half - camera.ortho_half) < 1e-6,
      `viewer half height ${got.ortho_half}, header ${camera.ortho_half}`,
    );
  else
    check(
      Math.abs(got.fov_deg - camera.fov_deg) < 1e-6,
      `viewer fov ${got.fov_deg}, header ${camera.fov_deg}`,
    );
}

// Turns the overlay on, compares the object's box in the 3-D view and in the picture over it
// (within two picture pixels and two screen pixels: antialiasing, the shading's edge), saves a
// screenshot and turns the overlay off again.
async function checkOverlay(page, shotName) {
  await page.click('#overlay-toggle');
  await page.$eval('#overlay-opacity', (e) => {
    e.value = '0.5';
    e.dispatchEvent(new Event('input', { bubbles: true }));
  });
  await page.waitForFunction(
    () => {
      const img = document.querySelector('#view-overlay');
      return !img.hidden && img.complete && img.naturalWidth > 0;
    },
    { timeout: STEP_TIMEOUT_MS },
  );
  const { view, picture, shown } = await overlayBoxes(page);
  check(shown, "the overlay is hidden at the picture's camera");
  check(
    view && picture,
    `no object found: 3-D view ${JSON.stringify(view)}, picture ${JSON.stringify(picture)}`,
  );
  const tolerance = 2 * picture.pixel + 2;
  const sides = ['left', 'right', 'top', 'bottom'];
  const errors = sides.map((k) => Math.abs(view[k] - picture[k]));
  const fmt = (b) => sides.map((k) => `${k} ${b[k].toFixed(1)}`).join(', ');
  log(`object box in the 3-D view: ${fmt(view)}; in the picture: ${fmt(picture)} (client px)`);
  check(
    Math.max(...errors) <= tolerance,
    `the overlay does not line up: edges differ by ${errors.map((e) => e.toFixed(1))} px ` +
      `(at most ${tolerance.toFixed(1)})`,
  );
  await shot(page, shotName);
  await page.click('#overlay-toggle');
}

// Clicks Run and follows the job until it is done and its result is shown; returns the job id
// (`previous`: the id of the result shown before, which the new one must replace).
async function runUntilDone(page, runningShotName, previous = '') {
  await page.click('#run');
  await page.waitForFunction(
    () =>
      ['queued', 'running', 'done', 'failed', 'cancelled'].includes(
        document.querySelector('#state').textContent.trim(),
      ) || !document.querySelector('#message').hidden,
    { timeout: STEP_TIMEOUT_MS },
  );
  const shown = await page.$eval('#message', (e) => (e.hidden ? '' : e.textContent.trim()));
  check(!shown, `error shown: ${shown}`);
  const deadline = Date.now() + JOB_TIMEOUT_MS;
  let lastReport = 0;
  let state = '';
  let runningShot = false;
  for (;;) {
    state = await text(page, '#state');
    if (['done', 'failed', 'cancelled'].includes(state)) break;
    if (runningShotName && !runningShot && state === 'running' && (await text(page, '#step-count'))) {
      runningShot = true;
      await shot(page, runningShotName, '#step-run');
    }
    if (Date.now() > deadline)
      throw new Error(`the job is still ${state} after ${JOB_TIMEOUT_MS / 60000} min`);
    if (Date.now() - lastReport > 15000) {
      lastReport = Date.now();
      const [stage, steps, eta, progress] = await page.evaluate(() => [
        document.querySelector('#stage').textContent,
        document.querySelector('#step-count').textContent,
        document.querySelector('#eta').textContent,
        document.querySelector('#progress').value,
      ]);
      log(
        `job ${state}: stage ${stage} ${steps} ETA ${eta} progress ${(Number(progress) * 100).toFixed(0)} %`,
      );
    }
    await new Promise((r) => setTimeout(r, 1000));
  }
  if (state !== 'done') {
    const err = await page.$eval('#job-error', (e) => e.textContent.trim());
    throw new Error(`the job ended ${state}: ${err}`);
  }
  await page.waitForFunction(
    (prev) => {
      const id = document.querySelector('#results').dataset.loaded;
      return Boolean(id) && id !== prev;
    },
    { timeout: STEP_TIMEOUT_MS },
    previous,
  );
  return page.$eval('#results', (e) => e.dataset.loaded);
}

async function main() {
  const executablePath = process.env.CHROMIUM || '/usr/bin/chromium';
  const browser = await step('start chromium', () =>
    puppeteer.launch({
      executablePath,
      headless: true,
      args: [
        '--no-sandbox',
        '--use-angle=swiftshader',
        '--enable-unsafe-swiftshader',
        '--ignore-gpu-blocklist',
        '--window-size=1440,960',
      ],
    }),
  );
  const browserPid = browser.process() ? browser.process().pid : null;
  try {
    const origin = new URL(url).origin;
    await browser
      .defaultBrowserContext()
      .overridePermissions(origin, ['clipboard-read', 'clipboard-write', 'clipboard-sanitized-write']);
    const page = await browser.newPage();
    await page.setViewport({ width: 1440, height: 960 });
    page.on('console', (m) => {
      const line = `console.${m.type()}: ${m.text()}`;
      logLines.push(line);
      const refused = /^Failed to load resource: the server responded with a status of 4\d\d/.test(m.text());
      if (
        m.type() === 'error' &&
        refused &&
        refusalsExpected.has(new URL(m.location().url || url).pathname)
      ) {
        log(`${line} (expected)`);
      } else if (m.type() === 'error') {
        const loc = m.location();
        consoleErrors.push(`${m.text()}${loc && loc.url ? ` (${loc.url})` : ''}`);
        log(line);
      }
    });
    page.on('pageerror', (e) => {
      consoleErrors.push(`page error: ${e.message}`);
      log(`page error: ${e.message}`);
    });
    page.on('response', (r) => {
      if (r.status() >= 400) logLines.push(`HTTP ${r.status()} ${r.request().method()} ${r.url()}`);
      if (r.request().method() === 'POST' && new URL(r.url()).pathname === '/api/v1/jobs')
        jobPosts.push(r.status());
      if (r.request().method() === 'POST' && new URL(r.url()).pathname === '/api/v1/render') {
        let body = null;
        let camera = null;
        try {
          body = JSON.parse(r.request().postData() || 'null');
        } catch {
          body = null;
        }
        try {
          camera = JSON.parse(r.headers()['x-vecset-camera'] || 'null');
        } catch {
          camera = null;
        }
        renderCameras.push({ body, camera, status: r.status() });
      }
    });

    await step('open the page', async () => {
      await page.goto(url, { waitUntil: 'load', timeout: STEP_TIMEOUT_MS });
      await page.waitForSelector('body[data-ready="1"]', { timeout: STEP_TIMEOUT_MS });
      const options = await page.$$eval('#demo-select option', (os) => os.map((o) => o.textContent));
      check(
        options.length > 0 && options.some((o) => /snowman/i.test(o)),
        `no snowman among the demos: ${options.join(', ')}`,
      );
    });

    // No object is loaded yet: a toy model's notice is advice for the one to open.
    const schema = await step("the model's camera and the toy-model notice", async () => {
      const s = await page.evaluate(async () => (await fetch('/api/v1/schema')).json());
      check(s.camera && s.camera.projection, `the schema has no camera: ${JSON.stringify(s.camera)}`);
      check(s.domain && s.domain.domain, `the schema has no domain: ${JSON.stringify(s.domain)}`);
      const line = await text(page, '#model-camera');
      log(`schema camera ${JSON.stringify(s.camera)}; shown: "${line}"`);
      check(await visible(page, '#model-camera'), 'the model camera line is not shown');
      check(
        line.includes(s.camera.projection),
        `the model camera line "${line}" does not say ${s.camera.projection}`,
      );
      check(
        line.includes(`${s.camera.image_size} px`),
        `the model camera line "${line}" lacks the image size`,
      );
      const elev = s.kinds.edit.params.elevation;
      const range = await page.$eval('#elevation', (e) => [Number(e.min), Number(e.max)]);
      log(`elevation: the server takes ${elev.min} to ${elev.max}, the field ${range[0]} to ${range[1]}`);
      check(
        range[0] >= elev.min && range[1] <= elev.max,
        `the elevation field takes ${range} beyond the server's ${elev.min} to ${elev.max}`,
      );
      await setValue(page, '#elevation', '90');
      const clamped = Number(await page.$eval('#elevation', (e) => e.value));
      check(clamped <= elev.max, `elevation 90 typed stays ${clamped}, beyond ${elev.max}`);
      await setValue(page, '#elevation', '0');
      const fields = await page.$$eval('#advanced-params input', (is) => is.map((i) => i.dataset.param));
      const names = s.edit_parameters.map((p) => p.name);
      log(`advanced fields: ${fields.join(', ')}`);
      check(
        JSON.stringify(fields) === JSON.stringify(names),
        `the advanced fields ${fields} are not the schema's edit parameters ${names}`,
      );
      const toy = s.domain.domain !== 'general';
      log(`domain ${s.domain.domain}; notice: "${s.domain.notice}"`);
      for (const id of ['#domain-notice', '#run-notice']) {
        const shown = await visible(page, id);
        if (toy) {
          check(shown, `the toy-model notice ${id} is not visible`);
          const t = await text(page, id);
          check(t.includes(s.domain.notice), `${id} says "${t}", not the schema's notice`);
        } else {
          check(!shown, `${id} is shown for a general model`);
        }
      }
      return s;
    });

    await step('load the snowman demo', async () => {
      const value = await page.$$eval(
        '#demo-select option',
        (os) => (os.find((o) => /snowman/i.test(o.textContent)) || os[0]).value,
      );
      await page.select('#demo-select', value);
      await page.click('#load-demo');
      await page.waitForFunction(
        () =>
          document.querySelector('#viewport-empty').hidden && !document.querySelector('#load-demo').disabled,
        { timeout: STEP_TIMEOUT_MS },
      );
      const info = await text(page, '#mesh-info');
      check(/snowman/i.test(info), `mesh info: "${info}"`);
      const cov = await viewportCoverage(page);
      log(`3-D view: ${(cov.share * 100).toFixed(1)} % of ${cov.width}x${cov.height} pixels are the object`);
      check(cov.share > 0.005, `the 3-D view looks blank (${(cov.share * 100).toFixed(2)} % non-background)`);
      await shot(page, 'loaded.png');
      await checkNotice(page, schema, false, 'with the snowman demo (a toy-world object) loaded');
    });

    await step('render an oblique view (azimuth 30, elevation 15): camera and overlay', async () => {
      await renderAt(page, 30, 15);
      await checkViewerCamera(page, schema);
      await checkOverlay(page, 'overlay_oblique.png');
    });

    await step('render the view at azimuth 0, elevation 0', () => renderAt(page, 0, 0));

    await step("the 3-D view's camera is the render's", () => checkViewerCamera(page, schema));

    await step('the overlay lines up with the 3-D view', () => checkOverlay(page, 'overlay.png'));

    await step('orbit the 3-D view and come back to the edit view', async () => {
      const before = await page.evaluate(() => window.vecsetEditor.viewer.cameraState());
      const r = await page.$eval('#viewport', (e) => {
        const b = e.getBoundingClientRect();
        return { x: b.left + b.width / 2, y: b.top + b.height / 2 };
      });
      await page.mouse.move(r.x, r.y);
      await page.mouse.down();
      for (let k = 1; k <= 10; k += 1) await page.mouse.move(r.x + 12 * k, r.y + 3 * k);
      await page.mouse.up();
      const moved = await page.evaluate(() => window.vecsetEditor.viewer.cameraState());
      const dist = Math.hypot(...moved.eye.map((v, k) => v - before.eye[k]));
      log(`orbit: the eye moved by ${dist.toFixed(3)} (${moved.projection})`);
      check(dist > 0.05, `the orbit controls did not move the camera (${dist})`);
      check(
        moved.projection === before.projection,
        `the orbit changed the projection to ${moved.projection}`,
      );
      await page.click('#reset-camera');
      await checkViewerCamera(page, schema);
    });

    const area = await step('paint the mask over the top of the object', async () => {
      const top = await objectTop(page, '#mask-canvas');
      check(top, 'the rendered view shows no object');
      log(`object top at y=${top.top}, x ${top.x0}..${top.x1} in a ${top.width}x${top.height} picture`);
      const box = { x0: top.x0 - 6, x1: top.x1 + 6, y0: Math.max(2, top.top - 6), y1: top.top + 28 };
      await page.$eval('#brush-size', (e) => {
        e.value = '20';
        e.dispatchEvent(new Event('input', { bubbles: true }));
      });
      await page.click('#tool-brush');
      await paintBox(page, '#mask-canvas', box);
      const coverage = parseFloat(await text(page, '#mask-coverage'));
      log(`mask coverage ${coverage} %`);
      check(coverage > 0, `mask coverage is ${coverage} % after painting`);
      return box;
    });

    await step('paint the edited view white over the same area', async () => {
      await page.click('#color-white');
      await page.$eval('#edited-size', (e) => {
        e.value = '20';
        e.dispatchEvent(new Event('input', { bubbles: true }));
      });
      await paintBox(page, '#edited-canvas', area);
      const cx = Math.round((area.x0 + area.x1) / 2);
      const cy = Math.round((area.y0 + area.y1) / 2);
      const px = await page.$eval(
        '#edited-canvas',
        (c, x, y) => [...c.getContext('2d').getImageData(x, y, 1, 1).data],
        cx,
        cy,
      );
      check(
        px[0] > 245 && px[1] > 245 && px[2] > 245,
        `the edited view at (${cx}, ${cy}) is not white: ${px}`,
      );
      await shot(page, 'masked.png', '#step-mask');
      await shot(page, 'edited.png', '#step-edited');
    });

    const painted = { mask: await signature(page, 'mask'), edited: await signature(page, 'edited') };

    await step('undo restores the mask after Clear (Ctrl+Z), redo clears it again', async () => {
      const coverage = await text(page, '#mask-coverage');
      await page.click('#tool-clear');
      check((await text(page, '#mask-coverage')) === '0.0 %', 'Clear left a mask');
      check(!(await page.$eval('#mask-undo', (b) => b.disabled)), 'the Undo button is disabled after Clear');
      await keyWith(page, ['Control'], 'KeyZ');
      check((await signature(page, 'mask')) === painted.mask, 'Ctrl+Z after Clear did not restore the mask');
      check((await text(page, '#mask-coverage')) === coverage, `the coverage is not ${coverage} again`);
      await keyWith(page, ['Control', 'Shift'], 'KeyZ');
      check((await text(page, '#mask-coverage')) === '0.0 %', 'Ctrl+Shift+Z did not clear the mask again');
      await keyWith(page, ['Control'], 'KeyZ');
      await page.click('#tool-invert');
      check((await signature(page, 'mask')) !== painted.mask, 'Invert changed nothing');
      await page.click('#mask-undo');
      check((await signature(page, 'mask')) === painted.mask, 'the Undo button did not undo Invert');
      await page.click('#mask-redo');
      check((await signature(page, 'mask')) !== painted.mask, 'the Redo button did not redo Invert');
      await page.click('#mask-undo');
      check((await signature(page, 'mask')) === painted.mask, 'the mask is not back after Invert, undone');
      check((await signature(page, 'edited')) === painted.edited, "the mask's undo changed the edited view");
    });

    await step('undo in the edited view: Reset, Ctrl+Z', async () => {
      await page.click('#edited-reset');
      check((await signature(page, 'edited')) !== painted.edited, 'Reset changed nothing');
      await keyWith(page, ['Control'], 'KeyZ');
      check(
        (await signature(page, 'edited')) === painted.edited,
        'Ctrl+Z after Reset did not bring the painting back',
      );
      check((await signature(page, 'mask')) === painted.mask, "the edited view's undo changed the mask");
    });

    await step('[ and ] change the size of the brush under the pointer', async () => {
      const box = await page.$eval('#mask-canvas', (c) => {
        const r = c.getBoundingClientRect();
        return { x: r.left + r.width * 0.9, y: r.top + r.height * 0.9 };
      });
      await page.mouse.move(box.x, box.y);
      const size = () => page.$eval('#brush-size', (e) => Number(e.value));
      const before = await size();
      await page.keyboard.press('BracketRight');
      const larger = await size();
      await page.keyboard.press('BracketLeft');
      await page.keyboard.press('BracketLeft');
      const smaller = await size();
      const label = await text(page, '#brush-size-value');
      log(`brush size ${before} -> ] ${larger} -> [ [ ${smaller} (label "${label}")`);
      check(larger > before && smaller < larger, `] and [ gave ${before}, ${larger}, ${smaller}`);
      check(label === `${smaller} px`, `the size label says "${label}", not ${smaller} px`);
      await setValue(page, '#brush-size', String(before));
      await page.mouse.move(5, 5);
      check((await signature(page, 'mask')) === painted.mask, 'the size keys changed the mask');
    });

    await step('the mask survives a re-render of the same view', async () => {
      await renderAgain(page);
      const shown = await shownMessage(page);
      check(!shown, `message shown: ${shown}`);
      check((await signature(page, 'mask')) === painted.mask, 'rendering the same view again lost the mask');
      check(
        (await signature(page, 'edited')) === painted.edited,
        'rendering the same view again lost the edited view',
      );
      await page.click('#mask-undo');
      const undone = await signature(page, 'mask');
      await page.click('#mask-redo');
      check(
        undone !== painted.mask && (await signature(page, 'mask')) === painted.mask,
        'the undo steps did not survive the re-render',
      );
    });

    await step('a new view asks before it drops the mask (kept on "Keep painting")', async () => {
      await setValue(page, '#azimuth', '15');
      const renders = colourRenders();
      await page.click('#render-view');
      await page.waitForSelector('#confirm[open]', { timeout: STEP_TIMEOUT_MS });
      await shot(page, 'confirm.png');
      const question = await answerConfirm(page, false);
      check(/mask/.test(question), `the question does not name the mask: "${question}"`);
      await page.waitForFunction(() => !document.querySelector('#render-view').disabled, {
        timeout: STEP_TIMEOUT_MS,
      });
      check(colourRenders() === renders, 'the new view was rendered although the painting was kept');
      check((await signature(page, 'mask')) === painted.mask, 'keeping the painting lost the mask');
      const label = await text(page, '#view-label');
      check(/azimuth 0°/.test(label), `the view label says "${label}"`);
      await setValue(page, '#azimuth', '0');
      await page.click('#reset-camera');
    });

    const ADVANCED_STEPS = 12;
    await step('advanced parameters: a value out of range is refused, steps set', async () => {
      await page.click('#advanced summary');
      await page.waitForFunction(() => document.querySelector('#advanced').open, { timeout: 5000 });
      const spec = schema.edit_parameters.find((p) => p.name === 'steps');
      const preset = await page.$eval('#preset', (e) => e.value);
      const placeholder = await page.$eval('#edit-steps', (e) => e.placeholder);
      log(`steps: the ${preset} preset's ${spec.defaults[preset]}, placeholder "${placeholder}"`);
      check(
        Number(placeholder) === spec.defaults[preset],
        `the steps field's placeholder is "${placeholder}"`,
      );
      const strength = schema.edit_parameters.find((p) => p.name === 'strength');
      await page.type('#edit-strength', String(strength.max + 1));
      const submitted = jobPosts.length;
      await page.click('#run');
      await page.waitForFunction(() => !document.querySelector('#message').hidden, { timeout: 5000 });
      const shown = await shownMessage(page);
      log(`refused: "${shown}"`);
      check(/strength/.test(shown), `the error does not name strength: "${shown}"`);
      check(
        await page.$eval('#edit-strength', (e) => e.classList.contains('invalid') || !e.checkValidity()),
        'the strength field is not marked',
      );
      check((await text(page, '#state')) === 'idle', `the state is ${await text(page, '#state')}`);
      check(jobPosts.length === submitted, 'a job was sent');
      await shot(page, 'advanced_refused.png', '#step-run');
      await setValue(page, '#edit-strength', '');
      await page.click('#message-close');
      await page.type('#edit-steps', String(ADVANCED_STEPS));
      const count = await text(page, '#advanced-count');
      check(/1 set/.test(count), `the advanced panel says "${count}"`);
      await shot(page, 'advanced.png', '#step-run');
    });

    const jobId = await step('run the edit until it is done', () => runUntilDone(page, 'running.png'));

    await step("the advanced parameter reached the job's request", async () => {
      const job = await page.evaluate(async (id) => (await fetch(`/api/v1/jobs/${id}`)).json(), jobId);
      const edit = job.request && job.request.params && job.request.params.edit;
      log(`job ${jobId}: params.edit ${JSON.stringify(edit)}, steps ${job.steps}; ${job.command}`);
      check(edit && edit.steps === ADVANCED_STEPS, `params.edit is ${JSON.stringify(edit)}`);
      check(Object.keys(edit).length === 1, `params.edit has more than steps: ${JSON.stringify(edit)}`);
      check(/--steps 12\b/.test(job.command || ''), `the command lacks --steps 12: ${job.command}`);
    });

    await step('check the result in the 3-D view', async () => {
      const shown = await page.$eval('#message', (e) => (e.hidden ? '' : e.textContent.trim()));
      check(!shown, `error shown: ${shown}`);
      const cov = await viewportCoverage(page);
      log(`3-D view after the edit: ${(cov.share * 100).toFixed(1)} % object`);
      check(cov.share > 0.005, `the 3-D view looks blank after the edit (${(cov.share * 100).toFixed(2)} %)`);
      await shot(page, 'done.png');
    });

    await step('compare side by side and by distance', async () => {
      await page.click('#mode-split');
      const cov = await viewportCoverage(page);
      check(cov.share > 0.005, 'the side-by-side view looks blank');
      await shot(page, 'compare.png');
      await page.click('#distance-colors');
      await page.waitForSelector('#legend:not([hidden])', { timeout: STEP_TIMEOUT_MS });
      const legend = await text(page, '#legend');
      log(`legend: ${legend.replace(/\s+/g, ' ')}`);
      await shot(page, 'distance.png');
      await page.click('#mode-result');
    });

    await step('download result.glb', async () => {
      const href = await page.$eval('#download-result', (a) => a.href);
      check(href && href.includes(`/api/v1/jobs/${jobId}/files/result.glb`), `download link: ${href}`);
      const head = await page.evaluate(async (u) => {
        const r = await fetch(u);
        const b = new Uint8Array(await r.arrayBuffer());
        return {
          status: r.status,
          type: r.headers.get('content-type'),
          bytes: b.length,
          magic: String.fromCharCode(...b.slice(0, 4)),
        };
      }, href);
      log(`result.glb: HTTP ${head.status}, ${head.type}, ${head.bytes} bytes, starts with "${head.magic}"`);
      check(
        head.status === 200 && head.magic === 'glTF',
        `result.glb does not start with glTF: ${JSON.stringify(head)}`,
      );
    });

    await step('the uploaded mask and edited view', async () => {
      const inputs = await page.evaluate(async (id) => {
        const job = await (await fetch(`/api/v1/jobs/${id}`)).json();
        const out = {};
        for (const name of ['mask', 'edited_view']) {
          const asset = job.request.inputs[name];
          const info = await (await fetch(`/api/v1/assets/${asset}/info`)).json();
          const bitmap = await createImageBitmap(await (await fetch(`/api/v1/assets/${asset}`)).blob());
          const c = document.createElement('canvas');
          c.width = bitmap.width;
          c.height = bitmap.height;
          const ctx = c.getContext('2d', { willReadFrequently: true });
          ctx.drawImage(bitmap, 0, 0);
          const d = ctx.getImageData(0, 0, c.width, c.height).data;
          let white = 0;
          let other = 0;
          for (let i = 0; i < d.length; i += 4) {
            const bw = d[i] === d[i + 1] && d[i + 1] === d[i + 2] && (d[i] === 0 || d[i] === 255);
            if (!bw) other += 1;
            else if (d[i] === 255) white += 1;
          }
          out[name] = { format: info.format, width: bitmap.width, height: bitmap.height, white, other };
        }
        return out;
      }, jobId);
      const m = inputs.mask;
      log(
        `mask: ${m.format} ${m.width}x${m.height}, ${m.white} white pixels, ${m.other} neither black nor white`,
      );
      check(m.format === 'png' && m.width === 512 && m.height === 512, `mask: ${JSON.stringify(m)}`);
      check(
        m.other === 0 && m.white > 0,
        `the mask is not black/white with white pixels: ${JSON.stringify(m)}`,
      );
      const e = inputs.edited_view;
      log(`edited view: ${e.format} ${e.width}x${e.height}`);
      check(e.width === 512 && e.height === 512, `edited view: ${JSON.stringify(e)}`);
    });

    await step('report, diagnostics, history and command', async () => {
      const rows = await page.$$eval('#report-table tr', (trs) => trs.map((tr) => tr.textContent.trim()));
      log(`report table: ${rows.length} rows (${rows.slice(0, 6).join(' | ')} ...)`);
      check(rows.length > 1, 'the report table is empty');
      const report = await page.evaluate(
        async (id) => (await fetch(`/api/v1/jobs/${id}/files/report.json`)).json(),
        jobId,
      );
      const warnings = Array.isArray(report.warnings) ? report.warnings : [];
      log(`report warnings: ${JSON.stringify(warnings)}`);
      check(Array.isArray(report.warnings), 'the report has no warnings array');
      // The demo is a toy-world object: a toy model has nothing to warn of.
      if (schema.domain.domain !== 'general')
        check(!warnings.includes(schema.domain.notice), "the report warns of a toy-world object");
      const shownWarnings = await page.$$eval('#job-warnings li', (lis) => lis.map((li) => li.textContent));
      const boxShown = await visible(page, '#job-warnings-box');
      check(
        boxShown === warnings.length > 0,
        `the warnings box is ${boxShown ? 'shown' : 'hidden'} with ${warnings.length} warning(s)`,
      );
      check(
        JSON.stringify(shownWarnings) === JSON.stringify(warnings),
        `the page shows the warnings ${JSON.stringify(shownWarnings)}`,
      );
      const images = await page.$$eval('#diagnostics img', (imgs) =>
        imgs.map((i) => ({ src: i.src, ok: i.complete && i.naturalWidth > 0 })),
      );
      log(
        `diagnostics images: ${images.map((i) => `${i.src.split('/').pop()} ${i.ok ? 'ok' : 'not loaded'}`).join(', ') || 'none'}`,
      );
      check(
        images.every((i) => i.ok),
        'a diagnostics image did not load',
      );
      const ids = await page.$$eval('#history li', (lis) => lis.map((li) => li.dataset.id));
      check(ids.includes(jobId), `the history does not list job ${jobId}: ${ids}`);
      const command = await text(page, '#command');
      check(command.length > 0, 'no command line shown');
      await page.click('#copy-command');
      await page.waitForFunction(() => document.querySelector('#copy-status').textContent !== '', {
        timeout: 5000,
      });
      const copied = await text(page, '#copy-status');
      log(`copy command: ${copied}; command: ${command.slice(0, 160)}${command.length > 160 ? '...' : ''}`);
      await page.evaluate(() => document.querySelector('#step-run').scrollIntoView());
      await shot(page, 'report.png');
    });

    await step('the job history a page at a time ("Load older jobs")', async () => {
      // Two more jobs (cancelled at once) and pages of one job.
      const more = await page.evaluate(async (id) => {
        const job = await (await fetch(`/api/v1/jobs/${id}`)).json();
        const ids = [];
        for (let k = 0; k < 2; k += 1) {
          const body = {
            kind: 'edit',
            inputs: job.request.inputs,
            params: { ...job.request.params, edit: { steps: 1 } },
          };
          const r = await fetch('/api/v1/jobs', {
            method: 'POST',
            headers: { 'Content-Type': 'application/json' },
            body: JSON.stringify(body),
          });
          const j = await r.json();
          ids.push(j.id);
          await fetch(`/api/v1/jobs/${j.id}/cancel`, { method: 'POST' });
        }
        return ids;
      }, jobId);
      log(`two more jobs: ${more.join(', ')}`);
      await page.evaluate(() => {
        window.vecsetEditor.state.historyPage = 1;
      });
      const ids = () => page.$$eval('#history li[data-id]', (lis) => lis.map((li) => li.dataset.id));
      await page.click('#refresh-history');
      await page.waitForFunction(
        () =>
          document.querySelectorAll('#history li[data-id]').length === 1 &&
          !document.querySelector('#history-more').hidden,
        { timeout: STEP_TIMEOUT_MS },
      );
      const seen = [];
      for (let k = 0; k < 5 && !(await page.$eval('#history-more', (b) => b.hidden)); k += 1) {
        seen.push((await ids()).length);
        await page.click('#history-more');
        await page.waitForFunction(
          (n) => document.querySelectorAll('#history li[data-id]').length > n,
          { timeout: STEP_TIMEOUT_MS },
          seen[seen.length - 1],
        );
      }
      const all = await ids();
      log(
        `history pages: ${seen.join(' -> ')} -> ${all.length} jobs (${all.join(', ')}); "${await text(page, '#history-count')}"`,
      );
      const expected = [...more].reverse().concat([jobId]);
      check(JSON.stringify(all) === JSON.stringify(expected), `the history lists ${all}, not ${expected}`);
      check(
        await page.$eval('#history-more', (b) => b.hidden),
        '"Load older jobs" is still shown on the last page',
      );
      await page.click('#refresh-history');
      await page.waitForFunction(() => document.querySelector('#history-count').textContent !== '', {
        timeout: STEP_TIMEOUT_MS,
      });
      check(
        (await ids()).length === 3,
        `a refresh shows ${(await ids()).length} jobs, not the 3 shown before`,
      );
      await page.evaluate(() => {
        window.vecsetEditor.state.historyPage = 50;
      });
      await shot(page, 'history.png', '#step-history');
    });

    await step('two views: keep this one, paint a second at elevation 15, run both', async () => {
      await page.click('#keep-view');
      await page.waitForFunction(() => document.querySelectorAll('#kept-views figure').length === 1, {
        timeout: STEP_TIMEOUT_MS,
      });
      const caption = await text(page, '#kept-views figcaption');
      check(/azimuth 0°, elevation 0°/.test(caption), `the kept view says "${caption}"`);
      const coverage = parseFloat(await text(page, '#mask-coverage'));
      check(coverage === 0, `the mask was not cleared for the next view (${coverage} %)`);
      await renderAt(page, 0, 15);
      const top = await objectTop(page, '#mask-canvas');
      check(top, 'the second view shows no object');
      // Below the first view's mask: this view runs on the first one's result, whose top is gone.
      const box = { x0: top.x0 - 6, x1: top.x1 + 6, y0: top.top + 40, y1: top.top + 70 };
      await page.click('#tool-brush');
      await paintBox(page, '#mask-canvas', box);
      await page.click('#color-white');
      await paintBox(page, '#edited-canvas', box);
      await shot(page, 'two-views.png', '#step-run');
      const id = await runUntilDone(page, '', jobId);
      const job = await page.evaluate(async (j) => (await fetch(`/api/v1/jobs/${j}`)).json(), id);
      const more = job.request.inputs.more_views || [];
      log(`job ${id}: first view at elevation ${job.request.params.elevation}, more views ${JSON.stringify(more)}`);
      check(job.request.params.elevation === 0, `the first view is at elevation ${job.request.params.elevation}`);
      check(more.length === 1 && more[0].elevation === 15, `inputs.more_views is ${JSON.stringify(more)}`);
      check(/--view 0,15,/.test(job.command || ''), `the command lacks --view 0,15,...: ${job.command}`);
      const report = await page.evaluate(
        async (j) => (await fetch(`/api/v1/jobs/${j}/files/report.json`)).json(),
        id,
      );
      check(report.views && report.views.length === 2, `the report lists ${report.views && report.views.length} views`);
      await page.click('#kept-views button');
      check((await page.$$('#kept-views figure')).length === 0, 'the kept view was not dropped');
      // The painting the later steps keep is this view's now.
      painted.mask = await signature(page, 'mask');
      painted.edited = await signature(page, 'edited');
    });

    await step('files dropped on the page: a broken mesh refused, a GLB opened', async () => {
      const broken = Buffer.from('glTF this is not a mesh').toString('base64');
      await dropFile(page, '#mask-canvas', 'broken.glb', 'model/gltf-binary', broken, [
        'dragenter',
        'dragover',
      ]);
      check(await visible(page, '#drop-zone'), 'no drop hint while a file is dragged over the page');
      check(
        await page.$eval('#step-mask .canvas-box', (e) => e.classList.contains('drop-here')),
        'the mask is not marked as the drop target under the pointer',
      );
      await shot(page, 'dragging.png');
      await dropFile(page, '#mask-canvas', 'broken.glb', 'model/gltf-binary', broken, ['dragleave']);
      check(!(await visible(page, '#drop-zone')), 'the drop hint stays after the drag left');
      refusalsExpected.add('/api/v1/assets');
      await dropFile(page, '#viewport', 'broken.glb', 'model/gltf-binary', broken);
      await page.waitForFunction(() => !document.querySelector('#message').hidden, {
        timeout: STEP_TIMEOUT_MS,
      });
      const refused = await shownMessage(page);
      log(`broken.glb: "${refused}"`);
      check(/broken\.glb/.test(refused) && /HTTP 4\d\d/.test(refused), `the refusal shown: "${refused}"`);
      check((await signature(page, 'mask')) === painted.mask, 'a refused upload dropped the mask');
      check(!(await page.$eval('#confirm', (d) => d.open)), 'a refused upload asked to drop the painting');
      await shot(page, 'refused.png');
      const glb = fs
        .readFileSync(path.join(here, '..', '..', 'web', 'demos', 'mushroom.glb'))
        .toString('base64');
      await dropFile(page, '#viewport', 'dropped_mushroom.glb', '', glb);
      await answerConfirm(page, true);
      await page.waitForFunction(
        () => /dropped_mushroom\.glb/.test(document.querySelector('#mesh-info').textContent),
        { timeout: STEP_TIMEOUT_MS },
      );
      refusalsExpected.delete('/api/v1/assets');
      const shown = await shownMessage(page);
      check(!shown, `message shown: ${shown}`);
      const cov = await viewportCoverage(page);
      check(cov.share > 0.005, `the 3-D view looks blank after the drop (${(cov.share * 100).toFixed(2)} %)`);
      check((await text(page, '#mask-coverage')) === '0.0 %', 'the mask of the old object is still there');
      await shot(page, 'dropped.png');
      await checkNotice(page, schema, false, 'with a copy of the mushroom demo opened');
    });

    await step('an off-centre mesh: camera and overlay at azimuth 30, elevation 15', async () => {
      const file = path.join(artefacts, 'off_centre.obj');
      fs.writeFileSync(file, offCentreObj());
      const input = await page.$('#file-input');
      await input.uploadFile(file);
      await page.waitForFunction(
        () => /off_centre\.obj/.test(document.querySelector('#mesh-info').textContent),
        { timeout: STEP_TIMEOUT_MS },
      );
      await checkNotice(page, schema, true, 'with an OBJ of our own (not a toy-world object) opened');
      await renderAt(page, 30, 15);
      await checkViewerCamera(page, schema);
      const rendered = renderCameras.filter((r) => r.body && r.body.pass === 'color');
      const { target } = rendered[rendered.length - 1].camera;
      log(`the camera looks at ${target.map((x) => x.toFixed(3))}`);
      check(Math.hypot(...target) > 0.1, `the camera of the off-centre mesh looks at ${target}`);
      await checkOverlay(page, 'overlay_off_centre.png');
    });

    await step('a picture dropped on the mask becomes the mask', async () => {
      const png = await page.evaluate(async () => {
        const c = document.createElement('canvas');
        c.width = 64;
        c.height = 64;
        const ctx = c.getContext('2d');
        ctx.fillStyle = '#000';
        ctx.fillRect(0, 0, 64, 64);
        ctx.fillStyle = '#fff';
        ctx.fillRect(0, 0, 32, 64);
        const blob = await new Promise((r) => c.toBlob(r, 'image/png'));
        const bytes = new Uint8Array(await blob.arrayBuffer());
        return btoa(String.fromCharCode(...bytes));
      });
      await dropFile(page, '#mask-canvas', 'half.png', 'image/png', png);
      await page.waitForFunction(() => document.querySelector('#mask-coverage').textContent === '50.0 %', {
        timeout: STEP_TIMEOUT_MS,
      });
      await keyWith(page, ['Control'], 'KeyZ');
      const after = await text(page, '#mask-coverage');
      check(after === '0.0 %', `Ctrl+Z after the dropped mask leaves ${after}`);
    });

    await step('50 undo steps', async () => {
      const r = await page.evaluate(() => {
        const { mask } = window.vecsetEditor;
        mask.clear();
        for (let k = 0; k < 55; k += 1) mask.invert();
        const kept = mask.history.undoSteps.length;
        let undone = 0;
        while (mask.undo()) undone += 1;
        return { kept, undone, coverage: mask.coverage() };
      });
      log(`after 56 changes: ${r.kept} steps kept, ${r.undone} undone, coverage ${r.coverage}`);
      check(r.kept === 50 && r.undone === 50, `${r.kept} steps kept, ${r.undone} undone (not 50)`);
      // 56 changes (Clear and 55 inverts), 50 undone: back after the 6th, an odd number of inverts.
      check(r.coverage === 1, `the mask 50 steps back covers ${r.coverage}, not all of the picture`);
    });

    await step('console', async () => {
      check(
        consoleErrors.length === 0,
        `${consoleErrors.length} console error(s): ${consoleErrors.join(' | ')}`,
      );
    });
  } finally {
    await browser.close().catch(() => {
      if (browserPid) {
        try {
          process.kill(browserPid, 'SIGKILL');
        } catch {
          // already gone
        }
      }
    });
  }
}

let ok = true;
try {
  await main();
} catch (e) {
  ok = false;
  if (!failures.length) failures.push(e.message);
}
if (consoleErrors.length && !failures.some((f) => f.startsWith('console'))) {
  ok = false;
  failures.push(`console errors: ${consoleErrors.join(' | ')}`);
}
fs.writeFileSync(path.join(artefacts, 'browser.log'), `${logLines.join('\n')}\n`);
console.log('');
console.log('[browser] timings:');
for (const t of timings)
  console.log(`  ${t.ok ? 'ok  ' : 'FAIL'} ${t.seconds.toFixed(1).padStart(7)} s  ${t.name}`);
console.log(`  total ${((Date.now() - t0) / 1000).toFixed(1)} s`);
if (ok) {
  console.log(`[browser] PASS (screenshots and log in ${artefacts})`);
  process.exit(0);
}
console.log(`[browser] FAIL: ${failures.join('; ')}`);
console.log(`[browser] screenshots and log in ${artefacts}`);
process.exit(1);
