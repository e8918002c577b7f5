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
  editParams: [], // { spec, input } of each GET /schema edit_parameters entry (the advanced panel)
  limits: {}, // GET /schema limits
  modelCamera: null, // GET /schema camera: the model's own camera (model frame)
  domain: null, // GET /schema domain: { domain, notice }
  activePainter: 'mask', // the painting that undo, redo and [ / ] act on: 'mask' or 'edited'
  hoverPainter: null, // the painting under the pointer, which they act on first
  historyPage: 50, // jobs per page of GET /jobs
  historyNext: null, // the `next` of the last page shown (null: the last page)
  keptViews: [], // views kept for a several-view edit: { azimuth, elevation, maskBlob, editedBlob, url }
};

const MAX_VIEWS = 9; // the request's own view and at most 8 more (inputs.more_views)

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

// Asks a question in a modal dialog; resolves true for the `ok` button, false for the other one
// (or Escape).
function confirmDialog(text, { ok = 'OK', cancel = 'Cancel' } = {}) {
  const dialog = $('confirm');
  $('confirm-text').textContent = text;
  $('confirm-ok').textContent = ok;
  $('confirm-cancel').textContent = cancel;
  return new Promise((resolve) => {
    dialog.returnValue = '';
    dialog.addEventListener('close', () => resolve(dialog.returnValue === 'ok'), { once: true });
    dialog.showModal();
    $('confirm-cancel').focus();
  });
}

// Whether the mask or the edited view holds painting that a new picture would drop.
function hasPainting() {
  return Boolean(state.picture) && (!mask.isEmpty() || edited.edited);
}

// Before `what` (a sentence's subject: "Opening x.glb") drops the painted mask and edited view:
// true when nothing is painted or the artist agrees.
async function confirmDropPainting(what, ok) {
  if (!hasPainting()) return true;
  return confirmDialog(
    `${what} starts a new mask and edited view: the ones painted now are dropped, and cannot be ` +
      'brought back with Undo.',
    { ok, cancel: 'Keep painting' },
  );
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
    .catch((e) => {
      // The turned camera stays; a render shows the exact one.
      if (ticket === cameraTicket) reportError('placing the camera of the view', e);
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
  onHistory: () => updateUndoButtons(),
});
const edited = new ColorPainter($('edited-canvas'), $('edited-overlay'), {
  onHistory: () => updateUndoButtons(),
});
edited.setGuide($('show-mask').checked ? () => mask.tintCanvas() : null);
window.vecsetEditor.mask = mask;
window.vecsetEditor.edited = edited;

const painters = {
  mask: { painter: mask, box: () => $('mask-canvas').parentElement, size: 'brush-size' },
  edited: { painter: edited, box: () => $('edited-canvas').parentElement, size: 'edited-size' },
};

// The painting that undo, redo and [ / ] act on: the one under the pointer, else the last one
// painted on or used.
function targetPainter() {
  return painters[state.hoverPainter || state.activePainter];
}

function setActivePainter(name) {
  if (!painters[name]) return;
  state.activePainter = name;
  for (const [n, p] of Object.entries(painters)) p.box().classList.toggle('current', n === name);
}

function updateUndoButtons() {
  const hasPicture = Boolean(state.picture);
  for (const [name, { painter }] of Object.entries(painters)) {
    $(`${name}-undo`).disabled = !hasPicture || !painter.history.canUndo;
    $(`${name}-redo`).disabled = !hasPicture || !painter.history.canRedo;
  }
}

function undoPainting(name = null) {
  const p = name ? painters[name] : targetPainter();
  if (!state.picture || !p.painter.undo()) return false;
  updateUndoButtons();
  return true;
}

function redoPainting(name = null) {
  const p = name ? painters[name] : targetPainter();
  if (!state.picture || !p.painter.redo()) return false;
  updateUndoButtons();
  return true;
}

function setBrushSize(name, size) {
  const input = $(painters[name].size);
  const [lo, hi] = inputRange(input);
  input.value = String(Math.round(Math.max(lo, Math.min(hi, size))));
  input.dispatchEvent(new Event('input', { bubbles: true }));
}

// [ and ]: the brush a step smaller or larger (a step grows with the size).
function stepBrushSize(direction) {
  const name = state.hoverPainter || state.activePainter;
  const size = Number($(painters[name].size).value);
  const step = Math.max(2, Math.round(size * 0.15));
  setBrushSize(name, size + direction * step);
}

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
  if (!state.mesh || state.mesh.id !== mesh.id) dropKeptViews(); // kept views belong to their mesh
  const object = await parseMesh(bytes, mesh.format);
  state.mesh = mesh;
  state.sourceObject = object;
  viewer.setObject('source', object);
  clearResult();
  clearPicture();
  $('viewport-empty').hidden = true;
  $('mesh-info').textContent = describeMesh(mesh);
  $('mesh-info').classList.remove('muted');
  showDomainNotice();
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
  if (!(await confirmDropPainting(`Loading the ${demo.name} demo`, 'Load it'))) return;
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
  if (!(await renderView())) return;
  if (demo.mask) mask.loadMask(await createImageBitmap(await api.assetBlob(demo.mask)));
  if (demo.edited_view) edited.loadImage(await createImageBitmap(await api.assetBlob(demo.edited_view)));
}

