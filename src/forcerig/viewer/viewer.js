// forcerig's rig viewer: the mesh, its skeleton drawn over it, the skin weights of the clicked
// joint as a heat map, the animations (one picked from a list) and a slider per selected joint
// that bends it.
// three.js (FORCERIG_THREE, bundled into the page) skins the mesh on the GPU by linear blend
// skinning as the glTF file defines it; skinnedPositions() computes the same on the CPU.
// Everything is inside the page: the .glb is the base64 text of #forcerig-glb.
(function () {
  'use strict';
  const T = window.FORCERIG_THREE;
  const summary = JSON.parse(document.getElementById('forcerig-summary').textContent);
  const api = { ready: false, error: null };
  window.forcerigViewer = api;

  const PICK_PIXELS = 14;
  const JOINT_COLOUR = new T.Color(0xd62728);
  const HOVER_COLOUR = new T.Color(0xff9f1c);
  const SELECTED_COLOUR = new T.Color(0xffd400);
  const AXES = ['bend', 'side', 'twist'];

  function decodeBase64(text) {
    const binary = atob(text.replace(/\s+/g, ''));
    const bytes = new Uint8Array(binary.length);
    for (let i = 0; i < binary.length; i++) bytes[i] = binary.charCodeAt(i);
    return bytes;
  }

  function element(tag, attributes, text) {
    const node = document.createElement(tag);
    Object.entries(attributes || {}).forEach(([k, v]) => node.setAttribute(k, v));
    if (text !== undefined) node.textContent = text;
    return node;
  }

  function fail(message) {
    api.error = String(message);
    const box = document.getElementById('error');
    box.textContent = 'forcerig viewer: ' + message;
    box.style.display = 'block';
    console.error('forcerig viewer: ' + message);
  }

  // ---- renderer, camera, lights -------------------------------------------------------------
  const container = document.getElementById('view');
  const renderer = new T.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
  renderer.setSize(container.clientWidth, container.clientHeight);
  renderer.outputColorSpace = T.SRGBColorSpace;
  container.appendChild(renderer.domElement);
  const scene = new T.Scene();
  scene.background = new T.Color(0xeef0f4);
  const camera = new T.PerspectiveCamera(35, container.clientWidth / container.clientHeight, 0.01, 100);
  scene.add(camera);
  scene.add(new T.HemisphereLight(0xffffff, 0x8a8f99, 1.6));
  const key = new T.DirectionalLight(0xffffff, 1.8);
  key.position.set(-0.5, 1.0, 1.2);
  camera.add(key);  // the light follows the view, so the side one looks at is lit
  const controls = new T.OrbitControls(camera, renderer.domElement);
  controls.enableDamping = false;

  window.addEventListener('resize', () => {
    renderer.setSize(container.clientWidth, container.clientHeight);
    camera.aspect = container.clientWidth / container.clientHeight;
    camera.updateProjectionMatrix();
  });

  // ---- state ---------------------------------------------------------------------------------
  let model = null;          // gltf.scene
  let skinned = null;        // the SkinnedMesh
  let bones = [];            // THREE.Bone per joint, in the skin's joint order
  let parents = [];
  let restQuaternions = [];
  let localAxes = [];        // per joint: {bend, side, twist} unit axes in the bone's own frame
  const worldAxes = [];      // the same in the bind pose's world frame
  let mixer = null;
  let action = null;
  let playing = true;
  let selected = [];
  let hovered = -1;
  const bends = new Map();   // joint -> {degrees, axis}
  let overlay = null;
  let heat = null;           // {material, colour attribute}
  let original = null;       // {material, colour attribute or undefined}
  let lastTime = null;

  function jointName(j) {
    return (summary.joint_names && summary.joint_names[j]) || bones[j].name || ('joint ' + j);
  }

  // ---- summary panel -------------------------------------------------------------------------
  function showSummary(gltf) {
    const panel = document.getElementById('summary');
    panel.appendChild(element('h1', {}, summary.title));
    const table = element('table');
    const clip = gltf.animations[0];
    const count = gltf.animations.length;
    const rows = [
      ['joints', summary.joints], ['bones', summary.bones], ['limb ends', summary.limb_ends],
      ['vertices', summary.vertices], ['triangles', summary.triangles],
      ['binding', summary.binding], ['joints per vertex', summary.joints_per_vertex],
      ['animation', count > 1 ? `${count} (pick one on the right)` : clip ? `${clip.name || 'animation'}` +
        (Number.isFinite(clip.duration) ? ` (${clip.duration.toFixed(1)} s)` : '') : 'none'],
      ['made by', summary.generator],
    ];
    rows.forEach(([label, value]) => {
      if (value === null || value === undefined || value === '') return;
      const tr = element('tr');
      tr.appendChild(element('td', {}, label));
      tr.appendChild(element('td', {}, String(value)));
      table.appendChild(tr);
    });
    panel.appendChild(table);
    if (summary.options) {
      const details = element('details');
      details.appendChild(element('summary', {}, 'options that made it'));
      details.appendChild(element('pre', {}, JSON.stringify(summary.options, null, 1)));
      panel.appendChild(details);
    }
    if (summary.note) panel.appendChild(element('div', { class: 'hint' }, summary.note));
  }

  // ---- skeleton overlay ----------------------------------------------------------------------
  function makeOverlay(radius) {
    const n = bones.length;
    const nBones = parents.filter((p) => p >= 0).length;
    const lineGeometry = new T.BufferGeometry();
    lineGeometry.setAttribute('position', new T.BufferAttribute(new Float32Array(nBones * 6), 3));
    const lines = new T.LineSegments(lineGeometry, new T.LineBasicMaterial({
      color: 0xd62728, depthTest: false, depthWrite: false, transparent: true, opacity: 0.95 }));
    lines.renderOrder = 10;
    lines.frustumCulled = false;
    const sphere = new T.SphereGeometry(radius, 12, 8);
    const joints = new T.InstancedMesh(sphere, new T.MeshBasicMaterial({
      depthTest: false, depthWrite: false, transparent: true }), n);
    joints.renderOrder = 11;
    joints.frustumCulled = false;
    for (let j = 0; j < n; j++) joints.setColorAt(j, JOINT_COLOUR);
    scene.add(lines, joints);
    return { lines, joints, world: Array.from({ length: n }, () => new T.Vector3()) };
  }

  const scratch = new T.Matrix4();
  function updateOverlay() {
    const { lines, joints, world } = overlay;
    bones.forEach((bone, j) => bone.getWorldPosition(world[j]));
    const line = lines.geometry.attributes.position;
    let k = 0;
    parents.forEach((p, j) => {
      if (p < 0) return;
      line.setXYZ(k++, world[p].x, world[p].y, world[p].z);
      line.setXYZ(k++, world[j].x, world[j].y, world[j].z);
    });
    line.needsUpdate = true;
    world.forEach((w, j) => {
      scratch.makeTranslation(w.x, w.y, w.z);
      joints.setMatrixAt(j, scratch);
      const colour = selected.includes(j) ? SELECTED_COLOUR : (j === hovered ? HOVER_COLOUR : JOINT_COLOUR);
      joints.setColorAt(j, colour);
    });
    joints.instanceMatrix.needsUpdate = true;
    joints.instanceColor.needsUpdate = true;
  }

  // ---- skin-weight heat map ------------------------------------------------------------------
  const ramp = summary.ramp.map((c) => new T.Color().setRGB(c[0], c[1], c[2], T.SRGBColorSpace));
  function rampColour(w, out) {
    const x = Math.min(Math.max(w, 0), 1) * (ramp.length - 1);
    const i = Math.min(Math.floor(x), ramp.length - 2);
    return out.copy(ramp[i]).lerp(ramp[i + 1], x - i);
  }

  function jointWeights(j) {
    const geometry = skinned.geometry;
    const index = geometry.attributes.skinIndex;
    const weight = geometry.attributes.skinWeight;
    const out = new Float32Array(index.count);
    for (let v = 0; v < index.count; v++) {
      let w = 0;
      for (let s = 0; s < index.itemSize; s++) {
        if (index.getComponent(v, s) === j) w += weight.getComponent(v, s);
      }
      out[v] = w;
    }
    return out;
  }

  function showWeights(j) {
    const geometry = skinned.geometry;
    if (j < 0) {
      skinned.material = original.material;
      if (original.colour) geometry.setAttribute('color', original.colour);
      else geometry.deleteAttribute('color');
      document.getElementById('legend').style.display = 'none';
      return;
    }
    const weights = jointWeights(j);
    const colour = new T.Color();
    for (let v = 0; v < weights.length; v++) {
      rampColour(weights[v], colour);
      heat.colour.setXYZ(v, colour.r, colour.g, colour.b);
    }
    heat.colour.needsUpdate = true;
    geometry.setAttribute('color', heat.colour);
    skinned.material = heat.material;
    document.getElementById('legend-joint').textContent = jointName(j);
    document.getElementById('legend').style.display = 'block';
  }

  // ---- selection and sliders -----------------------------------------------------------------
  function selectJoint(j, add) {
    j = (j === null || j === undefined) ? -1 : Number(j);
    if (j >= bones.length) throw new RangeError(`no joint ${j}: the rig has ${bones.length}`);
    if (j < 0) {
      selected = [];
    } else if (add) {
      selected = selected.filter((k) => k !== j);
      selected.push(j);
    } else {
      selected = [j];
    }
    showWeights(selected.length ? selected[selected.length - 1] : -1);
    buildSliders();
  }

  function buildSliders() {
    const box = document.getElementById('sliders');
    box.textContent = '';
    selected.forEach((j) => {
      const state = bends.get(j) || { degrees: 0, axis: 'bend' };
      bends.set(j, state);
      const row = element('div', { class: 'joint', 'data-joint': j });
      const head = element('div');
      head.appendChild(element('span', { class: 'name' }, jointName(j)));
      const value = element('span', {}, ` ${state.degrees}\u00b0 `);
      head.appendChild(value);
      const axis = element('select', { 'aria-label': 'axis of ' + jointName(j) });
      AXES.forEach((a) => {
        const option = element('option', { value: a }, a);
        if (a === state.axis) option.selected = true;
        axis.appendChild(option);
      });
      axis.addEventListener('change', () => { state.axis = axis.value; });
      head.appendChild(axis);
      const slider = element('input', { type: 'range', min: -90, max: 90, step: 1,
                                         value: state.degrees, 'aria-label': 'bend ' + jointName(j) });
      slider.addEventListener('input', () => {
        state.degrees = Number(slider.value);
        value.textContent = ` ${state.degrees}\u00b0 `;
      });
      row.appendChild(head);
      row.appendChild(slider);
      box.appendChild(row);
    });
  }

  function setPlaying(on) {
    playing = Boolean(on);
    document.getElementById('play').textContent = playing ? 'Pause' : 'Play';
  }
  document.getElementById('play').addEventListener('click', () => setPlaying(!playing));
  window.addEventListener('keydown', (e) => {
    if (e.key === ' ' && e.target === document.body && action) {
      e.preventDefault();
      setPlaying(!playing);
    }
  });

  // ---- posing: rest pose, the demo animation, then the sliders' bends ------------------------
  const turn = new T.Quaternion();
  // three's mixer writes a bone only when its value changed since it last wrote it, so the
  // bends are put on a copy of the animated rotations (`animated`), never left in the bone for
  // the mixer to keep: a paused clip stays posed where it is, bent or not.
  let animated = [];
  function pose(dt) {
    bones.forEach((bone, j) => bone.quaternion.copy(animated[j]));
    if (mixer) mixer.update(playing ? dt : 0);
    bones.forEach((bone, j) => animated[j].copy(bone.quaternion));
    bends.forEach((state, j) => {
      if (!state.degrees) return;
      turn.setFromAxisAngle(localAxes[j][state.axis], T.MathUtils.degToRad(state.degrees));
      bones[j].quaternion.multiply(turn);
    });
    model.updateMatrixWorld(true);
  }

  function frame() {
    const now = performance.now() / 1000;
    const dt = lastTime === null ? 0 : Math.min(now - lastTime, 0.1);
    lastTime = now;
    pose(dt);
    updateOverlay();
    if (action) document.getElementById('clock').textContent = ` ${action.time.toFixed(1)} s`;
    controls.update();
    renderer.render(scene, camera);
  }

  // ---- picking joints on screen --------------------------------------------------------------
  const projected = new T.Vector3();
  function screenPosition(j) {
    const rect = renderer.domElement.getBoundingClientRect();
    projected.copy(overlay.world[j]).project(camera);
    return { x: rect.left + (projected.x + 1) / 2 * rect.width,
             y: rect.top + (1 - projected.y) / 2 * rect.height };
  }

  function nearestJoint(x, y) {
    let best = -1;
    let bestDistance = PICK_PIXELS;
    for (let j = 0; j < bones.length; j++) {
      const p = screenPosition(j);
      const d = Math.hypot(p.x - x, p.y - y);
      if (d < bestDistance) { best = j; bestDistance = d; }
    }
    return best;
  }

  const tip = document.getElementById('tip');
  let pressed = null;
  renderer.domElement.addEventListener('pointerdown', (e) => { pressed = { x: e.clientX, y: e.clientY }; });
  renderer.domElement.addEventListener('pointerup', (e) => {
    if (!pressed || !overlay) return;
    const moved = Math.hypot(e.clientX - pressed.x, e.clientY - pressed.y);
    pressed = null;
    if (moved > 4) return;  // a drag orbits the camera
    const j = nearestJoint(e.clientX, e.clientY);
    if (j >= 0) selectJoint(j, e.shiftKey);
    else if (!e.shiftKey) selectJoint(-1);
  });
  renderer.domElement.addEventListener('pointermove', (e) => {
    if (!overlay) return;
    hovered = nearestJoint(e.clientX, e.clientY);
    if (hovered >= 0) {
      tip.textContent = jointName(hovered);
      tip.style.left = (e.clientX + 12) + 'px';
      tip.style.top = (e.clientY + 10) + 'px';
      tip.style.display = 'block';
      renderer.domElement.style.cursor = 'pointer';
    } else {
      tip.style.display = 'none';
      renderer.domElement.style.cursor = '';
    }
  });

  // ---- loading -------------------------------------------------------------------------------
  function perpendicular(direction) {
    // The world axis least along the direction, crossed with it (as forcerig's demo bends).
    const d = direction.clone().normalize();
    const a = [Math.abs(d.x), Math.abs(d.y), Math.abs(d.z)];
    const k = a.indexOf(Math.min(...a));
    const reference = new T.Vector3(k === 0 ? 1 : 0, k === 1 ? 1 : 0, k === 2 ? 1 : 0);
    return reference.cross(d).normalize();
  }

  function jointAxes() {
    const world = bones.map((b) => b.getWorldPosition(new T.Vector3()));
    return bones.map((bone, j) => {
      const kids = parents.map((p, k) => (p === j ? k : -1)).filter((k) => k >= 0);
      let direction = new T.Vector3();
      if (kids.length) {
        kids.forEach((k) => direction.add(world[k]));
        direction.divideScalar(kids.length).sub(world[j]);
      } else if (parents[j] >= 0) {
        direction.subVectors(world[j], world[parents[j]]);
      }
      if (direction.lengthSq() === 0) direction.set(0, 1, 0);
      const twist = direction.clone().normalize();
      const bend = perpendicular(twist);
      const side = new T.Vector3().crossVectors(twist, bend).normalize();
      // Bends act on the bone's own (local) frame: carry the world axes into it.
      const inverse = bone.getWorldQuaternion(new T.Quaternion()).invert();
      worldAxes[j] = { bend: bend.clone(), side: side.clone(), twist: twist.clone() };
      return { bend: bend.applyQuaternion(inverse), side: side.applyQuaternion(inverse),
               twist: twist.applyQuaternion(inverse) };
    });
  }

  function placeCamera() {
    // Every mesh of the file in its bind pose (a character may carry a sword as another mesh).
    const box = new T.Box3();
    model.traverse((o) => {
      if (!o.isMesh) return;
      o.geometry.computeBoundingBox();
      const part = o.geometry.boundingBox.clone().applyMatrix4(o.matrixWorld);
      const corners = [part.min.x, part.min.y, part.min.z, part.max.x, part.max.y, part.max.z];
      if (corners.every(Number.isFinite)) box.union(part);
    });
    if (box.isEmpty()) box.setFromCenterAndSize(new T.Vector3(), new T.Vector3(1, 1, 1));
    const centre = box.getCenter(new T.Vector3());
    const radius = Math.max(box.getSize(new T.Vector3()).length() / 2, 1e-9);
    const up = new T.Vector3().fromArray(summary.up_vector || [0, 1, 0]).normalize();
    const front = new T.Vector3().fromArray(summary.front || [0, 0, 1]).normalize();
    const left = new T.Vector3().crossVectors(up, front).normalize();
    const distance = radius / Math.tan(T.MathUtils.degToRad(camera.fov / 2)) * 0.95;
    // Three quarters from the front, a little from above.
    const where = front.clone().multiplyScalar(0.82).addScaledVector(left, 0.45)
      .addScaledVector(up, 0.3).normalize().multiplyScalar(distance);
    camera.up.copy(up);
    camera.position.copy(centre).add(where);
    camera.near = distance / 100;
    camera.far = distance * 10;
    camera.updateProjectionMatrix();
    controls.target.copy(centre);
    controls.update();
    return radius;
  }

  function onLoad(gltf) {
    model = gltf.scene;
    scene.add(model);
    model.traverse((o) => { if (!skinned && o.isSkinnedMesh) skinned = o; });
    if (!skinned) { fail('the file has no skinned mesh'); return; }
    skinned.frustumCulled = false;
    model.updateMatrixWorld(true);
    bones = skinned.skeleton.bones;
    parents = bones.map((b) => bones.indexOf(b.parent));
    restQuaternions = bones.map((b) => b.quaternion.clone());
    animated = bones.map((b) => b.quaternion.clone());
    localAxes = jointAxes();
    const geometry = skinned.geometry;
    original = { material: skinned.material, colour: geometry.getAttribute('color') };
    heat = {
      material: new T.MeshLambertMaterial({ vertexColors: true, side: T.DoubleSide }),
      colour: new T.BufferAttribute(new Float32Array(geometry.attributes.position.count * 3), 3),
    };
    const legend = summary.ramp.map((c) => `rgb(${c.map((x) => Math.round(x * 255)).join(',')})`);
    document.getElementById('legend-bar').style.background = `linear-gradient(to right, ${legend.join(', ')})`;
    const radius = placeCamera();
    overlay = makeOverlay(radius * 0.012);
    if (gltf.animations.length) {
      mixer = new T.AnimationMixer(model);
      action = mixer.clipAction(gltf.animations[0]);
      action.play();
      const picker = document.getElementById('animation');
      gltf.animations.forEach((clip, k) => {
        const label = `${clip.name || 'animation ' + k}` +
          (Number.isFinite(clip.duration) ? ` (${clip.duration.toFixed(1)} s)` : '');
        picker.appendChild(element('option', { value: String(k) }, label));
      });
      picker.style.display = gltf.animations.length > 1 ? '' : 'none';
      picker.addEventListener('change', () => { playAnimation(Number(picker.value)); frame(); });
    } else {
      setPlaying(false);
      document.getElementById('play').disabled = true;
    }
    // one clip at a time: the picked one from its start, the others stopped; the rest pose is
    // restored before the mixer runs (pose()), so a clip never inherits another's bones
    function playAnimation(k) {
      if (!mixer || !gltf.animations[k]) return false;
      mixer.stopAllAction();  // puts the bones back at rest
      bones.forEach((bone, j) => animated[j].copy(restQuaternions[j]));
      action = mixer.clipAction(gltf.animations[k]);
      action.reset().play();
      document.getElementById('animation').value = String(k);
      return true;
    }
    showSummary(gltf);
    frame();
    renderer.setAnimationLoop(frame);

    Object.assign(api, {
      jointNames: bones.map((_, j) => jointName(j)),
      jointCount: bones.length,
      vertexCount: geometry.attributes.position.count,
      selectJoint: (j, add) => { selectJoint(j, add); frame(); return selected.slice(); },
      selected: () => selected.slice(),
      setPlaying: (on) => { setPlaying(on); },
      playing: () => playing,
      setBend: (j, degrees, axis) => {
        if (!selected.includes(j)) selectJoint(j, true);
        const state = bends.get(j);
        state.degrees = Number(degrees);
        if (axis) state.axis = axis;
        buildSliders();
        frame();
      },
      jointScreenPosition: (j) => { frame(); return screenPosition(j); },
      jointWeights: (j) => Array.from(jointWeights(j)),
      meshColours: () => (skinned.material === heat.material ? Array.from(heat.colour.array) : null),
      skinnedPositions: () => {
        pose(0);
        skinned.skeleton.update();
        const out = new Float32Array(api.vertexCount * 3);
        const v = new T.Vector3();
        for (let i = 0; i < api.vertexCount; i++) {
          skinned.getVertexPosition(i, v).applyMatrix4(skinned.matrixWorld);
          out[3 * i] = v.x; out[3 * i + 1] = v.y; out[3 * i + 2] = v.z;
        }
        return Array.from(out);
      },
      bendAxis: (j, axis) => worldAxes[j][axis || 'bend'].toArray(),
      jointPositions: () => {
        pose(0);
        return bones.map((bone) => bone.getWorldPosition(new T.Vector3()).toArray());
      },
      animations: () => gltf.animations.map((clip) => clip.name),
      animationName: () => (action ? action.getClip().name : null),
      playAnimation: (name) => {
        const k = typeof name === 'number' ? name : gltf.animations.findIndex((c) => c.name === name);
        const done = playAnimation(k);
        frame();
        return done;
      },
      animationTime: () => (action ? action.time : null),
      setAnimationTime: (t) => { if (action) { action.time = t; frame(); } },
    });
    api.ready = true;
  }

  try {
    const bytes = decodeBase64(document.getElementById('forcerig-glb').textContent);
    new T.GLTFLoader().parse(bytes.buffer, '', onLoad, (e) => fail(e && e.message ? e.message : e));
  } catch (e) {
    fail(e && e.message ? e.message : e);
  }
})();
