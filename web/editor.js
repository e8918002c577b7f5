// The vecset web editor: load an object, pick and render the edit view, paint the mask and the
// edited view, run the edit on the server and compare the result with the source.
import { api, ApiError, ENDED, watchJob } from './api.js';
import { ColorPainter, MaskPainter, downloadBlob } from './paint.js';
import { Viewer, parseMesh, snap } from './viewer.js';
import { colormapCss, distanceObject } from './distance.js';

const $ = (id) => document.getElementById(id);

const state = {
  demos: [],
  mesh: null, // { id, format, name, info }
  sourceObject: null,
  picture: null, // ImageBitmap of the rendered source view
  pictureBlob: null,
  pictureUrl: null,
  view: null, // { azimuth, elevation } the picture was rendered at
  camera: null, // where the server's camera sat for the picture (X-Vecset-Camera), or null
  job: null, // the job shown in step 5
  watcher: null,
  resultFor: null, // id of the job whose result is in the 3-D view
  distance: null,
  schemaParams: {},
  modelCamera: null, // GET /schema camera: the model's own camera (model frame)
  domain: null, // GET /schema domain: { domain, notice }
};

// ---------------------------------------------------------------- messages and formatting

function errorText(e) {
  if (e instanceof ApiError) return e.describe();
  return (e && e.message) || String(e);
}

function showMessage(text, kind = 'error') {
  $('message-text').textContent = text;
  $('message').className = kind === 'info' ? 'message info' : 'message';
  $('message').hidden = false;
}

function hideMessage() {
  $('message').hidden = true;
}

function reportError(context, e) {
  showMessage(`${context}: ${errorText(e)}`);
}

// Runs an action from a button: the button is disabled meanwhile and errors are shown.
async function action(button, context, fn) {
  if (button) button.disabled = true;
  try {
    hideMessage();
    return await fn();
  } catch (e) {
    reportError(context, e);
    return undefined;
  } finally {
    if (button) button.disabled = false;
    updateControls();
  }
}

const intFormat = new Intl.NumberFormat('en-US');

function formatNumber(v, key = '') {
  if (typeof v !== 'number' || !Number.isFinite(v)) return String(v);
  if (Number.isInteger(v)) return intFormat.format(v);
  if (/second|_s$|time/.test(key)) return v.toFixed(2);
  const a = Math.abs(v);
  if (a >= 1000) return intFormat.format(Math.round(v));
  if (a >= 1) return v.toFixed(3);
  return v.toPrecision(3);
}

function formatSeconds(s) {
  if (s === null || s === undefined || !Number.isFinite(s)) return '–';
  if (s < 60) return `${s.toFixed(s < 10 ? 1 : 0)} s`;
  const m = Math.floor(s / 60);
  return `${m} min ${Math.round(s - 60 * m)} s`;
}

function formatBytes(n) {
  if (!Number.isFinite(n)) return '';
  if (n < 1024) return `${n} B`;
  if (n < 1024 * 1024) return `${(n / 1024).toFixed(1)} KB`;
  return `${(n / 1024 / 1024).toFixed(1)} MB`;
}

function inputRange(input) {
  return [input.min !== '' ? Number(input.min) : -Infinity, input.max !== '' ? Number(input.max) : Infinity];
}

// The input's value snapped to 15 degrees inside the input's range.
function snappedAngle(input, value = Number(input.value)) {
  const [lo, hi] = inputRange(input);
  let v = snap(Number.isFinite(value) ? Math.max(lo, Math.min(hi, value)) : 0);
  while (v > hi) v -= 15;
  while (v < lo) v += 15;
  return v;
}

// ---------------------------------------------------------------- 3-D view

const viewer = new Viewer($('viewport'));
viewer.onCameraChange = () => updateOverlay();
// For the browser test and the developer console.
window.vecsetEditor = { viewer, state };

function sameCamera(a, b) {
  if (!a || !b || a.projection !== b.projection) return false;
  const near = (u, v) => u.every((x, k) => Math.abs(x - v[k]) < 1e-6);
  return near(a.eye, b.eye) && near(a.target, b.target) && near(a.up, b.up);
}

// The 3-D view at the picture's camera (the overlay lines up only there).
function atPicture() {
  return viewer.atView && sameCamera(viewer.shown, state.camera);
}

let cameraTicket = 0;

