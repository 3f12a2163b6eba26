// danceanyway viewer: one or more dances side by side, in lock step with their music.
//
// The page embeds everything: three.js (an import map of data: modules), the dances (the JSON of
// <script id="dance-data">) and the music (<audio id="music">). The audio clock drives the
// motion: the frame shown is floor(audio.currentTime * fps), so motion and music cannot drift.
// Without music a wall clock stands in. window.danceViewer is the page's API (tests use it).
// With the mannequin (DATA.figure), each dance brings its .glb (the package's glb export, or the
// file itself), which three.js's GLTFLoader plays: the figure shown is the character a user gets.
import * as THREE from "three";
import { OrbitControls } from "three/addons/OrbitControls.js";

const DATA = JSON.parse(document.getElementById("dance-data").textContent);
const SPACING = 1.6; // metres between dancers, side by side along x
const COLOURS = { left: 0x1f77b4, right: 0xd62728, centre: 0x555555 };

function decode(b64, n) {
  const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
  const out = new Float32Array(bytes.buffer);
  if (out.length !== n) throw new Error(`dance data: ${out.length} values, expected ${n}`);
  return out;
}

const dances = DATA.dances.map((d) => ({ ...d, joints: decode(d.joints, d.frames * 24 * 3) }));
const figures = DATA.figure === "mannequin" ? await Promise.all(dances.map(loadFigure)) : dances.map(() => null);

async function loadFigure(dance) {
  const { GLTFLoader } = await import("three/addons/loaders/GLTFLoader.js");
  const bytes = Uint8Array.from(atob(dance.glb), (c) => c.charCodeAt(0));
  const gltf = await new GLTFLoader().parseAsync(bytes.buffer, "");
  return gltf;
}
const duration = Math.max(...dances.map((d) => d.frames / d.fps));

// ---------------------------------------------------------------------------------- scene
const canvas = document.getElementById("stage");
const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
renderer.shadowMap.enabled = true;
renderer.shadowMap.type = THREE.PCFSoftShadowMap;
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xf4f1ea);
const camera = new THREE.PerspectiveCamera(40, 1, 0.05, 100);
const controls = new OrbitControls(camera, canvas);
const span = Math.max(1, dances.length) * SPACING;
camera.position.set(0.5 * span, 1.5, 1.7 + 0.9 * span);
controls.target.set(0, 0.9, 0);
controls.update();

