// Plays glTF / VRM files with three.js's GLTFLoader and @pixiv/three-vrm(-animation), and reports
// world positions, for tests/test_character.py. Nothing here is the package's code.
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { VRMLoaderPlugin } from "@pixiv/three-vrm";
import { VRMAnimationLoaderPlugin, createVRMAnimationClip } from "@pixiv/three-vrm-animation";

function loader() {
  const l = new GLTFLoader();
  l.register((parser) => new VRMLoaderPlugin(parser));
  l.register((parser) => new VRMAnimationLoaderPlugin(parser));
  return l;
}

function worldOf(object) {
  const v = new THREE.Vector3();
  object.getWorldPosition(v);
  return [v.x, v.y, v.z];
}

// A .glb's animation (by name, or the first) at each time: {time: {node name: [x, y, z]}}.
async function playGltf(url, animation, times) {
  const gltf = await loader().loadAsync(url);
  const clip = animation ? gltf.animations.find((a) => a.name === animation) : gltf.animations[0];
  const mixer = new THREE.AnimationMixer(gltf.scene);
  mixer.clipAction(clip).play();
  let skinned = 0;
  gltf.scene.traverse((o) => { if (o.isSkinnedMesh) skinned += 1; });
  const out = { skinned, animations: gltf.animations.map((a) => a.name), frames: [] };
  for (const t of times) {
    mixer.setTime(t);
    gltf.scene.updateMatrixWorld(true);
    const pos = {};
    gltf.scene.traverse((o) => { if (o.name) pos[o.name] = worldOf(o); });
    out.frames.push(pos);
  }
  return out;
}

// A VRM 1.0 avatar dancing a .vrma: {time: {humanoid bone: [x, y, z]}} of the avatar's raw bones.
async function playVrm(avatarUrl, vrmaUrl, times) {
  const vrm = (await loader().loadAsync(avatarUrl)).userData.vrm;
  const vrma = (await loader().loadAsync(vrmaUrl)).userData.vrmAnimations[0];
  const clip = createVRMAnimationClip(vrma, vrm);
  const mixer = new THREE.AnimationMixer(vrm.scene);
  mixer.clipAction(clip).play();
  const bones = Object.keys(vrm.humanoid.humanBones);
  const out = { bones, hipsRest: vrm.humanoid.normalizedRestPose.hips.position, frames: [] };
  for (const t of times) {
    mixer.setTime(t);
    vrm.update(0);
    vrm.scene.updateMatrixWorld(true);
    const pos = {};
    for (const b of bones) {
      const node = vrm.humanoid.getRawBoneNode(b);
      if (node) pos[b] = worldOf(node);
    }
    out.frames.push(pos);
  }
  return out;
}

window.harness = { playGltf, playVrm };
document.body.dataset.ready = "1";