// The 3-D view at (azimuth, elevation): at once with the last placed camera turned there, then
// exactly where the server places the model's camera for this view of the object (a render's
// camera, or a later view, takes precedence over an answer that comes late).
function showView(azimuth, elevation) {
  viewer.setView(azimuth, elevation);
  if (!state.mesh) return;
  const ticket = ++cameraTicket;
  const mesh = state.mesh.id;
  api
    .viewCamera({ mesh, azimuth, elevation })
    .then((camera) => {
      if (ticket !== cameraTicket || !camera || !viewer.atView) return;
      if (!state.mesh || state.mesh.id !== mesh) return;
      viewer.setCamera(camera);
    })
    .catch(() => {
      // The turned camera stays; a render shows the exact one.
    });
}

// The picture's camera, or the view's when there is none (a server without X-Vecset-Camera).
function showPictureView() {
  if (!state.view) return;
  cameraTicket += 1;
  if (state.camera) viewer.setCamera(state.camera);
  else viewer.setView(state.view.azimuth, state.view.elevation);
}

function setMode(mode) {
  viewer.setMode(mode);
  for (const m of ['source', 'result', 'split']) $(`mode-${m}`).classList.toggle('active', m === mode);
  $('split-labels').hidden = mode !== 'split';
  updateOverlay();
  updateLegend();
}

function hasResult() {
  return Boolean(viewer.objects.result);
}

function updateLegend() {
  const on = $('distance-colors').checked && state.distance && viewer.mode !== 'source';
  $('legend').hidden = !on;
}

function updateOverlay() {
  const img = $('view-overlay');
  const atView = state.camera ? atPicture() : viewer.atView;
  const on = $('overlay-toggle').checked && state.pictureUrl && viewer.mode !== 'split' && atView;
  img.hidden = !on;
  img.style.opacity = $('overlay-opacity').value;
}

function showLegend(d) {
  $('legend-bar').style.background = colormapCss();
  $('legend-min').textContent = '0';
  $('legend-mid').textContent = formatNumber(d.max / 2);
  $('legend-max').textContent = `≥ ${formatNumber(d.max)}`;
  $('legend').title =
    `largest ${formatNumber(d.largest)}, mean ${formatNumber(d.mean)} over ` +
    `${intFormat.format(d.count)} vertices (object units)`;
}

// ---------------------------------------------------------------- painters

const mask = new MaskPainter($('mask-canvas'), {
  onChange: (coverage) => {
    $('mask-coverage').textContent = `${(coverage * 100).toFixed(1)} %`;
    if (edited) edited.redrawOverlay();
  },
});
const edited = new ColorPainter($('edited-canvas'), $('edited-overlay'));
edited.setGuide($('show-mask').checked ? () => mask.tintCanvas() : null);

function setTool(tool) {
  mask.setTool(tool);
  $('tool-brush').classList.toggle('active', tool === 'brush');
  $('tool-eraser').classList.toggle('active', tool === 'eraser');
}

function clearPicture() {
  state.picture = null;
  state.pictureBlob = null;
  if (state.pictureUrl) URL.revokeObjectURL(state.pictureUrl);
  state.pictureUrl = null;
  state.view = null;
  state.camera = null;
  $('view-overlay').removeAttribute('src');
  mask.unsetPicture();
  edited.unsetPicture();
  $('view-label').textContent = 'No view rendered.';
  updateOverlay();
}

// ---------------------------------------------------------------- step 1: the object

function describeMesh(mesh) {
  const i = mesh.info || {};
  const parts = [];
  if (Number.isFinite(i.vertices)) parts.push(`${intFormat.format(i.vertices)} vertices`);
  if (Number.isFinite(i.triangles)) parts.push(`${intFormat.format(i.triangles)} triangles`);
  const fmt = (mesh.format || '').toUpperCase();
  return `${mesh.name}: ${parts.join(', ')}${parts.length ? ' · ' : ''}${fmt} ${formatBytes(i.bytes)}`;
}

function clearResult() {
  viewer.setObject('result', null);
  viewer.setObject('distance', null);
  state.distance = null;
  state.resultFor = null;
  $('distance-colors').checked = false;
  viewer.setShowDistance(false);
  setMode('source');
}

async function showSource(mesh, bytes) {
  const object = await parseMesh(bytes, mesh.format);
  state.mesh = mesh;
  state.sourceObject = object;
  viewer.setObject('source', object);
  clearResult();
  clearPicture();
  $('viewport-empty').hidden = true;
  $('mesh-info').textContent = describeMesh(mesh);
  $('mesh-info').classList.remove('muted');
}