scene.add(new THREE.HemisphereLight(0xffffff, 0x8d8d8d, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 2.2);
sun.position.set(2, 6, 3);
sun.castShadow = true;
sun.shadow.mapSize.set(2048, 2048);
Object.assign(sun.shadow.camera, { left: -span - 3, right: span + 3, top: 6, bottom: -6, near: 0.5, far: 20 });
scene.add(sun, sun.target);
const floor = new THREE.Mesh(new THREE.PlaneGeometry(60, 60), new THREE.MeshStandardMaterial({ color: 0xe6e1d6 }));
floor.rotation.x = -Math.PI / 2;
floor.receiveShadow = true;
scene.add(floor);
const grid = new THREE.GridHelper(60, 60, 0xb9b2a3, 0xcfc8b9);
grid.position.y = 0.001;
scene.add(grid);

function side(name) {
  return name.startsWith("left") ? "left" : name.startsWith("right") ? "right" : "centre";
}

class Dancer {
  constructor(dance, index, figure) {
    this.dance = dance;
    this.group = new THREE.Group();
    // side by side: each dancer's first pelvis position on its own spot of the line x = ..., z = 0
    this.group.position.set((index - (dances.length - 1) / 2) * SPACING - dance.joints[0], 0, -dance.joints[2]);
    scene.add(this.group);
    this.frame = -1;
    if (figure) { this.wear(figure); return; }
    const materials = Object.fromEntries(Object.entries(COLOURS).map(([k, c]) => [k, new THREE.MeshStandardMaterial({ color: c })]));
    const ball = new THREE.SphereGeometry(1, 12, 8);
    this.joints = DATA.joint_names.map((name) => {
      const m = new THREE.Mesh(ball, materials[side(name)]);
      m.scale.setScalar(name === "head" ? 0.09 : 0.03);
      m.castShadow = true;
      this.group.add(m);
      return m;
    });
    const stick = new THREE.CylinderGeometry(1, 1, 1, 8);
    stick.translate(0, 0.5, 0); // base at the parent, tip at the child
    this.bones = DATA.parents.map((parent, j) => {
      if (parent < 0) return null;
      const m = new THREE.Mesh(stick, materials[side(DATA.joint_names[j])]);
      m.castShadow = true;
      this.group.add(m);
      return m;
    });
  }

  // The mannequin: the .glb's scene, its skinned mesh's bones (SMPL order) and its animation.
  wear(gltf) {
    this.figure = gltf.scene;
    this.group.add(this.figure);
    let skinned = null;
    this.figure.traverse((o) => {
      if (o.isMesh) o.castShadow = true;
      if (o.isSkinnedMesh && !skinned) skinned = o;
    });
    this.figureBones = skinned.skeleton.bones;
    this.mixer = new THREE.AnimationMixer(this.figure);
    const action = this.mixer.clipAction(gltf.animations[0]);
    action.setLoop(THREE.LoopOnce, 1);
    action.clampWhenFinished = true;
    action.play();
    this.joints = this.figureBones.map(() => ({ position: new THREE.Vector3() }));
  }

  show(t) {
    const d = this.dance;
    const frame = Math.max(0, Math.min(d.frames - 1, Math.floor(t * d.fps + 1e-6)));
    if (this.mixer) {
      this.frame = frame;
      this.mixer.setTime(Math.min(t, d.frames / d.fps));
      this.group.updateMatrixWorld(true);
      this.figureBones.forEach((b, j) => this.group.worldToLocal(b.getWorldPosition(this.joints[j].position)));
      return;
    }
    if (frame === this.frame) return;
    this.frame = frame;
    const p = d.joints, base = frame * 72;
    this.joints.forEach((m, j) => m.position.set(p[base + 3 * j], p[base + 3 * j + 1], p[base + 3 * j + 2]));
    const up = new THREE.Vector3(0, 1, 0), dir = new THREE.Vector3();
    this.bones.forEach((m, j) => {
      if (!m) return;
      const a = this.joints[DATA.parents[j]].position, b = this.joints[j].position;
      dir.subVectors(b, a);
      const len = dir.length();
      m.position.copy(a);
      m.scale.set(0.018, Math.max(len, 1e-6), 0.018);
      m.quaternion.setFromUnitVectors(up, len > 1e-9 ? dir.divideScalar(len) : up);
    });
  }

  pelvis() {
    return this.joints[0].position.clone().add(this.group.position);
  }
}

const dancers = dances.map((d, i) => new Dancer(d, i, figures[i]));

// ---------------------------------------------------------------------------------- clock
const audio = document.getElementById("music");
const hasMusic = Boolean(audio && audio.getAttribute("src"));
const clock = { start: 0, offset: 0, running: false, rate: 1 };

function now() {
  if (hasMusic) return Math.min(audio.currentTime, duration);
  if (!clock.running) return clock.offset;
  const t = clock.offset + ((performance.now() - clock.start) / 1000) * clock.rate;
  if (t >= duration) { clock.running = false; clock.offset = duration; }
  return Math.min(t, duration);
}

function playing() { return hasMusic ? !audio.paused && !audio.ended : clock.running; }

async function play() {
  if (now() >= duration - 1e-3) seek(0);
  if (hasMusic) { await audio.play(); } else { clock.start = performance.now(); clock.running = true; }
  ui.toggle.textContent = "Pause";
}

function pause() {
  if (hasMusic) audio.pause(); else { clock.offset = now(); clock.running = false; }
  ui.toggle.textContent = "Play";
}

function seek(t) {
  t = Math.max(0, Math.min(duration, Number(t)));
  if (hasMusic) audio.currentTime = t; else { clock.offset = t; clock.start = performance.now(); }
  draw(t);
}

function setRate(rate) {
  clock.offset = now(); clock.start = performance.now(); clock.rate = rate;
  if (hasMusic) audio.playbackRate = rate;
}

// ---------------------------------------------------------------------------------- UI
const ui = {
  toggle: document.getElementById("toggle"),
  timeline: document.getElementById("timeline"),
  time: document.getElementById("time"),
  speed: document.getElementById("speed"),
  follow: document.getElementById("follow"),
  beats: document.getElementById("beats"),
};
ui.timeline.max = String(duration);
ui.toggle.addEventListener("click", () => (playing() ? pause() : play()));
ui.timeline.addEventListener("input", () => seek(ui.timeline.value));
ui.speed.addEventListener("change", () => setRate(Number(ui.speed.value)));
for (const b of DATA.beats) {
  if (b < 0 || b > duration) continue;
  const mark = document.createElement("span");
  mark.className = "beat";
  mark.style.left = `${(100 * b) / duration}%`;
  ui.beats.appendChild(mark);
}
if (hasMusic) audio.addEventListener("ended", () => { ui.toggle.textContent = "Play"; });
window.addEventListener("keydown", (e) => {
  if (e.target instanceof HTMLInputElement && e.target.type === "range" && e.code !== "Space") return;
  if (e.code === "Space") { e.preventDefault(); playing() ? pause() : play(); }
  else if (e.code === "ArrowLeft") { e.preventDefault(); seek(now() - 1); }
  else if (e.code === "ArrowRight") { e.preventDefault(); seek(now() + 1); }
});
document.getElementById("labels").innerHTML = dances
  .map((d) => `<span>${d.label.replace(/[<>&]/g, "")}</span>`).join("");

function resize() {
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== w || canvas.height !== h) {
    renderer.setSize(w, h, false);
    camera.aspect = w / Math.max(h, 1);
    camera.updateProjectionMatrix();
  }
}

const centre = new THREE.Vector3();
function draw(t) {
  dancers.forEach((d) => d.show(t));
  if (ui.follow.checked) {
    centre.set(0, 0, 0);
    dancers.forEach((d) => centre.add(d.pelvis()));
    centre.divideScalar(dancers.length).setY(0.9);
    const shift = centre.clone().sub(controls.target);
    controls.target.add(shift);
    camera.position.add(shift);
  }
  ui.time.textContent = `${t.toFixed(2)} / ${duration.toFixed(2)} s`;
  if (document.activeElement !== ui.timeline) ui.timeline.value = String(t);
  resize();
  controls.update();
  renderer.render(scene, camera);
}

function loop() {
  draw(now());
  if (!playing() && ui.toggle.textContent === "Pause") ui.toggle.textContent = "Play";
  requestAnimationFrame(loop);
}

window.danceViewer = {
  duration,
  dancers: dances.length,
  time: () => now(),
  playing,
  play,
  pause,
  seek,
  setRate,
  // the pose shown now: 24 joint positions of dancer i, as the page drew them (metres, y up)
  pose: (i = 0) => dancers[i].joints.map((m) => [m.position.x, m.position.y, m.position.z]),
  figure: DATA.figure,
  frame: (i = 0) => dancers[i].frame,
};
draw(0);
requestAnimationFrame(loop);
document.body.dataset.ready = "1";
