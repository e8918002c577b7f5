// HTTP client of the vecset serve API (docs/api.md). With ?token=T in the page's URL every
// request carries "Authorization: Bearer T" and every link or event stream "?token=T".

const pageParams = new URLSearchParams(window.location.search);
export const token = pageParams.get('token') || '';
// Out of the address bar (and so of the history, bookmarks and shared links) once read: the
// requests carry `token`, and the server keeps it in a cookie for the page's own files.
if (pageParams.has('token')) {
  const url = new URL(window.location.href);
  url.searchParams.delete('token');
  history.replaceState(history.state, '', url);
}

export class ApiError extends Error {
  constructor(status, code, message, where) {
    super(message);
    this.name = 'ApiError';
    this.status = status; // HTTP status (0 when the server could not be reached)
    this.code = code; // the CLI's exit code from the error body, or null
    this.where = where; // "METHOD path"
  }

  describe() {
    const parts = [];
    if (this.code !== null && this.code !== undefined) parts.push(`code ${this.code}`);
    if (this.status) parts.push(`HTTP ${this.status}`);
    return parts.length ? `${this.message} (${parts.join(', ')})` : this.message;
  }
}

// A URL for links, <img> and EventSource, which cannot send headers.
export function withToken(url) {
  if (!token) return url;
  const sep = url.includes('?') ? '&' : '?';
  return `${url}${sep}token=${encodeURIComponent(token)}`;
}

function headers(extra = {}) {
  const h = { ...extra };
  if (token) h.Authorization = `Bearer ${token}`;
  return h;
}

async function errorFrom(res, where) {
  let code = null;
  let message = `${res.status} ${res.statusText || 'error'}`.trim();
  const text = await res.text().catch(() => '');
  try {
    const body = JSON.parse(text);
    if (body && body.error) {
      code = body.error.code ?? null;
      message = body.error.message || message;
    }
  } catch {
    if (text && text.length < 300) message = `${message}: ${text.trim()}`;
  }
  return new ApiError(res.status, code, message, where);
}

// One request. `json` is sent as a JSON body, `body` as is (FormData). `as`: json, blob,
// arrayBuffer, text, or response (the Response itself, for its headers).
export async function request(method, path, { json, body, as = 'json' } = {}) {
  const where = `${method} ${path}`;
  const h = headers(json !== undefined ? { 'Content-Type': 'application/json' } : {});
  let res;
  try {
    res = await fetch(path, {
      method,
      headers: h,
      body: json !== undefined ? JSON.stringify(json) : body,
      credentials: 'same-origin',
    });
  } catch (e) {
    throw new ApiError(0, null, `the server cannot be reached (${e.message})`, where);
  }
  if (!res.ok) throw await errorFrom(res, where);
  switch (as) {
    case 'response':
      return res;
    case 'blob':
      return res.blob();
    case 'arrayBuffer':
      return res.arrayBuffer();
    case 'text':
      return res.text();
    default:
      return res.json();
  }
}

// The X-Vecset-Camera header of a render (docs/api.md): where the camera that made the picture
// sat, in the mesh's own frame (glTF, +Y up). Null when the header is missing or unreadable.
export function parseCamera(text) {
  if (!text) return null;
  let c;
  try {
    c = JSON.parse(text);
  } catch {
    return null;
  }
  const vec = (v) => Array.isArray(v) && v.length === 3 && v.every((x) => Number.isFinite(x));
  if (!c || !vec(c.eye) || !vec(c.target) || !vec(c.up)) return null;
  const projection = c.projection === 'orthographic' ? 'orthographic' : 'perspective';
  return {
    eye: c.eye,
    target: c.target,
    up: c.up,
    projection,
    fov_deg: Number(c.fov_deg),
    ortho_half: Number(c.ortho_half),
  };
}

// POST /render: { blob, camera } (camera: parseCamera of the header). `projection` ("model" by
// default on the server) and `ortho_half` are sent only when given.
async function renderWithCamera(args) {
  const { mesh, azimuth, elevation, size = 512, pass = 'color', projection, ortho_half } = args;
  const json = { mesh, azimuth, elevation, size, pass };
  if (projection !== undefined) json.projection = projection;
  if (ortho_half !== undefined) json.ortho_half = ortho_half;
  const res = await request('POST', '/api/v1/render', { json, as: 'response' });
  const blob = await res.blob();
  return { blob, camera: parseCamera(res.headers.get('X-Vecset-Camera')) };
}

