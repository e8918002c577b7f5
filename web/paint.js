// Painting on the 2-D view: the edit mask (white = edit) and the edited view (a colour brush).
// Both work in the picture's own pixels whatever size the canvas is shown at.

function makeCanvas(width, height) {
  const c = document.createElement('canvas');
  c.width = width;
  c.height = height;
  return c;
}

function canvasToBlob(canvas) {
  return new Promise((resolve, reject) => {
    canvas.toBlob(
      (b) => (b ? resolve(b) : reject(new Error('the picture could not be encoded'))),
      'image/png',
    );
  });
}

// Pointer strokes on a canvas, in canvas pixels: onStroke(from, to) for every segment (from is
// null for the first point), onEnd() when the button is released, onHover(point | null).
function trackStrokes(canvas, { enabled, onStroke, onEnd, onHover }) {
  let last = null;
  let active = false;
  const toCanvas = (e) => {
    const r = canvas.getBoundingClientRect();
    return {
      x: ((e.clientX - r.left) * canvas.width) / r.width,
      y: ((e.clientY - r.top) * canvas.height) / r.height,
    };
  };
  canvas.addEventListener('pointerdown', (e) => {
    if (e.button !== 0 || !enabled()) return;
    e.preventDefault();
    active = true;
    canvas.setPointerCapture(e.pointerId);
    last = toCanvas(e);
    onStroke(null, last);
  });
  canvas.addEventListener('pointermove', (e) => {
    const p = toCanvas(e);
    if (onHover) onHover(enabled() ? p : null);
    if (!active) return;
    onStroke(last, p);
    last = p;
  });
  const end = (e) => {
    if (!active) return;
    active = false;
    last = null;
    if (canvas.hasPointerCapture(e.pointerId)) canvas.releasePointerCapture(e.pointerId);
    onEnd();
  };
  canvas.addEventListener('pointerup', end);
  canvas.addEventListener('pointercancel', end);
  canvas.addEventListener('pointerleave', () => {
    if (!active && onHover) onHover(null);
  });
}

function strokeSegment(ctx, from, to, size) {
  ctx.lineCap = 'round';
  ctx.lineJoin = 'round';
  ctx.lineWidth = size;
  if (!from) {
    ctx.beginPath();
    ctx.arc(to.x, to.y, size / 2, 0, Math.PI * 2);
    ctx.fill();
    return;
  }
  ctx.beginPath();
  ctx.moveTo(from.x, from.y);
  ctx.lineTo(to.x, to.y);
  ctx.stroke();
}

function drawCursor(ctx, p, size) {
  if (!p) return;
  ctx.save();
  ctx.lineWidth = 1.5;
  ctx.strokeStyle = 'rgba(0, 0, 0, 0.7)';
  ctx.beginPath();
  ctx.arc(p.x, p.y, size / 2, 0, Math.PI * 2);
  ctx.stroke();
  ctx.strokeStyle = 'rgba(255, 255, 255, 0.9)';
  ctx.beginPath();
  ctx.arc(p.x, p.y, size / 2 + 1.5, 0, Math.PI * 2);
  ctx.stroke();
  ctx.restore();
}

// Draws `image` into a width x height canvas context, letterboxed on white.
function drawContained(ctx, image, width, height) {
  ctx.fillStyle = '#fff';
  ctx.fillRect(0, 0, width, height);
  const s = Math.min(width / image.width, height / image.height);
  const w = image.width * s;
  const h = image.height * s;
  ctx.drawImage(image, (width - w) / 2, (height - h) / 2, w, h);
}

// Undo and redo of a canvas's pixels, at most `limit` steps (and about `budget` bytes). A step
// keeps only the rectangle it changed: its pixels before the change while it can be undone, after
// it once undone. `flags()` / `setFlags(f)` carry the painter's own state along with the pixels.
export const UNDO_STEPS = 50;