const MESH_EXTENSIONS = ['glb', 'obj', 'ply'];
const IMAGE_EXTENSIONS = ['png', 'jpg', 'jpeg'];

// 'mesh', 'image' or null, from the file's name (and its type when the name has no extension).
function fileKind(file) {
  const ext = (file.name.match(/\.([^.]+)$/) || [])[1];
  if (ext) {
    const e = ext.toLowerCase();
    if (MESH_EXTENSIONS.includes(e)) return 'mesh';
    if (IMAGE_EXTENSIONS.includes(e)) return 'image';
    return null;
  }
  if (file.type === 'model/gltf-binary') return 'mesh';
  if (file.type === 'image/png' || file.type === 'image/jpeg') return 'image';
  return null;
}

// The server's upload limit (GET /schema limits), checked before sending the file.
function checkUploadSize(file) {
  const max = Number(state.limits.max_upload_bytes);
  if (Number.isFinite(max) && max > 0 && file.size > max)
    throw new Error(
      `${file.name} is ${formatBytes(file.size)}: the server takes at most ${formatBytes(max)}`,
    );
}

async function openFile(file) {
  if (fileKind(file) !== 'mesh') throw new Error(`${file.name} is not a mesh: open a GLB, OBJ or PLY file`);
  checkUploadSize(file);
  // Uploaded (and so checked by the server) before asking to drop the painting for it.
  const info = await api.uploadAsset(file, file.name);
  if (info.kind !== 'mesh') throw new Error(`${file.name} is an ${info.kind}, not a mesh`);
  if (!(await confirmDropPainting(`Opening ${file.name}`, 'Open it'))) return;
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
  const note = hasPainting() ? ' (a new mask and edited view)' : '';
  $('view-label').textContent = viewLabel() + (same ? '' : ` · render again for the new view${note}`);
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

// Renders the view of the inputs. The same view again (the same object, angles, camera and size)
// keeps the mask and the edited view with their undo steps; another one starts them anew, once
// the artist agrees when something is painted (`confirmed`: already asked). Resolves false when
// the artist keeps the painting instead.
async function renderView({ confirmed = false } = {}) {
  if (!state.mesh) throw new Error('load an object first (step 1)');
  const [azimuth, elevation] = viewInputs();
  const sameView = Boolean(
    state.view && state.view.azimuth === azimuth && state.view.elevation === elevation,
  );
  if (
    !sameView &&
    !confirmed &&
    !(await confirmDropPainting(
      `Rendering the view at azimuth ${azimuth}°, elevation ${elevation}°`,
      'Render the new view',
    ))
  )
    return false;
  const painted = hasPainting();
  cameraTicket += 1; // a view's camera still on its way is older than this picture
  const blob = await api.render({ mesh: state.mesh.id, azimuth, elevation, size: 512, pass: 'color' });
  const picture = await createImageBitmap(blob);
  const keep =
    sameView &&
    Boolean(state.picture) &&
    picture.width === state.picture.width &&
    picture.height === state.picture.height &&
    (!state.camera || !blob.camera || sameCamera(state.camera, blob.camera));
  if (painted && sameView && !keep)
    showMessage(
      'The server placed another camera for this view: the mask and the edited view start again.',
      'info',
    );
  if (state.pictureUrl) URL.revokeObjectURL(state.pictureUrl);
  state.picture = picture;
  state.pictureBlob = blob;
  state.pictureUrl = URL.createObjectURL(blob);
  state.view = { azimuth, elevation };
  state.camera = blob.camera;
  $('view-overlay').src = state.pictureUrl;
  mask.setPicture(picture, { keep });
  edited.setPicture(picture, { keep });
  $('view-label').textContent = viewLabel();
  $('view-label').classList.remove('muted');
  showPictureView();
  updateOverlay();
  return true;
}

// ---------------------------------------------------------------- step 5: the parameters

function formatParam(v) {
  return String(Number(v.toPrecision(6)));
}

// "0 to 1", "≥ 0" (a bound of 1e8 or more is none) of a schema parameter.
function rangeText(spec) {
  const lo = Number.isFinite(spec.min) && spec.min > -1e8 ? formatParam(spec.min) : null;
  const hi = Number.isFinite(spec.max) && spec.max < 1e8 ? formatParam(spec.max) : null;
  if (lo !== null && hi !== null) return `${lo} to ${hi}`;
  if (lo !== null) return `≥ ${lo}`;
  if (hi !== null) return `≤ ${hi}`;
  return '';
}

// The number in `input`, checked against the schema's `spec` (type, min, max) as the server
// checks it; otherwise the input is marked and the error names `name`.
function checkedNumber(input, name, spec) {
  const fail = (why) => {
    input.classList.add('invalid');
    throw new Error(`${name}: ${why}`);
  };
  const text = input.value.trim();
  if (input.validity.badInput || text === '' || !Number.isFinite(Number(text)))
    fail(`expected a number, got "${text}"`);
  const v = Number(text);
  if (spec.type === 'integer' && !Number.isInteger(v)) fail(`expected a whole number, got ${text}`);
  if ((Number.isFinite(spec.min) && v < spec.min) || (Number.isFinite(spec.max) && v > spec.max))
    fail(`${text} is out of range (${rangeText(spec)})`);
  return v;
}

// The preset's value of an edit parameter (GET /schema edit_parameters[].defaults), or null.
function presetDefault(spec) {
  const d = spec.defaults && spec.defaults[$('preset').value];
  return typeof d === 'number' && Number.isFinite(d) ? d : null;
}

// The advanced panel: one field per edit parameter of the schema, empty for the preset's value
// (its placeholder), a checkbox for a switch.
function buildAdvanced(list) {
  const box = $('advanced-params');
  box.replaceChildren();
  state.editParams = [];
  for (const spec of Array.isArray(list) ? list : []) {
    if (!spec || typeof spec.name !== 'string' || !/^[A-Za-z0-9_-]+$/.test(spec.name)) continue;
    const input = document.createElement('input');
    input.id = `edit-${spec.name}`;
    input.dataset.param = spec.name;
    if (spec.type === 'switch') {
      input.type = 'checkbox';
    } else {
      input.type = 'number';
      input.step = spec.type === 'integer' ? '1' : 'any';
      if (Number.isFinite(spec.min) && spec.min > -1e8) input.min = String(spec.min);
      if (Number.isFinite(spec.max) && spec.max < 1e8) input.max = String(spec.max);
    }
    const label = document.createElement('label');
    label.htmlFor = input.id;
    label.textContent = spec.name;
    const range = spec.type === 'switch' ? '' : rangeText(spec);
    const help = document.createElement('span');
    help.className = 'muted small';
    help.textContent = [spec.help, range && `(${range})`].filter(Boolean).join(' ');
    label.title = help.textContent;
    input.title = help.textContent;
    const touched = () => {
      input.dataset.touched = '1';
      updateAdvancedCount();
    };
    input.addEventListener('input', touched);
    input.addEventListener('change', touched);
    box.append(label, input, help);
    state.editParams.push({ spec, input });
  }
  $('advanced').hidden = !state.editParams.length;
  showPresetDefaults();
}

// The preset's values as the fields' placeholders, and switches not set by hand.
function showPresetDefaults() {
  for (const { spec, input } of state.editParams) {
    const d = presetDefault(spec);
    if (spec.type === 'switch') {
      if (!input.dataset.touched) input.checked = Boolean(d);
    } else {
      input.placeholder = d === null ? '' : formatParam(d);
    }
  }
  updateAdvancedCount();
}

// params.edit of the job: the fields set (switches turned on that the preset leaves off).
function advancedParams() {
  const out = {};
  for (const { spec, input } of state.editParams) {
    if (spec.type === 'switch') {
      if (input.checked && !presetDefault(spec)) out[spec.name] = true;
      continue;
    }
    if (input.value.trim() === '' && !input.validity.badInput) continue;
    try {
      out[spec.name] = checkedNumber(input, spec.name, spec);
    } catch (e) {
      $('advanced').open = true;
      throw e;
    }
  }
  return out;
}

function updateAdvancedCount() {
  let n = 0;
  for (const { spec, input } of state.editParams) {
    if (spec.type === 'switch') n += input.checked !== Boolean(presetDefault(spec)) ? 1 : 0;
    else n += input.value.trim() !== '' || input.validity.badInput ? 1 : 0;
  }
  $('advanced-count').textContent = n ? `· ${n} set` : '';
}

// The fields as a job's params.edit left them (or empty: the preset's values).
function fillAdvanced(edit = {}) {
  for (const { spec, input } of state.editParams) {
    const v = edit[spec.name];
    input.classList.remove('invalid');
    if (spec.type === 'switch') {
      input.checked = v === undefined ? Boolean(presetDefault(spec)) : Boolean(v);
      if (v === undefined) delete input.dataset.touched;
      else input.dataset.touched = '1';
    } else {
      input.value = typeof v === 'number' ? String(v) : '';
      delete input.dataset.touched;
    }
  }
  showPresetDefaults();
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

// The painted view as a view of a several-view edit.
async function currentView() {
  const [maskBlob, editedBlob] = await Promise.all([mask.toBlob(), edited.toBlob()]);
  return { azimuth: state.view.azimuth, elevation: state.view.elevation, maskBlob, editedBlob };
}

// Keeps the painted view for the next run and clears the painting for another view.
async function keepView() {
  if (!state.picture || !state.view) throw new Error('render the edit view first (step 2)');
  if (mask.coverage() === 0) throw new Error('the mask is empty: paint the part to change (step 3)');
  if (state.keptViews.length + 1 >= MAX_VIEWS)
    throw new Error(`an edit takes at most ${MAX_VIEWS} views`);
  const view = await currentView();
  view.url = URL.createObjectURL(view.editedBlob);
  state.keptViews.push(view);
  mask.clear();
  edited.reset();
  showKeptViews();
}

function dropKeptViews() {
  for (const v of state.keptViews) URL.revokeObjectURL(v.url);
  state.keptViews = [];
  showKeptViews();
}

// The kept views as thumbnails (their edited views), in the order they run, each with a button
// that drops it.
function showKeptViews() {
  $('kept-views').replaceChildren(
    ...state.keptViews.map((v, i) => {
      const figure = document.createElement('figure');
      const img = document.createElement('img');
      img.src = v.url;
      img.alt = `view ${i + 1}: the edited view`;
      const caption = document.createElement('figcaption');
      caption.textContent = `${i + 1}: azimuth ${v.azimuth}°, elevation ${v.elevation}°`;
      const drop = document.createElement('button');
      drop.type = 'button';
      drop.className = 'icon';
      drop.textContent = '×';
      drop.title = `Drop view ${i + 1}`;
      drop.setAttribute('aria-label', `Drop view ${i + 1}`);
      drop.addEventListener('click', () => {
        URL.revokeObjectURL(v.url);
        state.keptViews.splice(i, 1);
        showKeptViews();
      });
      figure.append(img, caption, drop);
      return figure;
    }),
  );
  const n = state.keptViews.length;
  $('kept-count').textContent = n
    ? `${n} view${n > 1 ? 's' : ''} kept: they run first, in order, then the view painted now (if any)`
    : '';
}

async function runEdit() {
  if (!state.mesh) throw new Error('load an object first (step 1)');
  if (!state.picture || !state.view) throw new Error('render the edit view first (step 2)');
  if (mask.coverage() === 0 && state.keptViews.length === 0)
    throw new Error('the mask is empty: paint the part to change (step 3)');
  const seed = checkedNumber($('seed'), 'seed', state.schemaParams.seed || { type: 'integer', min: 0 });
  const edit = advancedParams();
  $('state').textContent = 'uploading';
  $('job-error').hidden = true;
  try {
    const views = [...state.keptViews];
    if (mask.coverage() > 0) views.push(await currentView());
    const uploaded = [];
    for (const [i, v] of views.entries()) {
      const suffix = i === 0 ? '' : `_${i + 1}`;
      const maskAsset = await api.uploadAsset(v.maskBlob, `mask${suffix}.png`);
      const editedAsset = await api.uploadAsset(v.editedBlob, `edited_view${suffix}.png`);
      uploaded.push({ azimuth: v.azimuth, elevation: v.elevation, mask: maskAsset.id, edited_view: editedAsset.id });
    }
    const [first, ...more] = uploaded;
    const inputs = { mesh: state.mesh.id, edited_view: first.edited_view, mask: first.mask };
    if (more.length) inputs.more_views = more;
    const body = {
      kind: 'edit',
      inputs,
      params: {
        azimuth: first.azimuth,
        elevation: first.elevation,
        preset: $('preset').value,
        schedule: $('schedule').value,
        seed,
        texture: $('texture').checked,
        diagnostics: true,
        edit,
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
    img.alt = name;
    a.appendChild(img);
    const cap = document.createElement('figcaption');
    cap.textContent = `${captions[name]} (${name})`;
    img.addEventListener('error', () => {
      cap.textContent = `${captions[name]} (${name}): the server did not send it`;
      cap.classList.add('error');
      reportError(`loading ${name} of job ${job.id}`, new Error('the picture did not load'));
    });
    img.src = a.href;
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

function historyShown() {
  return $('history').querySelectorAll('li[data-id]').length;
}

// The first pages of the job list again, as many jobs as are shown (at least a page).
async function refreshHistory() {
  const ticket = ++historyRequest;
  const want = Math.max(state.historyPage, historyShown());
  const jobs = [];
  let next = null;
  try {
    do {
      const page = await api.jobs({ limit: Math.min(500, want - jobs.length), after: next || undefined });
      jobs.push(...(page.jobs || []));
      next = page.next || null;
    } while (next && jobs.length < want);
  } catch (e) {
    if (ticket === historyRequest) reportError('loading the job list', e);
    return;
  }
  if (ticket !== historyRequest) return; // a newer list is on its way
  $('history').replaceChildren();
  showHistory(jobs, next);
}

// The next page of the job list, after the jobs shown.
async function moreHistory() {
  if (!state.historyNext) return;
  const ticket = ++historyRequest;
  const page = await api.jobs({ limit: state.historyPage, after: state.historyNext });
  if (ticket !== historyRequest) return; // a refresh is on its way
  showHistory(page.jobs || [], page.next || null);
}

// Adds the jobs to the list; `next`: the cursor of the page after them (null: none).
function showHistory(jobs, next) {
  const list = $('history');
  state.historyNext = next;
  $('history-more').hidden = !next;
  if (!jobs.length && !historyShown()) {
    const li = document.createElement('li');
    li.className = 'empty';
    li.textContent = 'No jobs yet.';
    list.replaceChildren(li);
    $('history-count').textContent = '';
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
  const shown = historyShown();
  $('history-count').textContent = next ? `the newest ${shown}` : `${shown} job${shown === 1 ? '' : 's'}`;
  markCurrentInHistory();
}

async function loadJob(id) {
  const job = await api.job(id);
  const req = job.request || {};
  const inputs = req.inputs || {};
  const params = req.params || {};
  if (job.kind === 'edit' && inputs.mesh) {
    const newMesh = !state.mesh || state.mesh.id !== inputs.mesh;
    const az = snappedAngle($('azimuth'), Number(params.azimuth ?? 0));
    const el = snappedAngle($('elevation'), Number(params.elevation ?? 0));
    const newView = newMesh || !state.view || state.view.azimuth !== az || state.view.elevation !== el;
    if (newView && !(await confirmDropPainting(`Loading job ${job.id}`, 'Load it'))) return;
    if (newMesh) {
      await loadMeshAsset(inputs.mesh, `job ${job.id}'s source`);
    } else {
      clearResult();
    }
    setViewInputs(az, el);
    if (params.preset && [...$('preset').options].some((o) => o.value === params.preset))
      $('preset').value = params.preset;
    if (params.schedule && [...$('schedule').options].some((o) => o.value === params.schedule))
      $('schedule').value = params.schedule;
    if (Number.isInteger(params.seed)) $('seed').value = params.seed;
    if (typeof params.texture === 'boolean') $('texture').checked = params.texture;
    fillAdvanced(params.edit && typeof params.edit === 'object' ? params.edit : {});
    await renderView({ confirmed: true });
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
  $('keep-view').disabled = !hasPicture || Boolean(active);
  $('run').disabled =
    !(state.mesh && hasPicture) || Boolean(active) || $('state').textContent === 'uploading';
  $('cancel').disabled = !active || Boolean(state.job.cancel_requested);
  const result = hasResult();
  $('mode-result').disabled = !result;
  $('mode-split').disabled = !result;
  $('toggle-compare').disabled = !result;
  $('distance-colors').disabled = !state.distance;
  $('copy-command').disabled = !(state.job && state.job.command);
  updateUndoButtons();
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
  state.limits = schema.limits || {};
  const select = $('preset');
  select.replaceChildren(...presets.map((p) => new Option(p, p)));
  const def = (name) => params[name] && params[name].default;
  if (def('preset') && presets.includes(def('preset'))) select.value = def('preset');
  const schedules = schema.schedules && schema.schedules.length ? schema.schedules : ['preset'];
  $('schedule').replaceChildren(...schedules.map((p) => new Option(p, p)));
  if (def('schedule') && schedules.includes(def('schedule'))) $('schedule').value = def('schedule');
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
    if (p.help)
      input.title = step ? `${p.help}; the server takes ${p.min} to ${p.max}` : `${p.help} (${rangeText(p)})`;
  }
  for (const [name, el] of [
    ['preset', select],
    ['schedule', $('schedule')],
    ['texture', $('texture')],
  ]) {
    if (params[name] && params[name].help) el.title = params[name].help;
  }
  buildAdvanced(schema.edit_parameters);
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
  showDomainNotice();
}

// A toy model's notice, unless the object loaded is a toy-world object (the asset's toy_world:
// the demos and the edits of them). Before any object is loaded it is advice for the one to open.
function showDomainNotice() {
  const toy = state.domain && state.domain.domain !== 'general' && state.domain.notice;
  const toyObject = Boolean(state.mesh && state.mesh.info && state.mesh.info.toy_world);
  const show = Boolean(toy) && !toyObject;
  for (const id of ['domain-notice', 'run-notice']) {
    $(id).textContent = show ? `Note: ${state.domain.notice}` : '';
    $(id).hidden = !show;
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
  $('mask-undo').addEventListener('click', () => undoPainting('mask'));
  $('mask-redo').addEventListener('click', () => redoPainting('mask'));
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
  $('edited-size').addEventListener('input', () => {
    const v = Number($('edited-size').value);
    edited.setSize(v);
    $('edited-size-value').textContent = `${v} px`;
  });
  $('edited-upload').addEventListener('change', (e) => {
    const input = e.currentTarget;
    const file = input.files && input.files[0];
    if (!file) return;
    action(null, `reading ${file.name}`, async () => edited.loadImage(await readPicture(file))).finally(
      () => {
        input.value = '';
      },
    );
  });
  $('edited-reset').addEventListener('click', () => edited.reset());
  $('edited-undo').addEventListener('click', () => undoPainting('edited'));
  $('edited-redo').addEventListener('click', () => redoPainting('edited'));
  for (const name of Object.keys(painters)) {
    // The painting whose tools were used last is the one that the keys act on.
    const section = $(name === 'mask' ? 'step-mask' : 'step-edited');
    section.addEventListener('pointerdown', () => setActivePainter(name));
    section.addEventListener('focusin', () => setActivePainter(name));
    const canvas = $(name === 'mask' ? 'mask-canvas' : 'edited-canvas');
    canvas.addEventListener('pointerenter', () => {
      state.hoverPainter = name;
    });
    canvas.addEventListener('pointerleave', () => {
      if (state.hoverPainter === name) state.hoverPainter = null;
    });
  }
  setActivePainter(state.activePainter);
  $('show-mask').addEventListener('change', () =>
    edited.setGuide($('show-mask').checked ? () => mask.tintCanvas() : null),
  );
  $('download-edited').addEventListener('click', (e) =>
    action(e.currentTarget, 'saving the edited view', async () =>
      downloadBlob(await edited.toBlob(), 'edited_view.png'),
    ),
  );

  $('run').addEventListener('click', (e) => action(e.currentTarget, 'starting the edit', runEdit));
  $('keep-view').addEventListener('click', (e) => action(e.currentTarget, 'keeping the view', keepView));
  $('cancel').addEventListener('click', (e) => action(e.currentTarget, 'cancelling the job', cancelJob));
  $('copy-command').addEventListener('click', (e) =>
    action(e.currentTarget, 'copying the command', copyCommand),
  );
  $('refresh-history').addEventListener('click', () => refreshHistory());
  $('history-more').addEventListener('click', (e) =>
    action(e.currentTarget, 'loading older jobs', moreHistory),
  );
  $('preset').addEventListener('change', showPresetDefaults);
  $('advanced-reset').addEventListener('click', () => fillAdvanced({}));
  // A field marked for a refused value is unmarked once it is changed.
  document.addEventListener('input', (e) => {
    if (e.target && e.target.classList) e.target.classList.remove('invalid');
  });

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
    if ($('confirm').open || isTextField(e.target)) return;
    const key = e.key.length === 1 ? e.key.toLowerCase() : e.key;
    if ((e.ctrlKey || e.metaKey) && !e.altKey && (key === 'z' || key === 'y')) {
      // Ctrl+Z undoes, Ctrl+Shift+Z and Ctrl+Y redo, on the painting the keys act on.
      e.preventDefault();
      if (key === 'y' || e.shiftKey) redoPainting();
      else undoPainting();
      return;
    }
    if (e.ctrlKey || e.metaKey || e.altKey) return;
    if (e.key === '[' || e.key === ']') {
      e.preventDefault();
      stepBrushSize(e.key === ']' ? 1 : -1);
    } else if (key === 'b') setTool('brush');
    else if (key === 'e') setTool('eraser');
    else if (key === 't' && hasResult()) toggleCompare();
  });

  bindDrop();
}

// Whether keys typed in the element are its own (text, numbers), not the editor's shortcuts.
function isTextField(t) {
  if (!t || !t.tagName) return false;
  if (t.isContentEditable || t.tagName === 'TEXTAREA' || t.tagName === 'SELECT') return true;
  const own = ['range', 'checkbox', 'radio', 'button', 'submit', 'reset', 'color', 'file'];
  return t.tagName === 'INPUT' && !own.includes(t.type);
}

// ---------------------------------------------------------------- drag and drop

async function readPicture(file) {
  try {
    return await createImageBitmap(file);
  } catch {
    throw new Error(`${file.name} cannot be read as a picture (PNG or JPEG)`);
  }
}

// Where a dropped file goes: 'mask' or 'edited' over their canvases, else by its kind.
function dropTarget(element) {
  if (!element || !element.closest) return null;
  if (element.closest('#step-mask .canvas-box')) return 'mask';
  if (element.closest('#step-edited .canvas-box')) return 'edited';
  return null;
}

// A mesh opens as the object; a picture becomes the edited view, or the mask when dropped on it.
async function dropFile(file, target) {
  const kind = fileKind(file);
  if (!kind) throw new Error(`${file.name} is neither a mesh (GLB, OBJ, PLY) nor a picture (PNG, JPEG)`);
  if (kind === 'mesh') {
    await openFile(file);
    return;
  }
  if (!state.picture) throw new Error(`render the edit view first (step 2): ${file.name} is painted on it`);
  const picture = await readPicture(file);
  if (target === 'mask') {
    mask.loadMask(picture);
    setActivePainter('mask');
  } else {
    edited.loadImage(picture);
    setActivePainter('edited');
  }
}

function bindDrop() {
  const zone = $('drop-zone');
  let depth = 0;
  let highlighted = null;
  const highlight = (box) => {
    if (highlighted === box) return;
    if (highlighted) highlighted.classList.remove('drop-here');
    highlighted = box;
    if (box) box.classList.add('drop-here');
  };
  const hasFiles = (e) => e.dataTransfer && [...e.dataTransfer.types].includes('Files');
  const done = () => {
    depth = 0;
    zone.hidden = true;
    highlight(null);
  };
  document.addEventListener('dragenter', (e) => {
    if (!hasFiles(e)) return;
    e.preventDefault();
    depth += 1;
    zone.hidden = false;
  });
  document.addEventListener('dragover', (e) => {
    if (!hasFiles(e)) return;
    e.preventDefault();
    e.dataTransfer.dropEffect = 'copy';
    zone.hidden = false;
    const target = dropTarget(e.target);
    highlight(target ? painters[target].box() : null);
  });
  document.addEventListener('dragleave', (e) => {
    if (!hasFiles(e)) return;
    depth = Math.max(0, depth - 1);
    if (depth === 0) done();
  });
  document.addEventListener('drop', (e) => {
    if (!hasFiles(e)) return;
    e.preventDefault();
    const target = dropTarget(e.target);
    done();
    const files = [...e.dataTransfer.files];
    if (!files.length) return;
    if (files.length > 1) {
      showMessage(`drop one file at a time (${files.length} were dropped)`);
      return;
    }
    action(null, `opening ${files[0].name}`, () => dropFile(files[0], target));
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