async function loadMeshAsset(id, name) {
  const info = await api.assetInfo(id);
  if (info.kind && info.kind !== 'mesh') throw new Error(`asset ${id} is an ${info.kind}, not a mesh`);
  const bytes = await api.assetBytes(id);
  await showSource({ id, format: info.format, name, info }, bytes);
}

function setViewInputs(azimuth, elevation) {
  if (Number.isFinite(azimuth)) $('azimuth').value = azimuth;
  if (Number.isFinite(elevation)) $('elevation').value = elevation;
}

async function loadDemo() {
  const demo = state.demos[Number($('demo-select').value)];
  if (!demo) throw new Error('no demo object to load');
  await loadMeshAsset(demo.mesh, demo.name);
  setViewInputs(demo.azimuth ?? 0, demo.elevation ?? 0);
  showView(...viewInputs());
  $('demo-prompt').textContent = demo.prompt ? `Demo edit: ${demo.prompt}` : '';
  $('demo-prompt').hidden = !demo.prompt;
  $('use-demo-inputs').hidden = !(demo.mask || demo.edited_view);
  state.demo = demo;
}

async function useDemoInputs() {
  const demo = state.demo;
  if (!demo) return;
  setViewInputs(demo.azimuth ?? 0, demo.elevation ?? 0);
  await renderView();
  if (demo.mask) mask.loadMask(await createImageBitmap(await api.assetBlob(demo.mask)));
  if (demo.edited_view) edited.loadImage(await createImageBitmap(await api.assetBlob(demo.edited_view)));
}

async function openFile(file) {
  const info = await api.uploadAsset(file, file.name);
  if (info.kind !== 'mesh') throw new Error(`${file.name} is an ${info.kind}, not a mesh`);
  const bytes = await file.arrayBuffer();
  await showSource({ id: info.id, format: info.format, name: file.name, info }, bytes);
  state.demo = null;
  $('demo-prompt').hidden = true;
  $('use-demo-inputs').hidden = true;
  showView(...viewInputs());
}

// ---------------------------------------------------------------- step 2: the view

function viewInputs() {
  const az = snappedAngle($('azimuth'));
  const el = snappedAngle($('elevation'));
  setViewInputs(az, el);
  return [az, el];
}

function useCurrentView() {
  const v = viewer.currentView();
  const az = snappedAngle($('azimuth'), ((snap(v.azimuth) % 360) + 360) % 360);
  const el = snappedAngle($('elevation'), v.elevation);
  setViewInputs(az, el);
  showView(az, el);
  noteViewChange();
}

function noteViewChange() {
  if (!state.view) return;
  const [az, el] = viewInputs();
  const same = az === state.view.azimuth && el === state.view.elevation;
  $('view-label').textContent = viewLabel() + (same ? '' : ' · render again for the new view');
}

function viewLabel() {
  if (!state.view) return 'No view rendered.';
  const { azimuth, elevation } = state.view;
  const projection = state.camera ? `, ${state.camera.projection}` : '';
  return (
    `Picture at azimuth ${azimuth}°, elevation ${elevation}° ` +
    `(${state.picture.width}×${state.picture.height} px${projection})`
  );
}

// One line on the model's camera (GET /schema camera), e.g. "orthographic, 64 px".
function describeModelCamera(c) {
  const ortho = c.projection === 'orthographic';
  return `${ortho ? 'orthographic' : `perspective ${formatNumber(c.fov_deg)}°`}, ${c.image_size} px`;
}

async function renderView() {
  if (!state.mesh) throw new Error('load an object first (step 1)');
  const [azimuth, elevation] = viewInputs();
  cameraTicket += 1; // a view's camera still on its way is older than this picture
  const blob = await api.render({ mesh: state.mesh.id, azimuth, elevation, size: 512, pass: 'color' });
  const picture = await createImageBitmap(blob);
  if (state.pictureUrl) URL.revokeObjectURL(state.pictureUrl);
  state.picture = picture;
  state.pictureBlob = blob;
  state.pictureUrl = URL.createObjectURL(blob);
  state.view = { azimuth, elevation };
  state.camera = blob.camera;
  $('view-overlay').src = state.pictureUrl;
  mask.setPicture(picture);
  edited.setPicture(picture);
  $('view-label').textContent = viewLabel();
  $('view-label').classList.remove('muted');
  showPictureView();
  updateOverlay();
}

// ---------------------------------------------------------------- step 5: the job

