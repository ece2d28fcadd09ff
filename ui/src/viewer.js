// The 3D viewer: the input as uploaded and the result as the overlay GLB (one primitive per
// face kind: original, stitch, hole, flipped, intersection), side by side or one at a time,
// orbit / pan / zoom, each kind shown or hidden, and an x-ray mode that makes the original
// surface translucent so that additions behind it show. Z is up, as on a print bed.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { ThreeMFLoader } from 'three/addons/loaders/3MFLoader.js';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OBJLoader } from 'three/addons/loaders/OBJLoader.js';
import { PLYLoader } from 'three/addons/loaders/PLYLoader.js';
import { STLLoader } from 'three/addons/loaders/STLLoader.js';
import { LineMaterial } from 'three/addons/lines/LineMaterial.js';
import { LineSegments2 } from 'three/addons/lines/LineSegments2.js';
import { LineSegmentsGeometry } from 'three/addons/lines/LineSegmentsGeometry.js';

const INPUT_COLOUR = 0x9aa3ad;
const ORIGINAL = 'original';
const OUTLINE_PX = 2.5;
const VIEW_AZIMUTH = 0.61; // radians from the front (−y) towards +x, as the preview's camera (35°)
const VIEW_ELEVATION = 0.44; // above the bed (25°) // the outline of added regions: a stitch across a thin crack is a sliver

/** Segment end points (x, y, z, x, y, z, …) of the edges that only one triangle of `geometry` uses. */
function outline(geometry) {
  const index = geometry.index?.array;
  const pos = geometry.attributes.position;
  if (!index) return [];
  const n = pos.count;
  const uses = new Map();
  for (let i = 0; i < index.length; i += 3) {
    for (let k = 0; k < 3; k++) {
      const a = index[i + k];
      const b = index[i + ((k + 1) % 3)];
      const key = a < b ? a * n + b : b * n + a;
      uses.set(key, (uses.get(key) || 0) + 1);
    }
  }
  const out = [];
  for (const [key, count] of uses) {
    if (count !== 1) continue;
    const a = Math.floor(key / n);
    const b = key - a * n;
    out.push(pos.getX(a), pos.getY(a), pos.getZ(a), pos.getX(b), pos.getY(b), pos.getZ(b));
  }
  return out;
}

export function webglAvailable() {
  try {
    const canvas = document.createElement('canvas');
    return !!(canvas.getContext('webgl2') || canvas.getContext('webgl'));
  } catch {
    return false;
  }
}