export class PixelHistory {
  constructor(ctx, { limit = UNDO_STEPS, budget = 256 * 1024 * 1024, flags, setFlags, onChange } = {}) {
    this.ctx = ctx;
    this.limit = limit;
    this.budget = budget;
    this.flags = flags || (() => null);
    this.setFlags = setFlags || (() => {});
    this.onChange = onChange || (() => {});
    this.undoSteps = [];
    this.redoSteps = [];
    this.pending = null; // the whole canvas before the stroke under way
  }

  get canUndo() {
    return this.undoSteps.length > 0 && !this.pending;
  }
  get canRedo() {
    return this.redoSteps.length > 0 && !this.pending;
  }

  full() {
    return { x: 0, y: 0, w: this.ctx.canvas.width, h: this.ctx.canvas.height };
  }

  // Forgets every step (a new picture).
  reset() {
    this.undoSteps = [];
    this.redoSteps = [];
    this.pending = null;
    this.onChange();
  }

  // Before a change of the whole canvas (fill, clear, a loaded picture).
  record() {
    const r = this.full();
    this.push({ ...r, pixels: this.ctx.getImageData(r.x, r.y, r.w, r.h), flags: this.flags() });
  }

  // A stroke: begin() before its first dab, end(rect) with the rectangle it painted over.
  begin() {
    const r = this.full();
    this.pending = { pixels: this.ctx.getImageData(r.x, r.y, r.w, r.h), flags: this.flags() };
  }

  end(rect) {
    const before = this.pending;
    this.pending = null;
    if (!before) return;
    const r = clampRect(rect, before.pixels.width, before.pixels.height);
    if (!r) {
      this.onChange();
      return;
    }
    this.push({ ...r, pixels: cropImageData(before.pixels, r), flags: before.flags });
  }

  push(step) {
    this.undoSteps.push(step);
    this.redoSteps = [];
    const bytes = (s) => s.pixels.data.length;
    let total = this.undoSteps.reduce((n, s) => n + bytes(s), 0);
    while (this.undoSteps.length > this.limit || (total > this.budget && this.undoSteps.length > 1)) {
      total -= bytes(this.undoSteps.shift());
    }
    this.onChange();
  }

  // Puts the step's pixels (and flags) back and keeps the ones they replace in it instead.
  swap(step) {
    const now = this.ctx.getImageData(step.x, step.y, step.w, step.h);
    const flags = this.flags();
    this.ctx.putImageData(step.pixels, step.x, step.y);
    this.setFlags(step.flags);
    step.pixels = now;
    step.flags = flags;
  }

  undo() {
    if (!this.canUndo) return false;
    const step = this.undoSteps.pop();
    this.swap(step);
    this.redoSteps.push(step);
    this.onChange();
    return true;
  }

  redo() {
    if (!this.canRedo) return false;
    const step = this.redoSteps.pop();
    this.swap(step);
    this.undoSteps.push(step);
    this.onChange();
    return true;
  }
}

// The rectangle in whole pixels inside a width x height canvas, or null when nothing is left.
function clampRect(rect, width, height) {
  if (!rect) return null;
  const x0 = Math.max(0, Math.floor(rect.x0));
  const y0 = Math.max(0, Math.floor(rect.y0));
  const x1 = Math.min(width, Math.ceil(rect.x1));
  const y1 = Math.min(height, Math.ceil(rect.y1));
  if (x1 <= x0 || y1 <= y0) return null;
  return { x: x0, y: y0, w: x1 - x0, h: y1 - y0 };
}

function cropImageData(image, { x, y, w, h }) {
  const out = new ImageData(w, h);
  for (let row = 0; row < h; row += 1) {
    const start = 4 * ((y + row) * image.width + x);
    out.data.set(image.data.subarray(start, start + 4 * w), 4 * row * w);
  }
  return out;
}