function showJob(job) {
  state.job = job;
  const active = !ENDED.has(job.state);
  $('state').textContent = job.state;
  $('state').title = job.cancel_requested && active ? 'cancelling…' : '';
  let stage = job.stage || '–';
  if (job.state === 'queued') {
    stage = job.queue_position === 0 ? 'waiting (next)' : `waiting (${job.queue_position ?? '?'} ahead)`;
  }
  if (job.cancel_requested && active) stage += ' · cancelling';
  $('stage').textContent = stage;
  const steps = Number(job.steps) || 0;
  const step = Number(job.step) || 0;
  $('step-count').textContent = steps > 0 && active ? `step ${step}/${steps}` : '';
  const progress = $('progress');
  if (job.state === 'done') progress.value = 1;
  else if (steps > 0) progress.value = Math.min(1, step / steps);
  else if (active)
    progress.removeAttribute('value'); // indeterminate
  else progress.value = 0;
  $('eta').textContent = active ? formatSeconds(job.eta_s) : formatSeconds(job.seconds);
  $('eta').previousSibling.textContent = active ? 'ETA ' : 'Took ';
  const err = $('job-error');
  if (job.error) {
    err.textContent =
      `The job ${job.state === 'cancelled' ? 'was cancelled' : 'failed'}: ` +
      `${job.error.message}${job.error.code !== undefined ? ` (code ${job.error.code})` : ''}`;
    err.className = job.state === 'cancelled' ? 'message info' : 'message';
    err.hidden = false;
  } else if (job.state === 'cancelled') {
    err.textContent = 'The job was cancelled.';
    err.className = 'message info';
    err.hidden = false;
  } else {
    err.hidden = true;
  }
  markCurrentInHistory();
  updateControls();
}

function followJob(job) {
  if (state.watcher) state.watcher.close();
  state.watcher = null;
  $('job-log').textContent = '';
  if (state.resultFor !== job.id) $('results').hidden = true;
  showJob(job);
  if (ENDED.has(job.state)) {
    jobEnded(job);
    return;
  }
  state.watcher = watchJob(job.id, {
    onProgress: (j) => {
      if (state.job && state.job.id === j.id) showJob(j);
    },
    onLog: (entry) => {
      $('job-log').textContent = entry.message || '';
    },
    onDone: (j) => {
      state.watcher = null;
      if (state.job && state.job.id === j.id) jobEnded(j);
    },
    onError: (e) => reportError('following the job', e),
    onStopped: () => {
      state.watcher = null;
      showMessage(`the server stopped before job ${job.id} ended; start it again and reload the page`);
    },
  });
}

async function jobEnded(job) {
  showJob(job);
  refreshHistory();
  if (job.state === 'done') {
    try {
      await showResult(job);
    } catch (e) {
      reportError(`loading the result of job ${job.id}`, e);
    }
  }
}

async function runEdit() {
  if (!state.mesh) throw new Error('load an object first (step 1)');
  if (!state.picture || !state.view) throw new Error('render the edit view first (step 2)');
  if (mask.coverage() === 0) throw new Error('the mask is empty: paint the part to change (step 3)');
  const seed = Number($('seed').value);
  if (!Number.isInteger(seed) || seed < 0)
    throw new Error(`seed: expected a whole number >= 0, got "${$('seed').value}"`);
  $('state').textContent = 'uploading';
  $('job-error').hidden = true;
  try {
    const [maskBlob, editedBlob] = await Promise.all([mask.toBlob(), edited.toBlob()]);
    const maskAsset = await api.uploadAsset(maskBlob, 'mask.png');
    const editedAsset = await api.uploadAsset(editedBlob, 'edited_view.png');
    const body = {
      kind: 'edit',
      inputs: { mesh: state.mesh.id, edited_view: editedAsset.id, mask: maskAsset.id },
      params: {
        azimuth: state.view.azimuth,
        elevation: state.view.elevation,
        preset: $('preset').value,
        seed,
        texture: $('texture').checked,
        diagnostics: true,
      },
    };
    const job = await api.submit(body);
    followJob(job);
  } catch (e) {
    $('state').textContent = state.job ? state.job.state : 'idle';
    throw e;
  } finally {
    refreshHistory();
  }
}

async function cancelJob() {
  const job = state.job;
  if (!job || ENDED.has(job.state)) return;
  try {
    showJob(await api.cancel(job.id));
  } catch (e) {
    if (e instanceof ApiError && e.status === 409) showJob(await api.job(job.id));
    else throw e;
  }
}

// ---------------------------------------------------------------- results

