// viewer.js - terrascene's web viewer (written by `terrascene export --web`).
// Reads the scene's GLB (its own small reader of the layout terrascene writes:
// glTF 2.0, a node per parcel, TEXCOORD_0/1 = the mappings, extras), draws it
// with three.js (global THREE, three.min.js beside this file), orbits about
// the default camera's target, lights it with the renderer's sun (azimuth,
// altitude and ambient share from the asset's extras), shows a parcel's fid,
// vegetation and areas on click, and toggles between the two mappings.
// URL options: ?shot (no overlays, for screenshots), &mapping=1 (start with
// the second mapping), &pick=X,Y (pick the pixel X,Y once loaded; the
// result goes to the title, for tests), &size=W,H (a canvas of W x H CSS
// pixels whatever the window).  GPL-2.0-or-later.
(function () {
  'use strict';
  const SKY = 0x9fc3e6;
  const shot = /[?&]shot\b/.test(location.search);
  if (shot) document.body.classList.add('shot');

  function base64Bytes(s) {
    const bin = atob(s), out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out.buffer;
  }

  function parseGLB(buf) {
    const dv = new DataView(buf);
    if (dv.getUint32(0, true) !== 0x46546C67) throw new Error('not a GLB');
    let off = 12, json = null, bin = null;
    while (off < dv.byteLength) {
      const len = dv.getUint32(off, true), type = dv.getUint32(off + 4, true);
      if (type === 0x4E4F534A) json = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, off + 8, len)));
      else if (type === 0x004E4942) bin = buf.slice(off + 8, off + 8 + len);
      off += 8 + len;
    }
    return { json: json, bin: bin };
  }

  const TYPES = { 5126: Float32Array, 5125: Uint32Array, 5123: Uint16Array, 5121: Uint8Array };
  const NCOMP = { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4 };
  function accessor(g, i) {
    const a = g.json.accessors[i], v = g.json.bufferViews[a.bufferView];
    const T = TYPES[a.componentType], n = NCOMP[a.type];
    return { array: new T(g.bin, (v.byteOffset || 0) + (a.byteOffset || 0), a.count * n), n: n };
  }

  function loadTexture(g, index) {
    const tex = g.json.textures[index], img = g.json.images[tex.source];
    const v = g.json.bufferViews[img.bufferView];
    const blob = new Blob([new Uint8Array(g.bin, v.byteOffset || 0, v.byteLength)], { type: img.mimeType });
    return new Promise(function (resolve, reject) {
      const el = new Image();
      el.onload = function () {
        const t = new THREE.Texture(el);
        t.flipY = false; // glTF: uv (0, 0) is the image's top-left corner
        t.wrapS = t.wrapT = THREE.RepeatWrapping;
        t.colorSpace = THREE.SRGBColorSpace;
        t.anisotropy = 8;
        t.needsUpdate = true;
        resolve(t);
      };
      el.onerror = function () { reject(new Error('texture image ' + img.name + ' cannot be decoded')); };
      el.src = URL.createObjectURL(blob);
    });
  }

  async function build(g) {
    const mats = [];
    for (const m of g.json.materials) {
      const pbr = m.pbrMetallicRoughness || {};
      const mat = new THREE.MeshLambertMaterial({ side: THREE.DoubleSide });
      if (pbr.baseColorTexture) mat.map = await loadTexture(g, pbr.baseColorTexture.index);
      else if (pbr.baseColorFactor) mat.color.setRGB(pbr.baseColorFactor[0], pbr.baseColorFactor[1], pbr.baseColorFactor[2], THREE.SRGBColorSpace);
      mat.name = m.name;
      mats.push(mat);
    }
    const root = new THREE.Group(), meshes = [];
    for (const node of g.json.nodes) {
      const m = g.json.meshes[node.mesh];
      for (const p of m.primitives) {
        const geo = new THREE.BufferGeometry();
        const pos = accessor(g, p.attributes.POSITION), nrm = accessor(g, p.attributes.NORMAL);
        geo.setAttribute('position', new THREE.BufferAttribute(pos.array, 3));
        geo.setAttribute('normal', new THREE.BufferAttribute(nrm.array, 3));
        const uvs = [];
        for (let k = 0; 'TEXCOORD_' + k in p.attributes; k++)
          uvs.push(new THREE.BufferAttribute(accessor(g, p.attributes['TEXCOORD_' + k]).array, 2));
        if (uvs.length) geo.setAttribute('uv', uvs[0]);
        geo.setIndex(new THREE.BufferAttribute(accessor(g, p.indices).array, 1));
        const mesh = new THREE.Mesh(geo, mats[p.material]);
        mesh.name = node.name;
        mesh.userData = { extras: node.extras || {}, uvs: uvs };
        root.add(mesh);
        meshes.push(mesh);
      }
    }
    return { root: root, meshes: meshes };
  }

  // ---- orbit about a target: drag = rotate, right/shift drag = pan, wheel = zoom ----
  function OrbitRig(camera, dom, target) {
    const off = camera.position.clone().sub(target);
    let r = off.length(), theta = Math.atan2(off.x, off.z), phi = Math.acos(Math.min(1, Math.max(-1, off.y / r)));
    const self = this;
    this.target = target.clone();
    this.update = function () {
      phi = Math.min(Math.PI / 2 - 0.01, Math.max(0.01, phi));
      camera.position.set(self.target.x + r * Math.sin(phi) * Math.sin(theta), self.target.y + r * Math.cos(phi),
                          self.target.z + r * Math.sin(phi) * Math.cos(theta));
      camera.lookAt(self.target);
      if (self.onchange) self.onchange();
    };
    let drag = null;
    dom.addEventListener('contextmenu', function (e) { e.preventDefault(); });
    dom.addEventListener('pointerdown', function (e) {
      drag = { x: e.clientX, y: e.clientY, pan: e.button === 2 || e.shiftKey, moved: 0 };
      dom.setPointerCapture(e.pointerId);
    });
    dom.addEventListener('pointermove', function (e) {
      if (!drag) return;
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      drag.x = e.clientX; drag.y = e.clientY; drag.moved += Math.abs(dx) + Math.abs(dy);
      if (drag.pan) {
        const s = 2 * r * Math.tan(camera.fov * Math.PI / 360) / dom.clientHeight;
        const right = new THREE.Vector3().setFromMatrixColumn(camera.matrix, 0);
        const fwd = new THREE.Vector3(Math.sin(theta), 0, Math.cos(theta));
        self.target.addScaledVector(right, -dx * s).addScaledVector(fwd, -dy * s);
      } else {
        theta -= dx * 0.005;
        phi -= dy * 0.005;
      }
      self.update();
    });
    dom.addEventListener('pointerup', function (e) {
      if (drag && drag.moved < 4 && self.onclick) self.onclick(e);
      drag = null;
    });
    dom.addEventListener('wheel', function (e) {
      e.preventDefault();
      r *= Math.exp(e.deltaY * 0.001);
      self.update();
    }, { passive: false });
  }

  function fmt(v) {
    const s = v === null || v === undefined ? 'NULL' : typeof v === 'number' ? v.toLocaleString(undefined, { maximumFractionDigits: 2 }) : String(v);
    return s.replace(/[&<>"']/g, function (c) { return '&#' + c.charCodeAt(0) + ';'; });
  }

  function fmt4(v) { return typeof v === 'number' ? v.toFixed(4) : fmt(v); }

  async function main() {
    const buf = window.TRS_SCENE_GLB_BASE64 ? base64Bytes(window.TRS_SCENE_GLB_BASE64)
      : await (await fetch('scene.glb')).arrayBuffer();
    const g = parseGLB(buf);
    const ex = g.json.asset.extras || {};
    const canvas = document.getElementById('view');
    const sz = /[?&]size=(\d+),(\d+)/.exec(location.search);
    if (sz) {
      canvas.style.width = sz[1] + 'px';
      canvas.style.height = sz[2] + 'px';
    }
    const renderer = new THREE.WebGLRenderer({ canvas: canvas, antialias: true, preserveDrawingBuffer: true });
    renderer.setPixelRatio(window.devicePixelRatio || 1);
    const scene = new THREE.Scene();
    scene.background = new THREE.Color(SKY);
    const built = await build(g);
    scene.add(built.root);

    // the renderer's light: Lambert sun from (azimuth clockwise from north, altitude) + ambient share
    const sun = ex.sun || { azimuth: 315, altitude: 45, ambient: 0.35 };
    const az = sun.azimuth * Math.PI / 180, alt = sun.altitude * Math.PI / 180;
    const dir = new THREE.Vector3(Math.sin(az) * Math.cos(alt), Math.sin(alt), -Math.cos(az) * Math.cos(alt));
    const light = new THREE.DirectionalLight(0xffffff, (1 - sun.ambient) * Math.PI);
    light.position.copy(dir);
    scene.add(light);
    scene.add(new THREE.AmbientLight(0xffffff, sun.ambient * Math.PI));

    const cam = ex.camera || { position: [0, 1000, 1000], target: [0, 0, 0], vfov: 45 };
    const camera = new THREE.PerspectiveCamera(cam.vfov, 1, 1, 1e6);
    camera.position.fromArray(cam.position);
    const target = new THREE.Vector3().fromArray(cam.target);
    const dist = camera.position.distanceTo(target);
    camera.near = Math.max(0.1, dist / 1000);
    camera.far = dist * 100;
    camera.up.set(0, 1, 0);
    camera.lookAt(target);

    function resize() {
      const w = canvas.clientWidth, h = canvas.clientHeight;
      renderer.setSize(w, h, false);
      camera.aspect = w / h;
      camera.updateProjectionMatrix();
    }
    function draw() { renderer.render(scene, camera); }
    window.addEventListener('resize', function () { resize(); draw(); });
    resize();

    const rig = new OrbitRig(camera, canvas, target);
    rig.onchange = draw;

    // picking
    const panel = document.getElementById('panel'), ray = new THREE.Raycaster(), ndc = new THREE.Vector2();
    // the picked parcel is tinted (a tinted copy of its material while picked)
    let picked = null;
    function highlight(obj) {
      if (picked) { picked.mesh.material = picked.material; picked = null; }
      if (obj && !obj.userData.extras.outside) {
        const m = obj.material.clone();
        m.emissive = new THREE.Color(0x8a8a30);
        picked = { mesh: obj, material: obj.material };
        obj.material = m;
      }
      draw();
    }
    rig.onclick = function (e) {
      const rect = canvas.getBoundingClientRect();
      ndc.set(((e.clientX - rect.left) / rect.width) * 2 - 1, -((e.clientY - rect.top) / rect.height) * 2 + 1);
      ray.setFromCamera(ndc, camera);
      const hit = ray.intersectObjects(built.meshes, false)[0];
      highlight(hit ? hit.object : null);
      if (!hit) { panel.innerHTML = ''; return 'miss'; }
      const x = hit.object.userData.extras;
      if (x.outside) { panel.textContent = 'outside the parcels'; return 'outside'; }
      let html = '<b>parcel ' + fmt(x.fid) + '</b><table><tr><td>vegetation</td><td>' + fmt(x.vegetation) +
        '</td></tr><tr><td>texture id</td><td>' + fmt(x.texture_id) + '</td></tr>';
      for (const k in (x.areas || {})) html += '<tr><td>' + fmt(k) + '</td><td>' + fmt(x.areas[k]) + ' m&sup2;</td></tr>';
      for (const k in (x.stretch || {})) html += '<tr><td>' + fmt(k) + ' L2 / Linf</td><td>' + fmt4(x.stretch[k].l2) + ' / ' + fmt4(x.stretch[k].linf) + '</td></tr>';
      panel.innerHTML = html + '</table>';
      return 'fid=' + x.fid + ' vegetation=' + x.vegetation;
    };

    // mapping toggle
    const maps = ex.mappings || [];
    const btn = document.getElementById('mapping');
    let cur = 0;
    function label() { btn.textContent = 'texture mapping: ' + maps[cur] + (maps.length > 1 ? ' (switch to ' + maps[1 - cur] + ')' : ''); }
    if (maps.length > 1) {
      btn.hidden = false;
      label();
      btn.onclick = function () {
        cur = 1 - cur;
        for (const m of built.meshes) {
          const uvs = m.userData.uvs;
          if (uvs.length > cur) m.geometry.setAttribute('uv', uvs[cur]);
        }
        label();
        draw();
      };
    }
    if (maps.length > 1 && /[?&]mapping=1\b/.test(location.search)) btn.onclick();
    draw();
    let title = 'terrascene: ready';
    const pk = /[?&]pick=(\d+),(\d+)/.exec(location.search);
    if (pk) {
      const rect = canvas.getBoundingClientRect();
      title += '; pick: ' + rig.onclick({ clientX: rect.left + (+pk[1]) + 0.5, clientY: rect.top + (+pk[2]) + 0.5 });
    }
    window.terrascene = { scene: scene, camera: camera, rig: rig, gltf: g.json, draw: draw };
    document.title = title;
  }

  main().catch(function (err) {
    document.getElementById('panel').textContent = 'terrascene viewer: ' + err.message;
    document.title = 'terrascene: error: ' + err.message;
  });
})();
