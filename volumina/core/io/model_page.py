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

from ..errors import VoluminaError
from .atomic import write_atomically

BUNDLE = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "viewer",
                      "three-bundle.js")

_VIEWER = r"""
const T = VOLUMINA_THREE;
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
  camera.position.copy(centre).add(new T.Vector3(0, 0, size * 1.6));   // glTF +Z: toward the viewer (anterior)
  camera.near = size / 100; camera.far = size * 20; camera.updateProjectionMatrix();
  document.body.dataset.loaded = "yes";
}, err => { document.getElementById("error").textContent = "The model could not be shown: " + err; });
window.addEventListener("resize", resize);
resize();
renderer.setAnimationLoop(() => { controls.update(); renderer.render(scene, camera); });
"""


def bundle_source() -> str:
    """The inlined viewer library; one line saying how to get it when it is missing."""
    try:
        with open(BUNDLE, encoding="utf-8") as f:
            return f.read()
    except OSError as err:
        raise VoluminaError(f"the model page's viewer library ({BUNDLE}) is missing: install the Volumina zip, or "
                            "build it with 'npm install && npm run bundle' in tools/js") from err


def write_model_page(path: str, glb: bytes, title: str, legend, caption: str = "", dark: bool = False) -> str:
    """Write the page at ``path``: the model ``glb`` (bytes), ``title``, ``legend`` [(name,
    display sRGB 0-1)] and ``caption`` (a unit or what the colors mean)."""
    items = "".join(f'<li><span class="sw" style="background:#{_hex(rgb)}"></span>{html.escape(str(name))}</li>'
                    for name, rgb in legend)
    bg = "#202124" if dark else "#f4f4f2"
    ink = "#f0f0f0" if dark else "#202124"
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><meta name="viewport" content="width=device-width, initial-scale=1">
<title>{html.escape(title)}</title>
<style>
html, body {{ margin: 0; height: 100%; background: {bg}; color: {ink}; font: 16px/1.35 system-ui, sans-serif; }}
#view {{ position: absolute; inset: 0; }}
#view canvas {{ width: 100%; height: 100%; display: block; touch-action: none; }}
header {{ position: absolute; left: 16px; top: 12px; right: 16px; pointer-events: none; }}
h1 {{ font-size: 22px; margin: 0 0 4px; }}
ul {{ list-style: none; padding: 0; margin: 8px 0 0; }}
li {{ margin: 2px 0; }}
.sw {{ display: inline-block; width: 14px; height: 14px; margin-right: 8px; vertical-align: -2px;
       border: 1px solid #888; }}
#help {{ position: absolute; left: 16px; bottom: 10px; font-size: 13px; opacity: 0.7; }}
#error {{ color: #c00; }}
</style></head>
<body>
<div id="view"></div>
<header><h1>{html.escape(title)}</h1><div>{html.escape(caption)}</div><ul>{items}</ul><div id="error"></div></header>
<div id="help">Drag to turn, scroll or pinch to zoom, right-drag to move.</div>
<script id="model" type="application/octet-stream">{base64.b64encode(glb).decode()}</script>
<script>{bundle_source()}</script>
<script>const BACKGROUND = {json.dumps(bg)};{_VIEWER}</script>
</body></html>
"""

    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(page)
    return write_atomically(path, write, ".html")


def _hex(rgb) -> str:
    return "".join(f"{int(round(min(max(float(c), 0.0), 1.0) * 255)):02x}" for c in rgb[:3])