// The report's warnings (sentences: a toy model given a mesh, a camera that is not the model's).
function showWarnings(report) {
  const list = $('job-warnings');
  const warnings = (Array.isArray(report && report.warnings) ? report.warnings : []).filter(
    (w) => typeof w === 'string' && w,
  );
  list.replaceChildren(
    ...warnings.map((w) => {
      const li = document.createElement('li');
      li.textContent = w;
      return li;
    }),
  );
  $('job-warnings-box').hidden = !warnings.length;
}

function fillReport(report) {
  showWarnings(report);
  const table = $('report-table');
  table.replaceChildren();
  const section = (title, obj, unit = '') => {
    if (!obj || typeof obj !== 'object') return;
    const rows = Object.entries(obj).filter(([, v]) => typeof v === 'number');
    if (!rows.length) return;
    const head = table.insertRow();
    const th = document.createElement('th');
    th.colSpan = 2;
    th.textContent = title;
    head.appendChild(th);
    for (const [k, v] of rows) {
      const tr = table.insertRow();
      tr.insertCell().textContent = k.replace(/_/g, ' ');
      const td = tr.insertCell();
      td.className = 'value';
      td.textContent = formatNumber(v, unit === 's' ? 'seconds' : k) + (unit ? ` ${unit}` : '');
    }
  };
  const edit = report.edit || {};
  section('Tokens', report.tokens || edit.tokens);
  section('Timings', report.seconds || report.timings, 's');
  if (edit.seconds && typeof edit.seconds === 'object') section('Edit timings', edit.seconds, 's');
  section('Output', report.output);
  const top = {};
  for (const [k, v] of Object.entries(report)) if (typeof v === 'number') top[k] = v;
  section('Figures', top);
  if (!table.rows.length) {
    table.insertRow().insertCell().textContent = 'The report has no figures.';
  }
}

function showDiagnostics(job) {
  const box = $('diagnostics');
  box.replaceChildren();
  const captions = {
    'side_by_side.png': 'Source, edited view and result side by side',
    'tokens.png': 'Tokens: seeds, editable, pruned and preserved',
  };
  for (const name of ['side_by_side.png', 'tokens.png']) {
    if (!(job.files || []).includes(name)) continue;
    const fig = document.createElement('figure');
    const a = document.createElement('a');
    a.href = api.jobFileUrl(job.id, name);
    a.target = '_blank';
    const img = document.createElement('img');
    img.src = a.href;
    img.alt = name;
    a.appendChild(img);
    const cap = document.createElement('figcaption');
    cap.textContent = `${captions[name]} (${name})`;
    fig.append(a, cap);
    box.appendChild(fig);
  }
}

async function showResult(job) {
  const files = job.files || [];
  const results = $('results');
  results.hidden = false;
  delete results.dataset.loaded;
  $('result-label').textContent = `job ${job.id}${job.seconds ? ` · ${formatSeconds(job.seconds)}` : ''}`;
  const link = $('download-result');
  if (files.includes('result.glb')) {
    link.href = api.jobFileUrl(job.id, 'result.glb');
    link.download = `result-${job.id}.glb`;
    link.classList.remove('disabled');
  } else {
    link.removeAttribute('href');
    link.classList.add('disabled');
  }
  $('command').textContent = job.command || '';
  $('copy-status').textContent = '';
  $('report-table').replaceChildren();
  showWarnings(null);
  showDiagnostics(job);

  const tasks = [];
  if (files.includes('report.json')) {
    tasks.push(api.jobFile(job.id, 'report.json').then(fillReport));
  }
  if (files.includes('result.glb') && state.resultFor !== job.id) {
    tasks.push(
      (async () => {
        const bytes = await api.jobFile(job.id, 'result.glb', 'arrayBuffer');
        const object = await parseMesh(bytes, 'glb');
        viewer.setObject('result', object);
        state.resultFor = job.id;
        state.distance = null;
        viewer.setObject('distance', null);
        if (state.sourceObject) {
          const d = distanceObject(object, state.sourceObject);
          state.distance = d;
          viewer.setObject('distance', d.object);
          showLegend(d);
        }
        setMode('result');
      })(),
    );
  }
  await Promise.all(tasks);
  results.dataset.loaded = job.id;
  updateControls();
}

