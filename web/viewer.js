// The 3-D view: the source and the result in their own frame (the edit's), one orbit camera
// shared by both, shown alone or side by side. The camera is the one the server placed for the
// last render (its X-Vecset-Camera header: perspective or orthographic), so that the picture
// laid over the view lines up with it.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OBJLoader } from 'three/addons/loaders/OBJLoader.js';
import { PLYLoader } from 'three/addons/loaders/PLYLoader.js';

// The camera shown before the server has placed one (docs/api.md, the explicit perspective
// camera): vertical field of view 49.13 degrees, distance 1.8, looking at the origin; azimuth 0
// from +Z, 90 from +X, positive elevation from above.
export const EDIT_FOV = 49.13;
export const EDIT_DISTANCE = 1.8;
export const BACKGROUND = 0xf4f5f7;

const DEG = Math.PI / 180;
const WORLD_UP = new THREE.Vector3(0, 1, 0);

export function viewPosition(azimuth, elevation, distance = EDIT_DISTANCE) {
  // The pole itself leaves "up" undefined: stay a hair away from it.
  const el = Math.max(-89.99, Math.min(89.99, elevation)) * DEG;
  const az = azimuth * DEG;
  return new THREE.Vector3(
    Math.cos(el) * Math.sin(az),
    Math.sin(el),
    Math.cos(el) * Math.cos(az),
  ).multiplyScalar(distance);
}

export function snap(deg, step = 15) {
  return Math.round(deg / step) * step;
}

function prepareMaterials(object) {
  object.traverse((o) => {
    if (!o.isMesh && !o.isPoints) return;
    const g = o.geometry;
    if (o.isMesh && !g.attributes.normal) g.computeVertexNormals();
    const hasColors = Boolean(g.attributes.color);
    const mats = Array.isArray(o.material) ? o.material : [o.material];
    for (const m of mats) {
      if (!m) continue;
      if (hasColors) m.vertexColors = true;
      if (o.isMesh) {
        m.side = THREE.DoubleSide;
        m.flatShading = false;
      }
      m.needsUpdate = true;
    }
  });
  return object;
}

// vecset reads and writes glTF vertex colours as display (sRGB) values, and its renderer shows
// them unchanged; three.js takes COLOR_0 as linear. Converting here shows the colours of the
// server's pictures.
function vertexColorsFromSrgb(object) {
  const done = new Set();
  const c = new THREE.Color();
  object.traverse((o) => {
    const attr = o.geometry && o.geometry.attributes.color;
    if (!attr || done.has(attr)) return;
    done.add(attr);
    for (let i = 0; i < attr.count; i += 1) {
      c.setRGB(attr.getX(i), attr.getY(i), attr.getZ(i), THREE.SRGBColorSpace);
      attr.setXYZ(i, c.r, c.g, c.b);
    }
    attr.needsUpdate = true;
  });
}

// A mesh file's bytes as a three.js object; format: glb, obj or ply.
export async function parseMesh(buffer, format) {
  if (format === 'glb' || format === 'gltf') {
    const gltf = await new GLTFLoader().parseAsync(buffer, '');
    vertexColorsFromSrgb(gltf.scene);
    return prepareMaterials(gltf.scene);
  }
  if (format === 'obj') {
    const group = new OBJLoader().parse(new TextDecoder().decode(buffer));
    group.traverse((o) => {
      if (o.isMesh && o.geometry.attributes.color) {
        o.material = new THREE.MeshStandardMaterial({ vertexColors: true, roughness: 0.85 });
      }
    });
    return prepareMaterials(group);
  }
  if (format === 'ply') {
    const geometry = new PLYLoader().parse(buffer);
    const hasColors = Boolean(geometry.attributes.color);
    const group = new THREE.Group();
    if (geometry.index || geometry.attributes.position.count % 3 === 0) {
      const mat = new THREE.MeshStandardMaterial({
        color: hasColors ? 0xffffff : 0xb8bcc4,
        vertexColors: hasColors,
        roughness: 0.85,
      });
      group.add(new THREE.Mesh(geometry, mat));
    } else {
      group.add(
        new THREE.Points(geometry, new THREE.PointsMaterial({ size: 0.01, vertexColors: hasColors })),
      );
    }
    return prepareMaterials(group);
  }
  throw new Error(`unsupported mesh format "${format}"`);
}

