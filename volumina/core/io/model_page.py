"""A model as one self-contained web page: the .glb a surface export writes, embedded, shown
with orbit controls (drag to turn, scroll or pinch to zoom), its title, the names of its
structures (or the LV's legend) in their colors, for a tablet, a slide's link or a patient
portal. three.js (with its orbit controls and glTF loader) is inlined from
``volumina/viewer/three-bundle.js`` (tools/js bundles it from the npm registry's release; its
licence is at the bundle's end): the page needs no network when it is viewed."""
from __future__ import annotations

import base64
import html
import json
import os

import numpy as np

from ..errors import VoluminaError
from .atomic import write_atomically
from .mesh_files import LPS_TO_GLTF

BUNDLE = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "viewer",
                      "three-bundle.js")

_VIEWER = r"""
const T = VOLUMINA_THREE;
window.addEventListener("error", e => {             // said on the page (and to a test) rather than a blank view
  document.body.dataset.error = e.message;
  document.getElementById("error").textContent = "The model could not be shown: " + e.message;
});
const data = Uint8Array.from(atob(document.getElementById("model").textContent), c => c.charCodeAt(0));
const renderer = new T.WebGLRenderer({antialias: true, preserveDrawingBuffer: true});
renderer.setPixelRatio(window.devicePixelRatio || 1);
renderer.outputColorSpace = T.SRGBColorSpace;
const view = document.getElementById("view");
view.appendChild(renderer.domElement);
const scene = new T.Scene();
scene.background = new T.Color(BACKGROUND);
const camera = new T.PerspectiveCamera(30, 1, 0.001, 100);
scene.add(new T.AmbientLight(0xffffff, 0.9));
const key = new T.DirectionalLight(0xffffff, 2.2);
key.position.set(0.5, 1.0, 2.0);
camera.add(key);
scene.add(camera);
const controls = new T.OrbitControls(camera, renderer.domElement);
const clock = new T.Clock();
let mixer = null;
controls.enableDamping = true;
function resize() {
  const w = view.clientWidth, h = view.clientHeight;
  renderer.setSize(w, h, false);
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
}
new T.GLTFLoader().parse(data.buffer, "", gltf => {
  scene.add(gltf.scene);
  const box = new T.Box3().setFromObject(gltf.scene);
  const size = box.getSize(new T.Vector3()).length(), centre = box.getCenter(new T.Vector3());
  controls.target.copy(centre);
  // VIEW: [toward the viewer, up] in glTF axes (default: from the front, +Z, anterior; head up, +Y)
  camera.up.fromArray(VIEW[1]).normalize();
  camera.position.copy(centre).addScaledVector(new T.Vector3().fromArray(VIEW[0]).normalize(), size * 1.3);
  camera.near = size / 100; camera.far = size * 20; camera.updateProjectionMatrix();
  if (gltf.animations.length) {             // the LV's cycle: its phases as morph targets, looping
    mixer = new T.AnimationMixer(gltf.scene);
    gltf.animations.forEach(clip => mixer.clipAction(clip).play());
  }
  document.body.dataset.loaded = "yes";
}, err => {
  document.body.dataset.error = String(err);
  document.getElementById("error").textContent = "The model could not be shown: " + err;
});
window.addEventListener("resize", resize);
resize();
renderer.setAnimationLoop(() => {
  if (mixer) mixer.update(clock.getDelta());
  controls.update();
  renderer.render(scene, camera);
});
"""


def bundle_source() -> str:
    """The inlined viewer library; one line saying how to get it when it is missing."""
    try:
        with open(BUNDLE, encoding="utf-8") as f:
            return f.read()
    except OSError as err:
        raise VoluminaError(f"the model page's viewer library ({BUNDLE}) is missing: install the Volumina zip, or "
                            "build it with 'npm install && npm run bundle' in tools/js") from err


def write_model_page(path: str, glb: bytes, title: str, legend, caption: str = "", dark: bool = False,
                     legend_png: bytes | None = None, view=None) -> str:
    """Write the page at ``path``: the model ``glb`` (bytes; its animations play), ``title``,
    ``legend`` [(name, display sRGB 0-1)], ``caption`` (what the colors mean),
    ``legend_png`` (a color bar's PNG, shown under the caption) and ``view`` ((toward the
    viewer, up) in patient LPS; default from the front, head up)."""
    view = [[float(c) for c in LPS_TO_GLTF @ np.asarray(v, float)] for v in (view or ((0, -1, 0), (0, 0, 1)))]
    items = "".join(f'<li><span class="sw" style="background:#{_hex(rgb)}"></span>{html.escape(str(name))}</li>'
                    for name, rgb in legend)
    bar = (f'<img class="bar" alt="color legend" src="data:image/png;base64,{base64.b64encode(legend_png).decode()}">'
           if legend_png else "")
    bg = "#202124" if dark else "#f4f4f2"
    ink = "#f0f0f0" if dark else "#202124"
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><meta name="viewport" content="width=device-width, initial-scale=1">
<title>{html.escape(title)}</title>
<style>
html, body {{ margin: 0; height: 100%; background: {bg}; color: {ink}; font: 16px/1.35 system-ui, sans-serif; }}
body {{ display: flex; flex-direction: column; }}
#view {{ position: relative; flex: 1; min-height: 200px; }}
#view canvas {{ width: 100%; height: 100%; display: block; touch-action: none; }}
header {{ padding: 12px 16px 0; }}
h1 {{ font-size: 22px; margin: 0 0 4px; }}
ul {{ list-style: none; padding: 0; margin: 6px 0 0; display: flex; flex-wrap: wrap; gap: 2px 18px; }}
.sw {{ display: inline-block; width: 14px; height: 14px; margin-right: 8px; vertical-align: -2px;
       border: 1px solid #888; }}
#help {{ padding: 4px 16px 10px; font-size: 13px; opacity: 0.7; }}
#error {{ color: #c00; }}
.bar {{ width: min(420px, 80vw); margin-top: 6px; border-radius: 4px; }}
</style></head>
<body>
<header><h1>{html.escape(title)}</h1><div>{html.escape(caption)}</div><ul>{items}</ul>{bar}
<div id="error"></div></header>
<div id="view"></div>
<div id="help">Drag to turn, scroll or pinch to zoom, right-drag to move.</div>
<script id="model" type="application/octet-stream">{base64.b64encode(glb).decode()}</script>
<script>{bundle_source()}</script>
<script>const BACKGROUND = {json.dumps(bg)}, VIEW = {json.dumps(view)};{_VIEWER}</script>
</body></html>
"""

    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(page)
    return write_atomically(path, write, ".html")


def _hex(rgb) -> str:
    return "".join(f"{int(round(min(max(float(c), 0.0), 1.0) * 255)):02x}" for c in rgb[:3])