async function copyCommand() {
  const text = (state.job && state.job.command) || $('command').textContent;
  if (!text) return;
  const status = $('copy-status');
  try {
    if (!navigator.clipboard) throw new Error('no clipboard');
    await navigator.clipboard.writeText(text);
    status.textContent = 'copied';
  } catch {
    // Without clipboard access: select the text so that Ctrl+C copies it.
    const range = document.createRange();
    range.selectNodeContents($('command'));
    const sel = window.getSelection();
    sel.removeAllRanges();
    sel.addRange(range);
    const ok = document.execCommand && document.execCommand('copy');
    status.textContent = ok ? 'copied' : 'selected: press Ctrl+C';
  }
}

// ---------------------------------------------------------------- history

function timeOf(iso) {
  if (!iso) return '';
  const d = new Date(iso);
  if (Number.isNaN(d.getTime())) return iso;
  return d.toLocaleString(undefined, { month: 'short', day: 'numeric', hour: '2-digit', minute: '2-digit' });
}

function markCurrentInHistory() {
  const id = state.job && state.job.id;
  for (const li of $('history').children) li.classList.toggle('current', li.dataset.id === id);
}

let historyRequest = 0;

async function refreshHistory() {
  const ticket = ++historyRequest;
  let jobs;
  try {
    jobs = (await api.jobs()).jobs || [];
  } catch (e) {
    if (ticket === historyRequest) reportError('loading the job list', e);
    return;
  }
  if (ticket !== historyRequest) return; // a newer list is on its way
  const list = $('history');
  list.replaceChildren();
  if (!jobs.length) {
    const li = document.createElement('li');
    li.className = 'empty';
    li.textContent = 'No jobs yet.';
    list.appendChild(li);
    return;
  }
  for (const job of jobs) {
    const li = document.createElement('li');
    li.dataset.id = job.id;
    li.title = job.command || '';
    const id = document.createElement('span');
    id.textContent = `#${Number(job.id)}`;
    const what = document.createElement('span');
    const st = document.createElement('span');
    st.className = `state-${job.state}`;
    st.textContent = job.state;
    what.append(`${job.kind} · `, st, ` · ${timeOf(job.created)}`);
    const secs = document.createElement('span');
    secs.className = 'muted';
    secs.textContent = job.seconds ? formatSeconds(job.seconds) : '';
    li.append(id, what, secs);
    li.addEventListener('click', () => action(null, `loading job ${job.id}`, () => loadJob(job.id)));
    list.appendChild(li);
  }
  markCurrentInHistory();
}

async function loadJob(id) {
  const job = await api.job(id);
  const req = job.request || {};
  const inputs = req.inputs || {};
  const params = req.params || {};
  if (job.kind === 'edit' && inputs.mesh) {
    if (!state.mesh || state.mesh.id !== inputs.mesh) {
      await loadMeshAsset(inputs.mesh, `job ${job.id}'s source`);
    } else {
      clearResult();
    }
    setViewInputs(params.azimuth ?? 0, params.elevation ?? 0);
    if (params.preset && [...$('preset').options].some((o) => o.value === params.preset))
      $('preset').value = params.preset;
    if (Number.isInteger(params.seed)) $('seed').value = params.seed;
    if (typeof params.texture === 'boolean') $('texture').checked = params.texture;
    await renderView();
    if (inputs.mask) mask.loadMask(await createImageBitmap(await api.assetBlob(inputs.mask)));
    if (inputs.edited_view)
      edited.loadImage(await createImageBitmap(await api.assetBlob(inputs.edited_view)));
  }
  followJob(job);
}

// ---------------------------------------------------------------- controls

function updateControls() {
  const hasPicture = Boolean(state.picture);
  const active = state.job && !ENDED.has(state.job.state);
  for (const id of [
    'download-view',
    'download-mask',
    'download-edited',
    'tool-fill',
    'tool-clear',
    'tool-invert',
    'edited-reset',
  ]) {
    $(id).disabled = !hasPicture;
  }
  for (const box of document.querySelectorAll('.canvas-box')) box.classList.toggle('disabled', !hasPicture);
  $('render-view').disabled = !state.mesh;
  $('run').disabled =
    !(state.mesh && hasPicture) || Boolean(active) || $('state').textContent === 'uploading';
  $('cancel').disabled = !active || Boolean(state.job.cancel_requested);
  const result = hasResult();
  $('mode-result').disabled = !result;
  $('mode-split').disabled = !result;
  $('toggle-compare').disabled = !result;
  $('distance-colors').disabled = !state.distance;
  $('copy-command').disabled = !(state.job && state.job.command);
}

