// A self-contained HTML viewer: three.js (Debian's libjs-three, r111) and the .glb inlined.
#include <string_view>

#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/export/export.hpp"

namespace modelcap {
namespace {

std::string base64(std::string_view in) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const uint32_t v = (static_cast<uint8_t>(in[i]) << 16) |
                       (static_cast<uint8_t>(in[i + 1]) << 8) | static_cast<uint8_t>(in[i + 2]);
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += k[(v >> 6) & 63];
    out += k[v & 63];
  }
  if (i < in.size()) {
    uint32_t v = static_cast<uint8_t>(in[i]) << 16;
    if (i + 1 < in.size()) v |= static_cast<uint8_t>(in[i + 1]) << 8;
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += i + 1 < in.size() ? k[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

// The page's own script: load the inlined glTF, light it as the studio lit the person (a lamp
// at the camera and ambient light), play the animation, orbit.
constexpr const char* kScript = R"JS(
(function () {
  const params = new URLSearchParams(location.hash.slice(1));
  const fixedTime = params.has('t') ? parseFloat(params.get('t')) : null;
  const view = params.get('view');
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.setSize(window.innerWidth, window.innerHeight);
  renderer.outputEncoding = THREE.sRGBEncoding;
  renderer.setClearColor(0x3c3c3c);
  document.body.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  const camera = new THREE.PerspectiveCamera(2 * Math.atan(1.25 / 4) * 180 / Math.PI,
                                             window.innerWidth / window.innerHeight, 0.05, 60);
  scene.add(camera);
  scene.add(new THREE.AmbientLight(0xffffff, 0.35));
  const lamp = new THREE.DirectionalLight(0xffffff, 0.65);
  lamp.position.set(0.3, 0.5, 1.0);  // beside the camera, as the studio's
  camera.add(lamp);
  camera.add(lamp.target);
  lamp.target.position.set(0, 0, -1);
  const views = { front: [0, 0], left: [1, 0], back: [0, 1], right: [-1, 0] };
  let controls = null;
  if (view && views[view] !== undefined) {
    const d = { front: [0, 4], left: [4, 0], back: [0, -4], right: [-4, 0] }[view];
    camera.position.set(d[0], 1.15, d[1]);
    camera.lookAt(0, 1.15, 0);
  } else {
    camera.position.set(1.6, 1.3, 4.6);
    controls = new THREE.OrbitControls(camera, renderer.domElement);
    controls.target.set(0, 0.9, 0);
    controls.update();
  }
  // The orbit follows the body as a motion carries it away (the root's horizontal travel).
  let root = null;
  const last = new THREE.Vector3();
  function follow() {
    if (!controls || !root) return;
    const p = new THREE.Vector3();
    root.getWorldPosition(p);
    p.y = 0;
    const d = p.clone().sub(last);
    camera.position.add(d);
    controls.target.add(d);
    last.copy(p);
  }
  const ui = { play: document.getElementById('play'), time: document.getElementById('time'),
               label: document.getElementById('label') };
  let mixer = null, action = null, duration = 0, playing = fixedTime === null;
  const clock = new THREE.Clock();
  const bytes = Uint8Array.from(atob(MODEL), c => c.charCodeAt(0));
  new THREE.GLTFLoader().parse(bytes.buffer, '', function (gltf) {
    scene.add(gltf.scene);
    root = gltf.scene.getObjectByName('HumanoidRoot');
    if (root) { root.getWorldPosition(last); last.y = 0; }
    gltf.scene.traverse(function (o) { if (o.isMesh) o.frustumCulled = false; });
    if (gltf.animations.length) {
      mixer = new THREE.AnimationMixer(gltf.scene);
      action = mixer.clipAction(gltf.animations[0]);
      action.play();
      duration = gltf.animations[0].duration;
    } else {
      ui.play.disabled = true;
      ui.time.disabled = true;
    }
    if (fixedTime !== null && mixer) mixer.setTime(Math.min(fixedTime, duration));
    render();
    window.modelcapReady = true;
    document.title = document.title + ' (ready)';
  }, function (e) { document.body.insertAdjacentHTML('beforeend', '<p>could not load: ' + e + '</p>'); });
  ui.play.onclick = function () { playing = !playing; ui.play.textContent = playing ? 'pause' : 'play'; };
  ui.time.oninput = function () {
    if (!mixer) return;
    playing = false;
    ui.play.textContent = 'play';
    mixer.setTime(duration * ui.time.value / 1000);
  };
  function render() {
    follow();
    renderer.render(scene, camera);
    if (mixer && duration > 0) {
      const t = mixer.time % duration;
      ui.time.value = Math.round(1000 * t / duration);
      ui.label.textContent = t.toFixed(2) + ' / ' + duration.toFixed(2) + ' s';
    }
  }
  function loop() {
    requestAnimationFrame(loop);
    const dt = clock.getDelta();
    if (mixer && playing) mixer.update(dt);
    if (controls) controls.update();
    render();
  }
  if (fixedTime === null) loop();
  window.addEventListener('resize', function () {
    camera.aspect = window.innerWidth / window.innerHeight;
    camera.updateProjectionMatrix();
    renderer.setSize(window.innerWidth, window.innerHeight);
    render();
  });
})();
)JS";

}  // namespace

Result<std::string> htmlViewer(const Avatar& avatar, const JointAnimation* motion,
                               const HtmlOptions& o) {
  std::string js[3];
  const char* files[3] = {"three.min.js", "examples/js/loaders/GLTFLoader.js",
                          "examples/js/controls/OrbitControls.js"};
  for (int i = 0; i < 3; ++i) {
    auto text = readFile(o.threeDir + "/" + files[i]);
    if (!text.isOk()) {
      return notFound(
          str("three.js is not in ", o.threeDir, " (", files[i],
              "): install Debian's libjs-three (apt-get install libjs-three) or say where it is"));
    }
    js[i] = std::move(*text);
  }
  auto glb = glbBytes(avatar, motion);
  if (!glb.isOk()) return glb.status();
  std::string page;
  page.reserve(glb->size() * 4 / 3 + 1000000);
  page += "<!doctype html>\n<html><head><meta charset=\"utf-8\">\n<title>" + o.title + "</title>\n";
  page +=
      "<style>html,body{margin:0;height:100%;background:#3c3c3c;overflow:hidden;font:13px "
      "sans-serif;"
      "color:#ddd}#ui{position:absolute;left:10px;right:10px;bottom:8px;display:flex;gap:8px;"
      "align-items:center}#ui input{flex:1}</style>\n</head><body>\n"
      "<div id=\"ui\"><button id=\"play\">pause</button><input id=\"time\" type=\"range\" "
      "min=\"0\" "
      "max=\"1000\" value=\"0\"><span id=\"label\"></span></div>\n";
  for (const auto& j : js) page += "<script>\n" + j + "\n</script>\n";
  page += "<script>\nconst MODEL = \"" + base64(*glb) + "\";\n" + kScript +
          "</script>\n</body></html>\n";
  return page;
}

Status writeHtmlViewer(const std::string& path, const Avatar& avatar, const JointAnimation* motion,
                       const HtmlOptions& o) {
  auto page = htmlViewer(avatar, motion, o);
  if (!page.isOk()) return page.status();
  return writeFileAtomic(path, *page);
}

}  // namespace modelcap
