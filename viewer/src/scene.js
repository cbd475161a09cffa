// The three.js scene, the Spark splat renderer and the camera. Frames are drawn on demand (camera
// moves, a new head, a finished splat sort), not in a loop: software WebGL stays cheap.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { SparkRenderer, SplatMesh } from '@sparkjsdev/spark';

// Our camera label (conventions.md): world_from_cam row-major 4x4 in the OpenCV convention (x
// right, y down, z forward), intrinsics normalised by the image size. three.js cameras look down
// their -z with +y up, so their axes are (x, -y, -z) of the OpenCV camera.
export function homePose(label) {
  const m = label.world_from_cam;
  const col = (j) => new THREE.Vector3(m[j], m[4 + j], m[8 + j]);
  const position = new THREE.Vector3(m[3], m[7], m[11]);
  const basis = new THREE.Matrix4().makeBasis(col(0), col(1).negate(), col(2).negate());
  const quaternion = new THREE.Quaternion().setFromRotationMatrix(basis);
  const pivot = new THREE.Vector3(...label.pivot);
  const [fx, fy, cx, cy] = [label.intrinsics[0], label.intrinsics[4], label.intrinsics[2],
    label.intrinsics[5]];
  if (Math.abs(fx - fy) > 1e-6 || Math.abs(cx - 0.5) > 1e-6 || Math.abs(cy - 0.5) > 1e-6) {
    throw new Error('the home camera needs fx = fy and a centred principal point');
  }
  // fy is the focal length over the image height: the vertical field of view follows.
  const fovDeg = THREE.MathUtils.radToDeg(2 * Math.atan(0.5 / fy));
  return { position, quaternion, pivot, fovDeg };
}

export class SplatScene {
  constructor(canvas, onFrame) {
    this.canvas = canvas;
    this.onFrame = onFrame;
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: false,
      preserveDrawingBuffer: true });
    this.renderer.setClearColor(0xffffff, 1);  // our renders' white background
    this.scene = new THREE.Scene();
    this.camera = new THREE.PerspectiveCamera(30, 1, 0.01, 100);
    // Rendering as the original 3DGS rasteriser (and ours) does: 0.3 px^2 low-pass added to every
    // 2D covariance without opacity compensation, depth-sorted, cut at alpha 1/255.
    this.spark = new SparkRenderer({
      renderer: this.renderer,
      onDirty: () => this.requestFrame(),
      preBlurAmount: 0.3,
      blurAmount: 0.0,
      maxStdDev: Math.sqrt(2 * Math.log(255)),
      minAlpha: 1 / 255,
      sortRadial: false,
    });
    this.scene.add(this.spark);
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.addEventListener('change', () => this.requestFrame());
    this.pending = false;
    this.stableFrames = 0;
    new ResizeObserver(() => this.resize()).observe(canvas.parentElement);
    this.resize();
  }

  setHome(pose) {
    this.home = pose;
    this.goHome();
  }

  goHome() {
    const p = this.home;
    this.camera.fov = p.fovDeg;
    this.camera.position.copy(p.position);
    this.camera.quaternion.copy(p.quaternion);
    this.camera.up.set(0, 1, 0);  // world +y up
    this.controls.target.copy(p.pivot);
    this.camera.updateProjectionMatrix();
    this.controls.update();
    this.requestFrame();
  }

  resize() {
    const parent = this.canvas.parentElement;
    const w = Math.max(1, parent.clientWidth);
    const h = Math.max(1, parent.clientHeight);
    this.renderer.setPixelRatio(window.devicePixelRatio);
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.requestFrame();
  }

  // A SplatMesh from checked .ply bytes (exact float encoding, no 8-bit packing of the scales).
  async loadMesh(ply, url) {
    const mesh = new SplatMesh({ fileBytes: ply.bytes, fileType: 'ply', fileName: url,
      extSplats: true });
    await mesh.initialized;
    return mesh;
  }

  show(meshes) {
    for (const child of [...this.scene.children]) {
      if (child instanceof SplatMesh) this.scene.remove(child);
    }
    for (const mesh of meshes) this.scene.add(mesh);
    this.stableFrames = 0;
    this.requestFrame();
  }

  requestFrame() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => {
      this.pending = false;
      this.controls.update();
      this.renderer.render(this.scene, this.camera);
      // Settled once the splat order matches the camera of the frame drawn (the sort is async).
      const settled = !this.spark.sorting && !this.spark.sortDirty;
      this.stableFrames = settled ? this.stableFrames + 1 : 0;
      if (this.onFrame) this.onFrame(this.stableFrames);
      if (this.stableFrames < 2) setTimeout(() => this.requestFrame(), 16);
    });
  }
}