async function loadSchema() {
  let schema;
  try {
    schema = await api.schema();
  } catch (e) {
    reportError('loading the parameter schema', e);
    schema = {};
  }
  const presets = schema.presets && schema.presets.length ? schema.presets : ['official', 'paper'];
  const params = (schema.kinds && schema.kinds.edit && schema.kinds.edit.params) || {};
  state.schemaParams = params;
  const select = $('preset');
  select.replaceChildren(...presets.map((p) => new Option(p, p)));
  const def = (name) => params[name] && params[name].default;
  if (def('preset') && presets.includes(def('preset'))) select.value = def('preset');
  if (Number.isInteger(def('seed'))) $('seed').value = def('seed');
  if (typeof def('texture') === 'boolean') $('texture').checked = def('texture');
  for (const [name, input] of [
    ['azimuth', $('azimuth')],
    ['elevation', $('elevation')],
    ['seed', $('seed')],
  ]) {
    const p = params[name];
    if (!p) continue;
    // The angles snap to 15 degrees: their range is the multiples of 15 that the server takes
    // (elevation +-75 of its +-89.9), which also keeps the input's steps on multiples of 15.
    const step = name === 'seed' ? 0 : 15;
    if (Number.isFinite(p.min)) input.min = step ? Math.ceil(p.min / step) * step : p.min;
    if (Number.isFinite(p.max)) input.max = step ? Math.floor(p.max / step) * step : p.max;
    if (p.help) input.title = step ? `${p.help}; the server takes ${p.min} to ${p.max}` : p.help;
  }
  for (const [name, el] of [
    ['preset', select],
    ['texture', $('texture')],
  ]) {
    if (params[name] && params[name].help) el.title = params[name].help;
  }
  showModelInfo(schema.camera, schema.domain);
}

// The model's camera in the view step and, for a toy model, its notice before the run.
function showModelInfo(camera, domain) {
  state.modelCamera = camera && camera.projection ? camera : null;
  state.domain = domain && domain.domain ? domain : null;
  const line = $('model-camera');
  if (state.modelCamera) {
    const c = state.modelCamera;
    line.textContent = `Model camera: ${describeModelCamera(c)}`;
    line.title =
      `The camera of the model's condition images, placed about the object as the edit frames it ` +
      `(the object fitted into ±1): ${c.projection}, distance ${formatNumber(c.distance)}` +
      (c.projection === 'orthographic'
        ? `, half height ${formatNumber(c.ortho_half)}`
        : `, field of view ${formatNumber(c.fov_deg)}°`) +
      `, ${c.image_size} px. Renders and edits use it.`;
    line.hidden = false;
  } else {
    line.hidden = true;
  }
  const toy = state.domain && state.domain.domain !== 'general' && state.domain.notice;
  for (const id of ['domain-notice', 'run-notice']) {
    $(id).textContent = toy ? `Note: ${state.domain.notice}` : '';
    $(id).hidden = !toy;
  }
}

async function loadDemos() {
  const select = $('demo-select');
  try {
    state.demos = (await api.demos()).demos || [];
  } catch (e) {
    state.demos = [];
    reportError('loading the demo objects', e);
  }
  select.replaceChildren(...state.demos.map((d, i) => new Option(d.title || d.name, String(i))));
  if (!state.demos.length) select.appendChild(new Option('no demo objects', ''));
  const snowman = state.demos.findIndex((d) => d.name === 'snowman');
  if (snowman >= 0) select.value = String(snowman);
  $('load-demo').disabled = !state.demos.length;
}