export const api = {
  health: () => request('GET', '/api/v1/health'),
  schema: () => request('GET', '/api/v1/schema'),
  demos: () => request('GET', '/api/v1/demos'),

  uploadAsset(blob, filename) {
    const form = new FormData();
    form.append('file', blob, filename);
    return request('POST', '/api/v1/assets', { body: form });
  },
  assetInfo: (id) => request('GET', `/api/v1/assets/${id}/info`),
  assetBytes: (id) => request('GET', `/api/v1/assets/${id}`, { as: 'arrayBuffer' }),
  assetBlob: (id) => request('GET', `/api/v1/assets/${id}`, { as: 'blob' }),

  // The picture as a Blob, which also carries the placed camera as `blob.camera`.
  async render(args) {
    const { blob, camera } = await renderWithCamera(args);
    blob.camera = camera;
    return blob;
  },
  renderWithCamera,
  // Only the camera of a view (the smallest render the server makes).
  viewCamera: async ({ mesh, azimuth, elevation }) =>
    (await renderWithCamera({ mesh, azimuth, elevation, size: 16, pass: 'mask' })).camera,

  // A page of the job list, newest first: { jobs, next } (next: the `after` of the next page, or
  // null on the last one).
  jobs({ limit, after } = {}) {
    const q = new URLSearchParams();
    if (limit !== undefined) q.set('limit', String(limit));
    if (after) q.set('after', after);
    const query = q.toString();
    return request('GET', `/api/v1/jobs${query ? `?${query}` : ''}`);
  },
  job: (id) => request('GET', `/api/v1/jobs/${id}`),
  submit: (body) => request('POST', '/api/v1/jobs', { json: body }),
  cancel: (id) => request('POST', `/api/v1/jobs/${id}/cancel`),
  jobFile: (id, name, as = 'json') => request('GET', `/api/v1/jobs/${id}/files/${name}`, { as }),
  jobFileUrl: (id, name) => withToken(`/api/v1/jobs/${id}/files/${encodeURIComponent(name)}`),
};

export const ENDED = new Set(['done', 'failed', 'cancelled']);

// Follows a job: server-sent events, and polling when the stream fails. Calls onProgress(job)
// on every update, onLog({level, message}) and, once, onDone(job), or onStopped(job) when the
// server stops before the job ends (its `stopped` event). Returns { close() }.
export function watchJob(id, { onProgress, onLog, onDone, onError, onStopped }) {
  let closed = false;
  let source = null;
  let timer = null;

  const finish = (job) => {
    if (closed) return;
    close();
    onDone(job);
  };
  const parse = (e) => {
    try {
      return JSON.parse(e.data);
    } catch {
      return null;
    }
  };
  const poll = async () => {
    if (closed) return;
    try {
      const job = await api.job(id);
      if (ENDED.has(job.state)) return finish(job);
      onProgress(job);
    } catch (e) {
      if (onError) onError(e);
    }
    if (!closed) timer = setTimeout(poll, 2000);
  };
  function close() {
    closed = true;
    if (source) source.close();
    if (timer) clearTimeout(timer);
  }

  if (typeof EventSource === 'function') {
    source = new EventSource(withToken(`/api/v1/jobs/${id}/events`));
    source.addEventListener('progress', (e) => {
      const job = parse(e);
      if (job) onProgress(job);
    });
    source.addEventListener('log', (e) => {
      const entry = parse(e);
      if (entry && onLog) onLog(entry);
    });
    source.addEventListener('done', (e) => {
      const job = parse(e);
      if (job) finish(job);
    });
    source.addEventListener('stopped', (e) => {
      // The server is stopping: the job has not ended, and nothing more will come.
      if (closed) return;
      close();
      if (onStopped) onStopped(parse(e));
      else if (onError) onError(new Error('the server stopped before the job ended'));
    });
    source.onerror = () => {
      // The stream broke (or the server closed it without a done event): follow by polling.
      if (closed) return;
      source.close();
      source = null;
      poll();
    };
  } else {
    poll();
  }
  return { close };
}