// The rectangle a stroke painted over so far, grown by each segment (brush size `size`).
function growRect(rect, from, to, size) {
  const r = size / 2 + 2; // and the antialiased edge
  const xs = from ? [from.x, to.x] : [to.x];
  const ys = from ? [from.y, to.y] : [to.y];
  const box = {
    x0: Math.min(...xs) - r,
    y0: Math.min(...ys) - r,
    x1: Math.max(...xs) + r,
    y1: Math.max(...ys) + r,
  };
  if (!rect) return box;
  return {
    x0: Math.min(rect.x0, box.x0),
    y0: Math.min(rect.y0, box.y0),
    x1: Math.max(rect.x1, box.x1),
    y1: Math.max(rect.y1, box.y1),
  };
}

// The mask: kept as the alpha of an offscreen canvas (opaque = edit), binarised after every
// stroke; shown as a red tint over the source picture. Every change can be undone
// (`history`); onHistory() is called when what can be undone or redone changes.
export class MaskPainter {
  constructor(canvas, { onChange, onHistory } = {}) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.onChange = onChange || (() => {});
    this.onHistory = onHistory || (() => {});
    this.tool = 'brush';
    this.size = 28;
    this.picture = null;
    this.hover = null;
    this.strokeRect = null;
    this.resize(canvas.width, canvas.height);
    trackStrokes(canvas, {
      enabled: () => this.picture !== null,
      onStroke: (from, to) => {
        if (!from) {
          this.history.begin();
          this.strokeRect = null;
        }
        this.strokeRect = growRect(this.strokeRect, from, to, this.size);
        const m = this.maskCtx;
        m.save();
        m.globalCompositeOperation = this.tool === 'eraser' ? 'destination-out' : 'source-over';
        m.fillStyle = '#fff';
        m.strokeStyle = '#fff';
        strokeSegment(m, from, to, this.size);
        m.restore();
        this.redraw();
      },
      onEnd: () => {
        this.binarise();
        this.history.end(this.strokeRect);
        this.strokeRect = null;
        this.changed();
      },
      onHover: (p) => {
        this.hover = p;
        this.redraw();
      },
    });
  }

  resize(width, height) {
    this.canvas.width = width;
    this.canvas.height = height;
    this.mask = makeCanvas(width, height);
    this.maskCtx = this.mask.getContext('2d', { willReadFrequently: true });
    this.tint = makeCanvas(width, height);
    this.tintCtx = this.tint.getContext('2d');
    const replaced = Boolean(this.history);
    this.history = new PixelHistory(this.maskCtx, { onChange: () => this.onHistory() });
    if (replaced) this.onHistory();
  }

  get width() {
    return this.canvas.width;
  }
  get height() {
    return this.canvas.height;
  }

  // A new source picture: the mask starts empty at the picture's size, with nothing to undo.
  // With `keep` (the same view rendered again, a picture of the same size) the mask and its
  // steps stay.
  setPicture(image, { keep = false } = {}) {
    this.picture = image;
    if (!keep || image.width !== this.width || image.height !== this.height)
      this.resize(image.width, image.height);
    this.changed();
  }

  // No picture: nothing to paint on (and nothing to undo).
  unsetPicture() {
    this.picture = null;
    this.maskCtx.clearRect(0, 0, this.width, this.height);
    this.history.reset();
    this.changed();
  }

  // Whether any pixel is in the mask.
  isEmpty() {
    return this.coverage() === 0;
  }

  undo() {
    if (!this.history.undo()) return false;
    this.changed();
    return true;
  }
  redo() {
    if (!this.history.redo()) return false;
    this.changed();
    return true;
  }

  setTool(tool) {
    this.tool = tool;
  }
  setSize(size) {
    this.size = size;
    this.redraw();
  }

  fill() {
    this.history.record();
    this.maskCtx.fillStyle = '#fff';
    this.maskCtx.fillRect(0, 0, this.width, this.height);
    this.changed();
  }

  clear() {
    this.history.record();
    this.maskCtx.clearRect(0, 0, this.width, this.height);
    this.changed();
  }

  invert() {
    this.history.record();
    const img = this.maskCtx.getImageData(0, 0, this.width, this.height);
    const d = img.data;
    for (let i = 0; i < d.length; i += 4) {
      const on = d[i + 3] >= 128;
      d[i] = d[i + 1] = d[i + 2] = 255;
      d[i + 3] = on ? 0 : 255;
    }
    this.maskCtx.putImageData(img, 0, 0);
    this.changed();
  }

  // Loads a black/white picture as the mask (white = edit), scaled to the mask's size.
  loadMask(image) {
    const tmp = makeCanvas(this.width, this.height);
    const t = tmp.getContext('2d', { willReadFrequently: true });
    t.fillStyle = '#000';
    t.fillRect(0, 0, this.width, this.height);
    t.drawImage(image, 0, 0, this.width, this.height);
    const img = t.getImageData(0, 0, this.width, this.height);
    const d = img.data;
    for (let i = 0; i < d.length; i += 4) {
      const lum = 0.299 * d[i] + 0.587 * d[i + 1] + 0.114 * d[i + 2];
      d[i] = d[i + 1] = d[i + 2] = 255;
      d[i + 3] = lum >= 128 ? 255 : 0;
    }
    this.history.record();
    this.maskCtx.putImageData(img, 0, 0);
    this.changed();
  }

  binarise() {
    const img = this.maskCtx.getImageData(0, 0, this.width, this.height);
    const d = img.data;
    for (let i = 0; i < d.length; i += 4) {
      d[i] = d[i + 1] = d[i + 2] = 255;
      d[i + 3] = d[i + 3] >= 128 ? 255 : 0;
    }
    this.maskCtx.putImageData(img, 0, 0);
  }

  // Share of the picture's pixels in the mask, 0..1.
  coverage() {
    const d = this.maskCtx.getImageData(0, 0, this.width, this.height).data;
    let n = 0;
    for (let i = 3; i < d.length; i += 4) if (d[i] >= 128) n += 1;
    return n / (this.width * this.height);
  }

  changed() {
    this.redraw();
    this.onChange(this.coverage());
  }

  redraw() {
    const { ctx, width, height } = this;
    // Pictures with a transparent background are shown (and exported) over white.
    ctx.fillStyle = '#fff';
    ctx.fillRect(0, 0, width, height);
    if (this.picture) ctx.drawImage(this.picture, 0, 0, width, height);
    const t = this.tintCtx;
    t.globalCompositeOperation = 'copy';
    t.drawImage(this.mask, 0, 0);
    t.globalCompositeOperation = 'source-in';
    t.fillStyle = 'rgb(230, 30, 70)';
    t.fillRect(0, 0, width, height);
    ctx.save();
    ctx.globalAlpha = 0.55;
    ctx.drawImage(this.tint, 0, 0);
    ctx.restore();
    drawCursor(ctx, this.hover, this.size);
  }

  // The mask as a black/white picture of the view's size (white = edit).
  exportCanvas() {
    const out = makeCanvas(this.width, this.height);
    const o = out.getContext('2d');
    const src = this.maskCtx.getImageData(0, 0, this.width, this.height).data;
    const img = o.createImageData(this.width, this.height);
    const d = img.data;
    for (let i = 0; i < d.length; i += 4) {
      const v = src[i + 3] >= 128 ? 255 : 0;
      d[i] = d[i + 1] = d[i + 2] = v;
      d[i + 3] = 255;
    }
    o.putImageData(img, 0, 0);
    return out;
  }

  toBlob() {
    return canvasToBlob(this.exportCanvas());
  }

  // The mask as a red tint, for showing it over other pictures.
  tintCanvas() {
    return this.tint;
  }
}

