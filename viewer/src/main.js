// The viewer page: reads heads.json (written by `render --viewer` / `swap --viewer` beside this
// page), lists the exported heads, and shows the chosen face and hair Gaussians in 3D.
// State for people and tests: body[data-state] is loading, ready or error; window.ghViewer holds
// the time to the first frame and the counts shown.
import { fetchGaussianPly } from './ply.js';
import { SplatScene, homePose } from './scene.js';

const $ = (id) => document.getElementById(id);
const info = { firstFrameMs: null, frames: 0, shown: null, errors: [] };
window.ghViewer = info;

function setState(state) {
  document.body.dataset.state = state;
}

function showError(message) {
  info.errors.push(message);
  const box = $('error');
  box.hidden = false;
  box.textContent = info.errors.join('\n');
  $('count').textContent = 'Nothing shown: see the error.';
  setState('error');
}
window.addEventListener('error', (e) => showError(`Error: ${e.message}`));
window.addEventListener('unhandledrejection', (e) => showError(`Error: ${e.reason}`));

const fmt = (n) => n.toLocaleString('en-US');
const omegaText = (w) => Number(w).toFixed(2);

class Viewer {
  constructor(manifest) {
    this.manifest = manifest;
    this.heads = manifest.heads;
    this.meshes = new Map();  // url -> Promise<{mesh, count}>
    this.token = 0;
    this.scene = new SplatScene($('view'), (stable) => this.onFrame(stable));
    this.scene.setHome(homePose(manifest.camera));
    $('source').textContent = `${manifest.tool} of ${manifest.snapshot}`;
    this.buildLists();
    for (const id of ['face', 'hair']) $(id).addEventListener('change', () => this.pickPair());
    $('omega').addEventListener('change', () => this.update());
    for (const id of ['hide-hair', 'hide-face']) {
      $(id).addEventListener('change', () => this.applyVisibility());
    }
    $('home').addEventListener('click', () => {
      this.unsettle();
      this.scene.goHome();
    });
    // A new camera needs a new splat order: not ready until the frames drawn settle again.
    this.scene.controls.addEventListener('change', () => this.unsettle());
  }

  unsettle() {
    if (document.body.dataset.state !== 'error') setState('loading');
    this.scene.stableFrames = 0;
  }

  buildLists() {
    const list = $('heads');
    this.heads.forEach((head, i) => {
      const button = document.createElement('button');
      button.type = 'button';
      button.textContent = head.title;
      button.addEventListener('click', () => this.select(head.face_seed, head.hair_seed,
        head.omega));
      const item = document.createElement('li');
      item.appendChild(button);
      item.dataset.index = i;
      list.appendChild(item);
    });
    const unique = (key) => [...new Set(this.heads.map((h) => h[key]))].sort((a, b) => a - b);
    for (const [id, key] of [['face', 'face_seed'], ['hair', 'hair_seed']]) {
      for (const seed of unique(key)) $(id).add(new Option(`seed ${seed}`, seed));
    }
  }

  // Heads exported for exactly this face and hair seed.
  exact(face, hair) {
    return this.heads.filter((h) => h.face_seed === face && h.hair_seed === hair);
  }

  pickPair() {
    this.select(Number($('face').value), Number($('hair').value), Number($('omega').value));
  }

  select(face, hair, omega) {
    $('face').value = face;
    $('hair').value = hair;
    // Omega values: those exported for this pair, else those of the hair seed's heads.
    const pool = this.exact(face, hair).length ? this.exact(face, hair)
      : this.heads.filter((h) => h.hair_seed === hair);
    const omegas = [...new Set(pool.map((h) => h.omega))].sort((a, b) => a - b);
    const select = $('omega');
    select.replaceChildren(...omegas.map((w) => new Option(omegaText(w), w)));
    select.value = omegas.includes(omega) ? omega : omegas[omegas.length - 1];
    this.update();
  }

  // The face part and the hair part to show for the pickers' values.
  parts() {
    const face = Number($('face').value), hair = Number($('hair').value);
    const omega = Number($('omega').value);
    const exact = this.exact(face, hair).find((h) => h.omega === omega);
    if (exact) return { faceHead: exact, hairHead: exact, composed: false };
    const withFace = this.heads.filter((h) => h.face_seed === face);
    const faceHead = withFace.find((h) => h.hair_seed === face) || withFace[0];
    const withHair = this.heads.filter((h) => h.hair_seed === hair);
    const hairHead = withHair.find((h) => h.omega === omega && h.face_seed === hair) ||
      withHair.find((h) => h.omega === omega) || withHair[0];
    return { faceHead, hairHead, composed: true };
  }

  load(url) {
    if (!this.meshes.has(url)) {
      this.meshes.set(url, fetchGaussianPly(url).then(async (ply) => ({
        mesh: await this.scene.loadMesh(ply, url), count: ply.count })));
    }
    return this.meshes.get(url);
  }

  async update() {
    const token = ++this.token;
    const { faceHead, hairHead, composed } = this.parts();
    $('composed').hidden = !composed;
    for (const item of $('heads').children) {
      const head = this.heads[Number(item.dataset.index)];
      item.firstChild.setAttribute('aria-current', String(!composed && head === faceHead));
    }
    setState('loading');
    $('count').textContent = 'Loading...';
    let face, hair;
    try {
      [face, hair] = await Promise.all([this.load(faceHead.face), this.load(hairHead.hair)]);
    } catch (e) {
      if (token === this.token) showError(`Could not load a head: ${e.message}`);
      return;
    }
    if (token !== this.token) return;
    this.current = { face, hair, faceHead, hairHead };
    this.scene.show([face.mesh, hair.mesh]);
    this.applyVisibility();
  }

  applyVisibility() {
    if (!this.current) return;
    const { face, hair } = this.current;
    face.mesh.visible = !$('hide-face').checked;
    hair.mesh.visible = !$('hide-hair').checked;
    const shown = (face.mesh.visible ? face.count : 0) + (hair.mesh.visible ? hair.count : 0);
    const part = (name, p) => `${name} ${p.mesh.visible ? fmt(p.count) : 'hidden'}`;
    $('count').textContent = `${fmt(shown)} Gaussians shown (${part('face', face)}, ` +
      `${part('hair', hair)})`;
    info.shown = { total: shown, face: face.mesh.visible ? face.count : 0,
      hair: hair.mesh.visible ? hair.count : 0 };
    this.unsettle();
    this.scene.requestFrame();
  }

  onFrame(stable) {
    info.frames += 1;
    if (!this.current || document.body.dataset.state === 'error') return;
    if (info.firstFrameMs === null) {
      info.firstFrameMs = Math.round(performance.now());
      $('status').textContent = `First frame ${info.firstFrameMs} ms after opening the page.`;
    }
    if (stable >= 2) setState('ready');
  }
}

async function start() {
  let manifest;
  try {
    const response = await fetch('heads.json', { cache: 'no-store' });
    if (!response.ok) throw new Error(`HTTP ${response.status} ${response.statusText}`);
    manifest = await response.json();
  } catch (e) {
    showError(`Could not read heads.json beside this page: ${e.message}`);
    return;
  }
  if (manifest.format !== '3dgh.viewer_heads' || !Array.isArray(manifest.heads) ||
      manifest.heads.length === 0) {
    showError('heads.json lists no heads (format 3dgh.viewer_heads expected)');
    return;
  }
  const viewer = new Viewer(manifest);
  const first = manifest.heads[0];
  viewer.select(first.face_seed, first.hair_seed, first.omega);
}

start();
