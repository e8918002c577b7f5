// Distance of each result vertex to the source mesh (its nearest source vertex), found with a
// uniform grid over the source vertices, and a colour map for showing it.
import * as THREE from 'three';

// World-space vertex positions of every mesh under `object`, as one Float32Array (x, y, z, ...).
export function worldPositions(object) {
  object.updateMatrixWorld(true);
  const chunks = [];
  let total = 0;
  const v = new THREE.Vector3();
  object.traverse((o) => {
    if (!o.isMesh && !o.isPoints) return;
    const pos = o.geometry.attributes.position;
    const out = new Float32Array(pos.count * 3);
    for (let i = 0; i < pos.count; i += 1) {
      v.fromBufferAttribute(pos, i).applyMatrix4(o.matrixWorld);
      out[3 * i] = v.x;
      out[3 * i + 1] = v.y;
      out[3 * i + 2] = v.z;
    }
    chunks.push(out);
    total += out.length;
  });
  const all = new Float32Array(total);
  let at = 0;
  for (const c of chunks) {
    all.set(c, at);
    at += c.length;
  }
  return all;
}

// Nearest-point queries over a fixed point set. Cells hold about two points on average; the
// points are sorted by cell (counting sort) so that each cell is a range of `order`.
export class PointGrid {
  constructor(points) {
    const n = points.length / 3;
    if (n === 0) throw new Error('the source mesh has no vertices');
    this.points = points;
    const lo = [Infinity, Infinity, Infinity];
    const hi = [-Infinity, -Infinity, -Infinity];
    for (let i = 0; i < n; i += 1) {
      for (let a = 0; a < 3; a += 1) {
        const x = points[3 * i + a];
        if (x < lo[a]) lo[a] = x;
        if (x > hi[a]) hi[a] = x;
      }
    }
    const ext = hi.map((h, a) => Math.max(h - lo[a], 1e-6));
    const volume = ext[0] * ext[1] * ext[2];
    let cell = Math.cbrt((volume * 2) / n);
    // Flat or thin sets: never more cells per axis than points, never a degenerate cell.
    cell = Math.max(cell, Math.max(...ext) / 512, 1e-6);
    this.cell = cell;
    this.lo = lo;
    this.dims = ext.map((e) => Math.max(1, Math.min(1024, Math.ceil(e / cell))));
    const [nx, ny, nz] = this.dims;
    const cells = nx * ny * nz;
    const start = new Uint32Array(cells + 1);
    const cellOf = new Uint32Array(n);
    for (let i = 0; i < n; i += 1) {
      const c = this.cellIndex(points[3 * i], points[3 * i + 1], points[3 * i + 2]);
      cellOf[i] = c;
      start[c + 1] += 1;
    }
    for (let c = 0; c < cells; c += 1) start[c + 1] += start[c];
    const fill = start.slice(0, cells);
    const order = new Uint32Array(n);
    for (let i = 0; i < n; i += 1) order[fill[cellOf[i]]++] = i;
    this.start = start;
    this.order = order;
  }

  axisCell(x, a) {
    const i = Math.floor((x - this.lo[a]) / this.cell);
    return Math.max(0, Math.min(this.dims[a] - 1, i));
  }

  cellIndex(x, y, z) {
    const [nx, ny] = this.dims;
    return this.axisCell(x, 0) + nx * (this.axisCell(y, 1) + ny * this.axisCell(z, 2));
  }

  // Distance from (x, y, z) to the nearest point. Rings of cells around the query's cell are
  // searched outwards; a point outside ring r is at least r cells away, which ends the search.
  nearest(x, y, z) {
    const [nx, ny, nz] = this.dims;
    const cx = this.axisCell(x, 0);
    const cy = this.axisCell(y, 1);
    const cz = this.axisCell(z, 2);
    const p = this.points;
    const { start, order } = this;
    let best = Infinity;
    const visit = (i, j, k) => {
      const c = i + nx * (j + ny * k);
      for (let q = start[c]; q < start[c + 1]; q += 1) {
        const o = 3 * order[q];
        const dx = p[o] - x;
        const dy = p[o + 1] - y;
        const dz = p[o + 2] - z;
        const d = dx * dx + dy * dy + dz * dz;
        if (d < best) best = d;
      }
    };
    const maxRing = Math.max(nx, ny, nz);
    for (let r = 0; r <= maxRing; r += 1) {
      const i0 = Math.max(0, cx - r);
      const i1 = Math.min(nx - 1, cx + r);
      for (let k = Math.max(0, cz - r); k <= Math.min(nz - 1, cz + r); k += 1) {
        const dk = Math.abs(k - cz);
        for (let j = Math.max(0, cy - r); j <= Math.min(ny - 1, cy + r); j += 1) {
          if (dk === r || Math.abs(j - cy) === r) {
            for (let i = i0; i <= i1; i += 1) visit(i, j, k);
          } else {
            if (cx - r >= 0) visit(cx - r, j, k);
            if (cx + r < nx) visit(cx + r, j, k);
          }
        }
      }
      if (best < Infinity && Math.sqrt(best) <= r * this.cell) break;
    }
    return Math.sqrt(best);
  }
}