function makeScene() {
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(BACKGROUND);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x8a8f99, 1.6));
  const head = new THREE.DirectionalLight(0xffffff, 1.6);
  scene.add(head);
  scene.add(head.target);
  scene.userData.headLight = head;
  return scene;
}

function dispose(object) {
  if (!object) return;
  object.traverse((o) => {
    if (o.geometry) o.geometry.dispose();
    const mats = Array.isArray(o.material) ? o.material : [o.material];
    for (const m of mats) {
      if (!m) continue;
      for (const v of Object.values(m)) if (v && v.isTexture) v.dispose();
      m.dispose();
    }
  });
}

export class Viewer {
  constructor(container) {
    this.container = container;
    this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.renderer.setClearColor(BACKGROUND);
    container.prepend(this.renderer.domElement);

    // One camera of each projection; `camera` is the one in use, `orthoHalf` the orthographic
    // camera's half height (its width follows the canvas).
    this.cameras = {
      perspective: new THREE.PerspectiveCamera(EDIT_FOV, 1, 0.01, 100),
      orthographic: new THREE.OrthographicCamera(-1, 1, 1, -1, 0.01, 100),
    };
    this.camera = this.cameras.perspective;
    this.orthoHalf = 1;
    this.placed = null; // the last camera the server placed (setCamera)
    this.shown = null; // that camera while the view is at it (not turned by setView)
    this.controls = null;
    this.atView = true;

    this.scenes = { source: makeScene(), result: makeScene() };
    this.objects = { source: null, result: null, distance: null };
    this.showDistance = false;
    this.mode = 'source'; // source | result | split
    this.pending = false;
    this.onCameraChange = null;

    this.setView(0, 0);
    new ResizeObserver(() => this.resize()).observe(container);
    this.resize();
  }

  resize() {
    const w = Math.max(1, this.container.clientWidth);
    const h = Math.max(1, this.container.clientHeight);
    this.renderer.setSize(w, h, false);
    this.requestRender();
  }

  // Orbit controls for the camera in use. They keep the camera's `up` as their axis, which they
  // read when made: a new camera or a new up makes new controls.
  makeControls() {
    const c = this.controls;
    if (c && c.object === this.camera && this.controlsUp.equals(this.camera.up)) return;
    const target = c ? c.target.clone() : new THREE.Vector3();
    if (c) c.dispose();
    const controls = new OrbitControls(this.camera, this.renderer.domElement);
    controls.target.copy(target);
    controls.addEventListener('change', () => this.requestRender());
    // A person moving the camera leaves the edit's view (and the overlay no longer lines up).
    controls.addEventListener('start', () => {
      this.atView = false;
      if (this.onCameraChange) this.onCameraChange();
    });
    this.controls = controls;
    this.controlsUp = this.camera.up.clone();
  }

  // Puts the camera at { eye, target, up, projection, fov_deg, ortho_half } (the mesh's frame).
  applyCamera(c) {
    const eye = new THREE.Vector3(...c.eye);
    const target = new THREE.Vector3(...c.target);
    const up = new THREE.Vector3(...c.up).normalize();
    const ortho = c.projection === 'orthographic';
    this.camera = ortho ? this.cameras.orthographic : this.cameras.perspective;
    const cam = this.camera;
    // An up without roll (in the plane of +Y and the view direction) gives the same picture as
    // +Y itself, and +Y keeps the orbit level.
    const dir = target.clone().sub(eye).normalize();
    const level = WORLD_UP.clone().addScaledVector(dir, -WORLD_UP.dot(dir));
    cam.up.copy(level.length() > 1e-6 && level.normalize().dot(up) > 1 - 1e-6 ? WORLD_UP : up);
    cam.position.copy(eye);
    cam.zoom = 1;
    if (ortho) this.orthoHalf = c.ortho_half > 0 ? c.ortho_half : 1;
    else cam.fov = c.fov_deg > 0 ? c.fov_deg : EDIT_FOV;
    const distance = Math.max(1e-6, eye.distanceTo(target));
    cam.near = distance * 0.01;
    cam.far = distance * 100;
    cam.lookAt(target);
    this.makeControls();
    this.controls.target.copy(target);
    this.updateProjection(this.renderer.getSize(new THREE.Vector2()));
    this.controls.update();
    this.atView = true;
    if (this.onCameraChange) this.onCameraChange();
    this.requestRender();
  }