function bind() {
  $('message-close').addEventListener('click', hideMessage);

  $('load-demo').addEventListener('click', (e) => action(e.currentTarget, 'loading the demo', loadDemo));
  $('file-input').addEventListener('change', (e) => {
    const input = e.currentTarget;
    const file = input.files && input.files[0];
    if (!file) return;
    action(null, `opening ${file.name}`, () => openFile(file)).finally(() => {
      input.value = '';
    });
  });
  $('use-demo-inputs').addEventListener('click', (e) =>
    action(e.currentTarget, 'loading the demo inputs', useDemoInputs),
  );

  for (const id of ['azimuth', 'elevation']) {
    $(id).addEventListener('change', () => {
      const [az, el] = viewInputs();
      showView(az, el);
      noteViewChange();
    });
  }
  $('use-view').addEventListener('click', useCurrentView);
  $('render-view').addEventListener('click', (e) =>
    action(e.currentTarget, 'rendering the view', renderView),
  );
  $('overlay-toggle').addEventListener('change', () => {
    if ($('overlay-toggle').checked && state.view) {
      if (viewer.mode === 'split') setMode('source');
      showPictureView();
    }
    updateOverlay();
  });
  $('overlay-opacity').addEventListener('input', updateOverlay);

  $('tool-brush').addEventListener('click', () => setTool('brush'));
  $('tool-eraser').addEventListener('click', () => setTool('eraser'));
  $('tool-fill').addEventListener('click', () => mask.fill());
  $('tool-clear').addEventListener('click', () => mask.clear());
  $('tool-invert').addEventListener('click', () => mask.invert());
  $('brush-size').addEventListener('input', () => {
    const v = Number($('brush-size').value);
    mask.setSize(v);
    $('brush-size-value').textContent = `${v} px`;
  });
  $('download-view').addEventListener('click', () => {
    if (!state.pictureBlob) return;
    const { azimuth, elevation } = state.view;
    downloadBlob(state.pictureBlob, `view_az${azimuth}_el${elevation}.png`);
  });
  $('download-mask').addEventListener('click', (e) =>
    action(e.currentTarget, 'saving the mask', async () => downloadBlob(await mask.toBlob(), 'mask.png')),
  );

  $('color-picker').addEventListener('input', () => edited.setColor($('color-picker').value));
  $('color-white').addEventListener('click', () => {
    $('color-picker').value = '#ffffff';
    edited.setColor('#ffffff');
  });
  $('edited-size').addEventListener('input', () => edited.setSize(Number($('edited-size').value)));
  $('edited-upload').addEventListener('change', (e) => {
    const input = e.currentTarget;
    const file = input.files && input.files[0];
    if (!file) return;
    action(null, `reading ${file.name}`, async () => edited.loadImage(await createImageBitmap(file))).finally(
      () => {
        input.value = '';
      },
    );
  });
  $('edited-reset').addEventListener('click', () => edited.reset());
  $('show-mask').addEventListener('change', () =>
    edited.setGuide($('show-mask').checked ? () => mask.tintCanvas() : null),
  );
  $('download-edited').addEventListener('click', (e) =>
    action(e.currentTarget, 'saving the edited view', async () =>
      downloadBlob(await edited.toBlob(), 'edited_view.png'),
    ),
  );

  $('run').addEventListener('click', (e) => action(e.currentTarget, 'starting the edit', runEdit));
  $('cancel').addEventListener('click', (e) => action(e.currentTarget, 'cancelling the job', cancelJob));
  $('copy-command').addEventListener('click', (e) =>
    action(e.currentTarget, 'copying the command', copyCommand),
  );
  $('refresh-history').addEventListener('click', () => refreshHistory());

  $('mode-source').addEventListener('click', () => setMode('source'));
  $('mode-result').addEventListener('click', () => setMode('result'));
  $('mode-split').addEventListener('click', () => setMode('split'));
  $('toggle-compare').addEventListener('click', toggleCompare);
  $('distance-colors').addEventListener('change', () => {
    viewer.setShowDistance($('distance-colors').checked);
    if ($('distance-colors').checked && viewer.mode === 'source') setMode('result');
    updateLegend();
  });
  $('reset-camera').addEventListener('click', () => {
    if (state.view) showPictureView();
    else showView(...viewInputs());
  });

  document.addEventListener('keydown', (e) => {
    const t = e.target;
    if (e.ctrlKey || e.metaKey || e.altKey) return;
    if (t && (t.tagName === 'INPUT' || t.tagName === 'SELECT' || t.tagName === 'TEXTAREA')) return;
    if (e.key === 'b') setTool('brush');
    else if (e.key === 'e') setTool('eraser');
    else if (e.key === 't' && hasResult()) toggleCompare();
  });
}

function toggleCompare() {
  if (!hasResult()) return;
  setMode(viewer.mode === 'result' ? 'source' : 'result');
}

async function init() {
  bind();
  updateControls();
  try {
    const h = await api.health();
    const version = String(h.version || '').split(' (')[0];
    const toy = h.domain && h.domain !== 'general' ? 'toy model' : '';
    $('server-info').textContent = [version, h.device, toy].filter(Boolean).join(' · ');
    $('server-info').title = `${h.version || ''}\nmodel ${h.model || '?'}`;
  } catch (e) {
    $('server-info').textContent = 'server unreachable';
    reportError('connecting to the server', e);
  }
  await Promise.all([loadSchema(), loadDemos(), refreshHistory()]);
  updateControls();
  document.body.dataset.ready = '1';
}

init();