// A perceptual blue-green-yellow scale (viridis-like), t in [0, 1], as sRGB in [0, 1].
const STOPS = [
  [0.0, [0.267, 0.005, 0.329]],
  [0.25, [0.229, 0.322, 0.546]],
  [0.5, [0.128, 0.567, 0.551]],
  [0.75, [0.369, 0.789, 0.383]],
  [1.0, [0.993, 0.906, 0.144]],
];

export function colormap(t) {
  const x = Math.max(0, Math.min(1, t));
  for (let s = 1; s < STOPS.length; s += 1) {
    const [t1, c1] = STOPS[s];
    if (x <= t1) {
      const [t0, c0] = STOPS[s - 1];
      const u = (x - t0) / (t1 - t0);
      return c0.map((c, a) => c + (c1[a] - c) * u);
    }
  }
  return STOPS[STOPS.length - 1][1];
}

export function colormapCss() {
  const parts = [];
  for (let i = 0; i <= 10; i += 1) {
    const [r, g, b] = colormap(i / 10).map((c) => Math.round(c * 255));
    parts.push(`rgb(${r}, ${g}, ${b}) ${i * 10}%`);
  }
  return `linear-gradient(to right, ${parts.join(', ')})`;
}

// 1, 2 or 5 times a power of ten, at least x.
function niceCeil(x) {
  if (!(x > 0)) return 1e-3;
  const p = 10 ** Math.floor(Math.log10(x));
  for (const m of [1, 2, 5, 10]) if (m * p >= x) return m * p;
  return 10 * p;
}

// A copy of `result` coloured by each vertex's distance to `source`. Returns the object and the
// scale: { object, max (the colour scale's top), largest, mean, count }.
export function distanceObject(result, source) {
  const grid = new PointGrid(worldPositions(source));
  result.updateMatrixWorld(true);
  const copy = result.clone(true);
  copy.updateMatrixWorld(true);
  const meshes = [];
  copy.traverse((o) => {
    if (o.isMesh || o.isPoints) meshes.push(o);
  });
  const v = new THREE.Vector3();
  const all = [];
  const perMesh = meshes.map((o) => {
    o.geometry = o.geometry.clone();
    const pos = o.geometry.attributes.position;
    const d = new Float32Array(pos.count);
    for (let i = 0; i < pos.count; i += 1) {
      v.fromBufferAttribute(pos, i).applyMatrix4(o.matrixWorld);
      d[i] = grid.nearest(v.x, v.y, v.z);
      all.push(d[i]);
    }
    return d;
  });
  const sorted = Float32Array.from(all).sort();
  const largest = sorted.length ? sorted[sorted.length - 1] : 0;
  const q = sorted.length ? sorted[Math.floor(0.995 * (sorted.length - 1))] : 0;
  const max = niceCeil(Math.max(q, 1e-3));
  const mean = all.reduce((a, b) => a + b, 0) / Math.max(1, all.length);
  const color = new THREE.Color();
  meshes.forEach((o, m) => {
    const d = perMesh[m];
    const colors = new Float32Array(d.length * 3);
    for (let i = 0; i < d.length; i += 1) {
      const [r, g, b] = colormap(d[i] / max);
      color.setRGB(r, g, b, THREE.SRGBColorSpace);
      colors[3 * i] = color.r;
      colors[3 * i + 1] = color.g;
      colors[3 * i + 2] = color.b;
    }
    o.geometry.setAttribute('color', new THREE.BufferAttribute(colors, 3));
    o.material = o.isPoints
      ? new THREE.PointsMaterial({ size: 0.01, vertexColors: true })
      : new THREE.MeshStandardMaterial({
          vertexColors: true,
          roughness: 0.9,
          metalness: 0,
          side: THREE.DoubleSide,
        });
  });
  return { object: copy, max, largest, mean, count: all.length };
}
