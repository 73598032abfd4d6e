// The three.js peer's page (phongref issue 28): draws one scene description with three.js's own
// materials and lights, the way a three.js program sets them up, into a float render target, and
// returns its linear RGBA pixels (base64 of a Float32Array, rows bottom first). How phongref's
// quantities map onto these objects is decided in Python (phongref/references/three_peer.py):
// this page only builds what the description says.
import * as THREE from 'three';

let renderer = null;

function colour(c) {
  // linear values, as given: Color.setRGB takes the working colour space (linear sRGB)
  return new THREE.Color().setRGB(c[0], c[1], c[2], THREE.LinearSRGBColorSpace);
}

function toBase64(floats) {
  const bytes = new Uint8Array(floats.buffer);
  let s = '';
  for (let i = 0; i < bytes.length; i += 0x8000) {
    s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
  }
  return btoa(s);
}

window.renderScene = function (d) {
  const t0 = performance.now();
  if (renderer === null) {
    renderer = new THREE.WebGLRenderer({ antialias: false, alpha: false });
  }
  renderer.setPixelRatio(1);
  renderer.setSize(d.width, d.height, false);
  const scene = new THREE.Scene();
  for (const o of d.objects) {
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.BufferAttribute(new Float32Array(o.positions), 3));
    g.setAttribute('normal', new THREE.BufferAttribute(new Float32Array(o.normals), 3));
    g.setIndex(new THREE.BufferAttribute(new Uint32Array(o.faces), 1));
    const side = o.double_sided ? THREE.DoubleSide : THREE.FrontSide;
    const m = o.lambert
      ? new THREE.MeshLambertMaterial({ color: colour(o.color), side: side, flatShading: o.flat })
      : new THREE.MeshPhongMaterial({ color: colour(o.color), specular: colour(o.specular),
                                      shininess: o.shininess, side: side, flatShading: o.flat });
    scene.add(new THREE.Mesh(g, m));
  }
  for (const l of d.lights) {
    let light;
    if (l.type === 'ambient') {
      light = new THREE.AmbientLight(colour(l.color), l.intensity);
    } else if (l.type === 'point') {
      light = new THREE.PointLight(colour(l.color), l.intensity, 0, l.decay);
      light.position.set(...l.position);
    } else {
      light = new THREE.DirectionalLight(colour(l.color), l.intensity);
      light.position.set(...l.position);  // shines towards its target at the origin
    }
    scene.add(light);
  }
  const c = d.camera;
  let camera;
  if (c.orthographic) {
    const h = c.ortho_height / 2, w = h * d.width / d.height;
    camera = new THREE.OrthographicCamera(-w, w, h, -h, c.near, c.far);
  } else {
    camera = new THREE.PerspectiveCamera(c.fov_y, d.width / d.height, c.near, c.far);
  }
  camera.position.set(...c.eye);
  camera.up.set(...c.up);
  camera.lookAt(new THREE.Vector3(...c.target));
  camera.updateMatrixWorld();
  const target = new THREE.WebGLRenderTarget(d.width, d.height, {
    type: THREE.FloatType, format: THREE.RGBAFormat, depthBuffer: true, samples: 0,
    minFilter: THREE.NearestFilter, magFilter: THREE.NearestFilter,
  });
  renderer.setRenderTarget(target);
  renderer.setClearColor(colour(d.background), 1);
  renderer.clear();
  renderer.render(scene, camera);
  const pixels = new Float32Array(d.width * d.height * 4);
  renderer.readRenderTargetPixels(target, 0, 0, d.width, d.height, pixels);
  renderer.setRenderTarget(null);
  target.dispose();
  scene.traverse(obj => { if (obj.isMesh) { obj.geometry.dispose(); obj.material.dispose(); } });
  return { pixels: toBase64(pixels), ms: performance.now() - t0 };
};

window.peerVersions = function () {
  const gl = document.createElement('canvas').getContext('webgl2');
  const info = gl && gl.getExtension('WEBGL_debug_renderer_info');
  return { three: THREE.REVISION, webgl: gl ? gl.getParameter(gl.VERSION) : 'none',
           renderer: info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : 'unknown',
           userAgent: navigator.userAgent };
};
window.peerReady = true;