// The edited view: the source picture (or an uploaded one) painted over with a colour brush.
// Every change can be undone (`history`), as in MaskPainter.
export class ColorPainter {
  constructor(canvas, overlay, { onChange, onHistory } = {}) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d', { willReadFrequently: true });
    this.overlay = overlay;
    this.octx = overlay.getContext('2d');
    this.onChange = onChange || (() => {});
    this.onHistory = onHistory || (() => {});
    this.color = '#ffffff';
    this.size = 28;
    this.picture = null;
    this.hover = null;
    this.guide = null; // () => a canvas drawn faintly over the picture (the mask)
    this.edited = false; // whether it differs from the source picture
    this.strokeRect = null;
    this.newHistory();
    this.clearToWhite();
    trackStrokes(canvas, {
      enabled: () => this.picture !== null,
      onStroke: (from, to) => {
        if (!from) {
          this.history.begin();
          this.strokeRect = null;
        }
        this.strokeRect = growRect(this.strokeRect, from, to, this.size);
        this.ctx.fillStyle = this.color;
        this.ctx.strokeStyle = this.color;
        strokeSegment(this.ctx, from, to, this.size);
        this.edited = true;
      },
      onEnd: () => {
        this.history.end(this.strokeRect);
        this.strokeRect = null;
        this.onChange();
      },
      onHover: (p) => {
        this.hover = p;
        this.redrawOverlay();
      },
    });
  }

  newHistory() {
    const replaced = Boolean(this.history);
    this.history = new PixelHistory(this.ctx, {
      flags: () => this.edited,
      setFlags: (edited) => {
        this.edited = edited;
      },
      onChange: () => this.onHistory(),
    });
    if (replaced) this.onHistory();
  }

  clearToWhite() {
    this.ctx.fillStyle = '#fff';
    this.ctx.fillRect(0, 0, this.canvas.width, this.canvas.height);
  }

  resize(width, height) {
    for (const c of [this.canvas, this.overlay]) {
      c.width = width;
      c.height = height;
    }
  }

  // A new source picture: the edited view starts as a copy of it, with nothing to undo. With
  // `keep` (the same view rendered again, a picture of the same size) the painting and its steps
  // stay.
  setPicture(image, { keep = false } = {}) {
    const same = image.width === this.canvas.width && image.height === this.canvas.height;
    this.picture = image;
    if (keep && same) {
      this.redrawOverlay();
      return;
    }
    this.resize(image.width, image.height);
    this.newHistory();
    this.reset({ record: false });
  }

  unsetPicture() {
    this.picture = null;
    this.edited = false;
    this.clearToWhite();
    this.history.reset();
    this.redrawOverlay();
  }

  undo() {
    if (!this.history.undo()) return false;
    this.redrawOverlay();
    this.onChange();
    return true;
  }
  redo() {
    if (!this.history.redo()) return false;
    this.redrawOverlay();
    this.onChange();
    return true;
  }

  // Back to the source picture (a step that can be undone unless `record` is false).
  reset({ record = true } = {}) {
    if (!this.picture) return;
    if (record) this.history.record();
    this.clearToWhite();
    this.ctx.drawImage(this.picture, 0, 0, this.canvas.width, this.canvas.height);
    this.edited = false;
    this.redrawOverlay();
    this.onChange();
  }

  // An edited view made elsewhere, fitted into the source picture's size.
  loadImage(image) {
    if (!this.picture) this.picture = image;
    this.history.record();
    drawContained(this.ctx, image, this.canvas.width, this.canvas.height);
    this.edited = true;
    this.redrawOverlay();
    this.onChange();
  }

  setColor(color) {
    this.color = color;
  }
  setSize(size) {
    this.size = size;
    this.redrawOverlay();
  }
  setGuide(canvas) {
    this.guide = canvas;
    this.redrawOverlay();
  }

  redrawOverlay() {
    const { octx, overlay } = this;
    octx.clearRect(0, 0, overlay.width, overlay.height);
    const guide = this.guide && this.guide();
    if (guide) {
      octx.save();
      octx.globalAlpha = 0.3;
      octx.drawImage(guide, 0, 0, overlay.width, overlay.height);
      octx.restore();
    }
    drawCursor(octx, this.hover, this.size);
  }

  toBlob() {
    return canvasToBlob(this.canvas);
  }
}

export function downloadBlob(blob, filename) {
  const url = URL.createObjectURL(blob);
  const a = document.createElement('a');
  a.href = url;
  a.download = filename;
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}

export function canvasBlob(canvas) {
  return canvasToBlob(canvas);
}