  // The camera exactly where the server placed it for a render (api.js parseCamera).
  setCamera(placed) {
    this.placed = placed;
    this.shown = placed;
    this.applyCamera(placed);
  }

  // The view (azimuth, elevation) with the last placed camera's target, distance and projection
  // (the server's placement for a new view is known once it answers; before any, the default
  // perspective camera about the origin).
  setView(azimuth, elevation) {
    const p = this.placed;
    const target = p ? new THREE.Vector3(...p.target) : new THREE.Vector3();
    const distance = p ? new THREE.Vector3(...p.eye).distanceTo(target) : EDIT_DISTANCE;
    const eye = viewPosition(azimuth, elevation, distance).add(target);
    this.shown = null;
    this.applyCamera({
      eye: eye.toArray(),
      target: target.toArray(),
      up: [0, 1, 0],
      projection: p ? p.projection : 'perspective',
      fov_deg: p ? p.fov_deg : EDIT_FOV,
      ortho_half: p ? p.ortho_half : 1,
    });
  }

  // The camera in use, in the terms of the X-Vecset-Camera header (up: the camera's own up).
  cameraState() {
    const cam = this.camera;
    cam.updateMatrixWorld();
    const up = new THREE.Vector3().setFromMatrixColumn(cam.matrixWorld, 1).normalize();
    return {
      projection: cam.isOrthographicCamera ? 'orthographic' : 'perspective',
      eye: cam.position.toArray(),
      target: this.controls.target.toArray(),
      up: up.toArray(),
      fov_deg: cam.isPerspectiveCamera ? cam.fov : null,
      ortho_half: cam.isOrthographicCamera ? this.orthoHalf / cam.zoom : null,
      zoom: cam.zoom,
    };
  }

  updateProjection(size) {
    const aspect = Math.max(1, size.x) / Math.max(1, size.y);
    const cam = this.camera;
    if (cam.isOrthographicCamera) {
      cam.top = this.orthoHalf;
      cam.bottom = -this.orthoHalf;
      cam.left = -this.orthoHalf * aspect;
      cam.right = this.orthoHalf * aspect;
    } else {
      cam.aspect = aspect;
    }
    cam.updateProjectionMatrix();
  }

  // The camera's direction from the orbit target as azimuth/elevation in degrees.
  currentView() {
    const v = this.camera.position.clone().sub(this.controls.target);
    const len = v.length() || 1;
    let azimuth = Math.atan2(v.x, v.z) / DEG;
    if (azimuth < 0) azimuth += 360;
    const elevation = Math.asin(Math.max(-1, Math.min(1, v.y / len))) / DEG;
    return { azimuth, elevation };
  }

  setObject(which, object) {
    const scene = this.scenes[which === 'distance' ? 'result' : which];
    const old = this.objects[which];
    if (old) {
      scene.remove(old);
      dispose(old);
    }
    this.objects[which] = object;
    if (object) scene.add(object);
    this.updateVisibility();
    this.requestRender();
  }

  setShowDistance(on) {
    this.showDistance = on;
    this.updateVisibility();
    this.requestRender();
  }

  updateVisibility() {
    const { result, distance } = this.objects;
    const useDistance = this.showDistance && distance;
    if (result) result.visible = !useDistance;
    if (distance) distance.visible = Boolean(useDistance);
  }

  setMode(mode) {
    this.mode = mode;
    this.requestRender();
  }

  requestRender() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => {
      this.pending = false;
      this.render();
    });
  }

  renderScene(scene, x, width, height) {
    const head = scene.userData.headLight;
    head.position.copy(this.camera.position);
    head.target.position.copy(this.controls.target);
    this.updateProjection({ x: width, y: height });
    this.renderer.setViewport(x, 0, width, height);
    this.renderer.setScissor(x, 0, width, height);
    this.renderer.render(scene, this.camera);
  }

  render() {
    const size = this.renderer.getSize(new THREE.Vector2());
    const w = size.x;
    const h = size.y;
    this.renderer.setScissorTest(true);
    if (this.mode === 'split') {
      const half = Math.floor(w / 2);
      this.renderScene(this.scenes.source, 0, half, h);
      this.renderScene(this.scenes.result, half, w - half, h);
    } else {
      this.renderScene(this.scenes[this.mode], 0, w, h);
    }
    this.renderer.setScissorTest(false);
  }
}