export class Viewer {
  constructor(container) {
    this.container = container;
    this.renderer = new THREE.WebGLRenderer({ antialias: true, alpha: true });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    this.renderer.domElement.id = 'viewer-canvas';
    container.append(this.renderer.domElement);

    this.scene = new THREE.Scene();
    this.camera = new THREE.PerspectiveCamera(35, 1, 0.01, 1000);
    this.camera.up.set(0, 0, 1);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x3a3f44, 1.6));
    const key = new THREE.DirectionalLight(0xffffff, 2.2);
    key.position.set(-1, 1.5, 2); // above-left of the camera, which carries it
    this.camera.add(key);
    this.scene.add(this.camera);

    this.input = new THREE.Group();
    this.result = new THREE.Group();
    this.input.name = 'input';
    this.result.name = 'result';
    this.scene.add(this.input, this.result);
    this.kindMeshes = new Map(); // kind -> [mesh, and the outline of its region]
    this.lineMaterials = [];
    this.mode = 'both';
    this.xray = false;

    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.addEventListener('change', () => this.render());
    this.resize = new ResizeObserver(() => this.fit());
    this.resize.observe(container);
    this.fit();
  }

  /** The uploaded mesh: an ArrayBuffer in `format` (stl, 3mf, obj, ply). */
  setInput(buffer, format) {
    const material = new THREE.MeshStandardMaterial({ color: INPUT_COLOUR, flatShading: true, side: THREE.DoubleSide, roughness: 0.85 });
    const geometries = [];
    if (format === 'stl') geometries.push(new STLLoader().parse(buffer));
    else if (format === 'ply') geometries.push(new PLYLoader().parse(buffer));
    else {
      const group = format === '3mf' ? new ThreeMFLoader().parse(buffer) : new OBJLoader().parse(new TextDecoder().decode(buffer));
      group.updateMatrixWorld(true);
      group.traverse((o) => o.isMesh && geometries.push(o.geometry.clone().applyMatrix4(o.matrixWorld)));
    }
    this.input.clear();
    for (const g of geometries) {
      const flat = g.index ? g.toNonIndexed() : g;
      flat.deleteAttribute('normal');
      flat.computeVertexNormals();
      this.input.add(new THREE.Mesh(flat, material));
    }
    this.layout();
  }

  /** The overlay GLB: its node names are the face kinds, its materials their colours. */
  async setResult(buffer) {
    const gltf = await new GLTFLoader().parseAsync(buffer, '');
    this.result.clear();
    this.kindMeshes.clear();
    this.lineMaterials = [];
    gltf.scene.updateMatrixWorld(true);
    const meshes = [];
    gltf.scene.traverse((o) => o.isMesh && meshes.push(o));
    for (const mesh of meshes) {
      const kind = mesh.name || mesh.parent?.name || ORIGINAL;
      const colour = mesh.material?.color?.clone() ?? new THREE.Color(0xb2b2b2);
      const added = kind !== ORIGINAL;
      mesh.material = new THREE.MeshStandardMaterial({
        color: colour,
        flatShading: true,
        roughness: 0.8,
        side: added ? THREE.DoubleSide : THREE.FrontSide,
        emissive: added ? colour.clone().multiplyScalar(0.35) : new THREE.Color(0),
        // the input surface a little behind, so that additions and their outlines draw over it
        polygonOffset: true,
        polygonOffsetFactor: added ? -1 : 1,
        polygonOffsetUnits: added ? -1 : 1,
      });
      mesh.renderOrder = added ? 1 : 0;
      mesh.userData.kind = kind;
      mesh.applyMatrix4(mesh.parent.matrixWorld);
      this.result.add(mesh);
      if (!this.kindMeshes.has(kind)) this.kindMeshes.set(kind, []);
      this.kindMeshes.get(kind).push(mesh);
      if (added) {
        const segments = outline(mesh.geometry);
        if (segments.length) {
          const material = new LineMaterial({ color: colour, linewidth: OUTLINE_PX, worldUnits: false });
          const line = new LineSegments2(new LineSegmentsGeometry().setPositions(segments), material);
          line.applyMatrix4(mesh.matrix);
          line.renderOrder = 2;
          line.userData.kind = kind;
          this.result.add(line);
          this.kindMeshes.get(kind).push(line);
          this.lineMaterials.push(material);
        }
      }
    }
    this.fit();
    this.setXray(this.xray);
    this.layout();
  }

  /** [{ kind, colour (#rrggbb), faces }] of the result, original first. */
  kinds() {
    return [...this.kindMeshes.entries()].map(([kind, meshes]) => ({
      kind,
      colour: `#${meshes[0].material.color.getHexString(THREE.SRGBColorSpace)}`,
      faces: meshes.filter((m) => m.isMesh && !m.isLineSegments2).reduce((n, m) => n + (m.geometry.index ? m.geometry.index.count : m.geometry.attributes.position.count) / 3, 0),
    }));
  }

  setKindVisible(kind, visible) {
    for (const mesh of this.kindMeshes.get(kind) || []) mesh.visible = visible;
    this.render();
  }

  setXray(on) {
    this.xray = on;
    for (const mesh of this.kindMeshes.get(ORIGINAL) || []) {
      Object.assign(mesh.material, { transparent: on, opacity: on ? 0.22 : 1, depthWrite: !on });
      mesh.material.needsUpdate = true;
    }
    for (const [kind, meshes] of this.kindMeshes) {
      if (kind === ORIGINAL) continue;
      for (const m of meshes) {
        m.material.depthTest = !on; // seen through everything in x-ray
        m.material.needsUpdate = true;
      }
    }
    this.render();
  }

  /** 'both' (input left, result right), 'input' or 'result'. */
  setMode(mode) {
    this.mode = mode;
    this.layout();
  }

  layout() {
    const both = this.mode === 'both' && this.input.children.length && this.result.children.length;
    this.input.visible = this.mode !== 'result';
    this.result.visible = this.mode !== 'input';
    this.input.position.set(0, 0, 0);
    this.result.position.set(0, 0, 0);
    if (both) {
      // side by side across the line of sight, so both are seen at the same distance
      const sphere = new THREE.Box3().setFromObject(this.result).getBoundingSphere(new THREE.Sphere());
      const across = new THREE.Vector3(Math.cos(VIEW_AZIMUTH), Math.sin(VIEW_AZIMUTH), 0);
      const gap = sphere.radius * 2.1 || 1;
      this.input.position.copy(across).multiplyScalar(-gap / 2);
      this.result.position.copy(across).multiplyScalar(gap / 2);
    }
    this.frame();
  }

  /** Point the camera at what is shown, from the front-right and above (the preview's view), as close as fits. */
  frame() {
    // each shown group as its bounding sphere: tighter than one box around both when they stand side by side
    const spheres = [this.input, this.result]
      .filter((g) => g.visible && g.children.length)
      .map((g) => new THREE.Box3().setFromObject(g).getBoundingSphere(new THREE.Sphere()));
    if (!spheres.length) return this.render();
    const centre = spheres.reduce((c, s) => c.add(s.center), new THREE.Vector3()).divideScalar(spheres.length);
    const toCamera = new THREE.Vector3(Math.sin(VIEW_AZIMUTH), -Math.cos(VIEW_AZIMUTH), Math.tan(VIEW_ELEVATION)).normalize();
    const right = new THREE.Vector3().crossVectors(toCamera, new THREE.Vector3(0, 0, 1)).negate().normalize();
    const up = new THREE.Vector3().crossVectors(right, toCamera).negate().normalize();
    let halfW = 0;
    let halfH = 0;
    let halfD = 0;
    for (const s of spheres) {
      const p = s.center.clone().sub(centre);
      halfW = Math.max(halfW, Math.abs(p.dot(right)) + s.radius);
      halfH = Math.max(halfH, Math.abs(p.dot(up)) + s.radius);
      halfD = Math.max(halfD, Math.abs(p.dot(toCamera)) + s.radius);
    }
    const vfov = THREE.MathUtils.degToRad(this.camera.fov);
    const hfov = 2 * Math.atan(Math.tan(vfov / 2) * this.camera.aspect);
    const distance = Math.max(halfW / Math.tan(hfov / 2), halfH / Math.tan(vfov / 2), 1e-6) * 1.1 + halfD * 0.5;
    this.camera.near = Math.max(distance - halfD * 4, distance / 1000);
    this.camera.far = distance + halfD * 4 + 1;
    this.camera.position.copy(centre).addScaledVector(toCamera, distance);
    this.camera.updateProjectionMatrix();
    this.controls.target.copy(centre);
    this.controls.update();
    this.render();
  }

  fit() {
    const { clientWidth: w, clientHeight: h } = this.container;
    if (!w || !h) return;
    this.renderer.setSize(w, h, false);
    for (const m of this.lineMaterials) m.resolution.set(w, h);
    const reframe = Math.abs(this.camera.aspect - w / h) > 1e-3;
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    if (reframe) this.frame();
    else this.render();
  }

  render() {
    this.renderer.render(this.scene, this.camera);
    this.container.dataset.rendered = String((Number(this.container.dataset.rendered) || 0) + 1);
  }

  dispose() {
    this.resize.disconnect();
    this.controls.dispose();
    this.scene.traverse((o) => {
      o.geometry?.dispose();
      o.material?.dispose?.();
    });
    this.renderer.dispose();
    this.renderer.domElement.remove();
  }
}
