"""Volumina's GPU ray caster: the model of core/raycast.py in GLSL on Blender's ``gpu`` module,
rendering offscreen into arrays, several images per call.

Fields are 3D float textures sampled with the hardware's trilinear filter (labels with
nearest), transfer functions 2D look-up textures with one row per image of a batch (linear
filter along the row), so one upload serves a whole batch: every image may have its own
camera, step size, opacity scale, transfer function (or tree of the same shape: its
components' functions, thresholds and weights) and outline thickness. The tree becomes
GLSL once per shape (:func:`tree_glsl`); nothing is evaluated from strings at run time but
the shader source the tree's node types select.

Differences from the NumPy reference (measured in tests/test_gpu_raycast.py): float32
compositing and the GPU's filtering arithmetic; early termination is tested per step (the
reference per chunk of steps); no per-sample visibility output (that is the reference's).
Live Empty distances are not evaluated here: pass the distance field.
"""
from __future__ import annotations

import math
import os
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from ..core import fields as field_math
from ..core import transfer_tree as tt
from ..core.camera import Camera, check_image_size
from ..core.cast_settings import CastSettings, Preclassified, Shading, check_sources
from ..core.classifier import Classifier, field_array, value_domain, world_gradient
from ..core.empty_space import empty_reach, trilinear_block_bounds, visible_blocks
from ..core.errors import ParameterError
from ..core.transfer import TransferFunction1D
from ..core.volume import Volume
from .gpu_common import (
    TILE_LIMIT,
    camera_glsl,
    check_camera,
    compiled,
    draw_each,
    gpu_module,
    half_extent,
    read_pixels,
    reset_draw_state,
    texture,
)

MODEL_IDS = {"absorption": 0, "emission": 1, "emission-absorption": 2, "shaded": 3}
MAX_SAMPLERS = 16
MAX_OPACITY = 1.0 - 1e-4    # per mm, as the shader's
# Empty-space blocks of 4^3 voxels, each holding how far the empty space ahead of it reaches
# in the octant a ray heads into (core.raycast.empty_reach), bounded by the voxels a
# trilinear sample in it reads. Measured on llvmpipe, CT head front view at 256 px (with the
# centred cubes that came first): with whole-neighbour bounds 4^3 gave 17.7 img/s against
# 14.8 at 8^3; with the trilinear bounds 22 at 4^3 and 3^3, 21 at 2^3 and 6^3. (The NumPy
# reference keeps its 8^3 blocks and wider bounds, for its cubic B-spline.)
BLOCK = 4
REACH_CACHE = 32    # empty-reach tables kept per caster (transfer function x octant)
# The deepest 3D texture every OpenGL 4.3 GPU allows: Blender reports only the 2D limit (16384
# on llvmpipe, whose 3D textures stop at 2048), so the stack of empty-reach tables keeps to this
MAX_3D_SIZE = 2048
_FRAG = os.path.join(os.path.dirname(__file__), "glsl", "raycast_frag.glsl")
_VERT = "void main() { gl_Position = vec4(pos, 0.0, 1.0); }"


@dataclass
class View:
    """One image of a batch: what may differ between images sharing the caster's textures."""
    camera: Camera
    step_voxels: float = 1.0
    opacity_scale: float = 1.0
    tf: TransferFunction1D | None = None        # 1D casters
    tree: dict | None = None                    # tree casters: same shape as the caster's
    outline_thickness_mm: float | None = None   # None: the caster's
    background: tuple = (0.0, 0.0, 0.0)
    extra: dict = field(default_factory=dict)


# --- tree -> GLSL -----------------------------------------------------------------------

def glsl_names(field_names) -> dict:
    """{field name: GLSL sampler identifier}: unique ASCII names for any field names
    (labels may be named 'Máscara 1' or differ only in punctuation), the one place they are
    made. The identifier keeps the name's ASCII letters and digits, so shader logs read."""
    out = {}
    for i, name in enumerate(dict.fromkeys(field_names)):
        ascii_part = "".join(ch if ch.isascii() and ch.isalnum() else "_" for ch in name)
        out[name] = f"f{i}_{ascii_part}"[:60]
    return out


def tree_glsl(tree: dict):
    """(GLSL classify(), field names in sampler order, number of components, thresholds,
    weights). Components, thresholds and weights are numbered by core/transfer_tree.py's
    canonical order (``numbers``), the order the packer fills them in."""
    lines = []
    fields_ = tt.fields_in_order(tree)
    sampler = glsl_names(fields_)
    numbering = tt.numbers(tree)

    def value(fname):
        return f"texture({sampler[fname]}, tc).r"

    def emit(path, node):
        var = "n_" + "_".join(map(str, path)) if path else "n_root"
        kind = node["type"]
        num = numbering[path]
        kids = [emit((*path, i), c) for i, c in enumerate(tt.children(node))]
        if kind == "component":
            j = num["component"][0]
            lines.append(f"vec4 {var} = lut_lookup(lut{j}, {value(node['field'])}, P.dom{j}_4.xy, lut_row);")
        elif kind == "field":
            lines.append(f"vec4 {var} = vec4(1.0, 1.0, 1.0, clamp({value(node['field'])}, 0.0, 1.0));")
        elif kind == "threshold":
            j = num["threshold"][0]
            lines.append(f"vec4 {var} = ({value(node['field'])} < th({j})) ? {kids[0]} : {kids[1]};")
        elif kind == "sum":
            ws = [f"w({j})" for j in num["weight"]]
            total = " + ".join(f"{w} * {k}.a" for w, k in zip(ws, kids))
            mix_ = " + ".join(f"{w} * {k}.a * {k}.rgb" for w, k in zip(ws, kids))
            lines.append(f"float {var}_t = {total};")
            lines.append(f"vec4 {var} = vec4(({mix_}) / max({var}_t, 1e-12), clamp({var}_t, 0.0, 1.0));")
        elif kind == "mixture":          # extinctions add; each medium glows by its own (transfer_tree)
            ws = [f"w({j})" for j in num["weight"]]
            sig = [f"{w} * -log(max(1.0 - {k}.a, {tt.MIN_TRANSMISSION}))" for w, k in zip(ws, kids)]
            for i, sg in enumerate(sig):
                lines.append(f"float {var}_s{i} = {sg};")
            total = " + ".join(f"{var}_s{i}" for i in range(len(sig)))
            mix_ = " + ".join(f"{var}_s{i} * {k}.rgb" for i, k in enumerate(kids))
            lines.append(f"float {var}_t = {total};")
            lines.append(f"vec4 {var} = vec4(({mix_}) / max({var}_t, 1e-12), 1.0 - exp(-{var}_t));")
        elif kind == "color":
            lo, hi = (float(v) for v in node.get("range", [0.0, 1.0]))
            rgb = ", ".join(f"clamp(({value(f)} - {lo!r}) / {hi - lo!r}, 0.0, 1.0)" for f in node["fields"])
            lines.append(f"vec3 {var}_c = vec3({rgb});")
            if node.get("srgb"):
                lines.append(f"{var}_c = mix(pow(({var}_c + 0.055) / 1.055, vec3(2.4)), {var}_c / 12.92, "
                             f"vec3(lessThanEqual({var}_c, vec3(0.04045))));")
            lines.append(f"vec4 {var} = vec4({var}_c, {kids[0]}.a);")
        elif kind == "product":
            prod = " * ".join(f"{k}.a" for k in kids)
            lines.append(f"vec4 {var} = vec4({kids[0]}.rgb, clamp(w({num['weight'][0]}) * {prod}, 0.0, 1.0));")
        else:
            cmp_ = "<" if kind == "min" else ">"
            lines.append(f"vec4 {var} = {kids[0]};")
            for k in kids[1:]:
                lines.append(f"if ({k}.a {cmp_} {var}.a) {{ {var} = {k}; }}")
        return var

    root = emit((), tree)
    body = "\n  ".join(lines)
    src = f"vec4 classify(vec3 p)\n{{\n  vec3 tc = tex_coord(p);\n  {body}\n  return {root};\n}}\n"
    return (src, fields_, len(tt.components(tree)), len(tt.tunables(tree, "threshold")),
            len(tt.tunables(tree, "weight")))


# --- the caster -------------------------------------------------------------------------

class GPURayCaster:
    """Textures and a compiled shader for one study, transfer-function shape and model."""

    def __init__(self, volume: Volume, *, tf: TransferFunction1D | None = None, tree: dict | None = None,
                 fields: dict | None = None, preclassified: Preclassified | None = None,
                 settings: CastSettings | None = None, **options):
        """How it casts: ``settings`` (core.cast_settings.CastSettings, as the NumPy caster
        takes) with ``options`` changed; its step, opacity scale and background are each
        View's, its filter trilinear."""
        s = CastSettings.of(settings, **options)
        check_sources(volume, tf, tree, preclassified)
        if s.filter != "trilinear":
            raise ParameterError(f"the GPU caster filters trilinearly (its textures do); '{s.filter}' is the "
                                 "NumPy reference's (core.raycast.render)")
        model, classification, outline = s.model, s.classification, s.outline
        self.gpu = gpu = gpu_module()
        self.volume, self.model, self.classification = volume, model, classification
        self.shading = s.shading or Shading()
        self.outline = outline
        self.ert = 0.0 if s.early_termination is None else float(s.early_termination)
        self.lut_size = int(s.lut_size)
        skip_empty = s.skip_empty
        self.max_size = int(gpu.capabilities.max_texture_size_get())
        data = volume.frame(0)
        self.value_in_gradient = False
        self.textures = {}   # uniform name -> texture
        samplers = []        # (name, GLSL type)
        src = self._classifier_source(tf, tree, fields, preclassified, samplers)
        self.base_tf, self.base_tree = tf, tree
        self.skip_empty = skip_empty and self.tf_kind == "lut"
        self._reach_cache = OrderedDict()   # (opacities, octant) -> empty reach, most recent last
        self.max_reach_tables = 0     # how many one block texture holds
        if self.skip_empty:           # (before the texels: its temporaries and theirs never meet)
            self._block_lo, self._block_hi = trilinear_block_bounds(data, BLOCK)
            self.max_reach_tables = max(1, MAX_3D_SIZE // self._block_lo.shape[0])
        samplers += [(f"lut{j}", "FLOAT_2D") for j in range(self.n_tf)]
        self._gradient_texture(fields, data)
        samplers.append(("grad_k", "FLOAT_3D"))
        samplers.append(("blocks", "FLOAT_3D"))
        if len(samplers) > MAX_SAMPLERS:
            raise ParameterError(f"this transfer function needs {len(samplers)} textures, more than the "
                                 f"{MAX_SAMPLERS} a shader may read; use fewer components or fields")
        self.samplers = samplers
        self.shader, self.batch = self._compile(src)

    def _classifier_source(self, tf, tree, fields, preclassified, samplers) -> str:
        """The GLSL classify() of this caster's kind (a tree on field textures, pre-classified
        RGBA, a 1D look-up), its textures made and their samplers added to ``samplers``."""
        gpu, volume, data = self.gpu, self.volume, self.volume.frame(0)
        if tree is not None and self.classification == "post":
            self.shape = tt.shape(tree)
            src, names, n_tf, n_th, n_w = tree_glsl(tree)
            self.n_tf, self.n_th, self.n_w = n_tf, n_th, n_w
            for name, sampler in glsl_names(names).items():
                arr = field_array(volume, fields, name)
                self.textures[sampler] = texture(gpu, arr, "R32F", not tt.is_label_field(name))
                samplers.append((sampler, "FLOAT_3D"))
            self.domains = [value_domain(field_array(volume, fields, c["field"])) for c in tt.components(tree)]
            self.tf_kind = "tree"
        elif self.classification == "pre" or preclassified is not None:
            cls = Classifier(volume, tf, tree, fields, "pre", self.lut_size, preclassified)
            rgba = np.stack(cls.arrays, axis=-1)
            self.textures["pre_rgba"] = texture(gpu, rgba, "RGBA32F", True)
            samplers.append(("pre_rgba", "FLOAT_3D"))
            src = ("vec4 classify(vec3 p)\n{\n  vec4 s = texture(pre_rgba, tex_coord(p));\n"
                   "  return vec4(max(s.rgb / max(s.a, 1e-12), 0.0), s.a);\n}\n")
            self.n_tf = self.n_th = self.n_w = 0
            self.tf_kind, self.pre_tf = "pre", tf
        else:
            # shaded without outlines: the value rides in the gradient texture's fourth channel,
            # so one fetch per step gives both (the gradient is read where the sample is lit)
            self.value_in_gradient = self.model == "shaded" and self.outline is None
            if self.value_in_gradient:
                src = ("vec4 classify(vec3 p)\n{\n  gk_sample = texture(grad_k, tex_coord(p));\n"
                       "  return lut_lookup(lut0, gk_sample.a, P.dom0_4.xy, lut_row);\n}\n")
            else:
                self.textures["f_scalar"] = texture(gpu, data, "R32F", True)
                samplers.append(("f_scalar", "FLOAT_3D"))
                src = ("vec4 classify(vec3 p)\n{\n  return lut_lookup(lut0, texture(f_scalar, tex_coord(p)).r, "
                       "P.dom0_4.xy, lut_row);\n}\n")
            self.domains = [value_domain(data)]
            self.n_tf, self.n_th, self.n_w = 1, 0, 0
            self.tf_kind = "lut"
        return src

    def _gradient_texture(self, fields, data) -> None:
        """'grad_k': world gradient and, in the fourth channel, the curvature (outlines) or
        the value (shaded, no outlines); filled in place, no stacked copy. A 1-texel
        stand-in when nothing reads it (the shader declares it either way)."""
        if self.model == "shaded" or self.outline is not None:
            texels = np.empty((*data.shape, 4), np.float32)   # filled in place: no stacked copy
            world_gradient(self.volume, fields, out=np.moveaxis(texels[..., :3], -1, 0))
            texels[..., 3] = (data if self.value_in_gradient else np.asarray(fields["curvature"], np.float32)
                              if fields and "curvature" in fields
                              else field_math.curvature(data, self.volume.spacing) if self.outline is not None else 0.0)
            self.textures["grad_k"] = texture(self.gpu, texels, "RGBA32F", True)
            del texels
        else:   # the shader declares it either way; a 1-texel stand-in
            self.textures["grad_k"] = texture(self.gpu, np.zeros((1, 1, 1, 4)), "RGBA32F", False)

    def _compile(self, classify_src):
        gpu = self.gpu
        with open(_FRAG) as f:
            frag = _PARAM_NAMES + camera_glsl() + f.read().replace("//@CLASSIFY@", classify_src)
        struct = _params_struct(self.n_tf, self.n_th, self.n_w)
        # What is the same for every image of the caster is compiled in: no per-step branch
        # on it (a software rasterizer pays for every branch in every lane)
        constants = {"MODEL_ID": MODEL_IDS[self.model],
                     "OUTLINE_ID": 0 if self.outline is None else 1 + (self.outline.mode == "smooth"),
                     "USE_BLOCKS": int(self.skip_empty), "VALUE_IN_GRADIENT": int(self.value_in_gradient),
                     "LOG_LUT": int(self.tf_kind == "lut"), "HEADLIGHT": int(self.shading.light is None),
                     "SHININESS_INT": (int(self.shading.shininess) if float(self.shading.shininess).is_integer()
                                       and 0 <= self.shading.shininess <= 256 else -1)}

        def make_info():
            info = gpu.types.GPUShaderCreateInfo()
            info.vertex_in(0, "VEC2", "pos")
            for slot, (name, kind) in enumerate(self.samplers):
                info.sampler(slot, kind, name)
            info.typedef_source(struct)
            info.uniform_buf(0, "RayParams", "P")
            info.define("BLOCK", str(BLOCK))
            for name, value in constants.items():
                info.define(name, str(value))
            info.fragment_out(0, "VEC4", "frag_color")
            info.vertex_source(_VERT)
            info.fragment_source(frag)
            return info
        key = ("raycast", tuple(self.samplers), struct, BLOCK, tuple(constants.items()), frag)
        return compiled(gpu, key, make_info, "GPU ray-casting")

    # -- per batch ----------------------------------------------------------------------

    def _check_view(self, v: View):
        if not (np.isfinite(v.step_voxels) and v.step_voxels > 0):
            raise ParameterError(f"the step size must be a positive number of voxels, got {v.step_voxels}")
        if not (np.isfinite(v.opacity_scale) and v.opacity_scale >= 0):
            raise ParameterError("the opacity scale must be a non-negative number")
        if v.tree is not None:
            if self.tf_kind != "tree" or tt.shape(v.tree) != self.shape:
                raise ParameterError("a batch's trees must have the same shape as the caster's tree")
            tt.validate(v.tree)
        if v.tf is not None and self.tf_kind != "lut":
            raise ParameterError("per-image 1D transfer functions need a post-classified 1D caster")

    def _luts(self, views):
        """One 2D texture per component: row b is image b's look-up table."""
        rows = [[] for _ in range(self.n_tf)]
        for v in views if self.n_tf else ():
            if self.tf_kind == "lut":
                tfs = [v.tf or self.base_tf]
            else:
                tfs = [TransferFunction1D.from_dict(c["tf"]) for c in tt.components(v.tree or self.base_tree)]
            for j, tf in enumerate(tfs):
                lut = tf.lut(self.lut_size, self.domains[j])
                if self.tf_kind == "lut":   # the shader's LOG_LUT: one exp2 per sample, no log
                    lut[:, 3] = np.log2(1.0 - np.minimum(lut[:, 3], MAX_OPACITY))
                rows[j].append(lut)
        return [texture(self.gpu, np.stack(r), "RGBA32F", True) for r in rows]

    def _octants(self, v: View, width, height) -> set:
        """The octants the view's rays head into, numbered as the shader does (+1 for -x, +2
        for -y, +4 for -z, texture axes). The image's corner rays bound them (each component of
        a ray's direction is linear across the image); a component within a hair of zero counts
        as both signs, so the shader, rounding in float32, never finds its octant missing (it
        would then march every step: the same image, only slower)."""
        cam = v.camera
        m = np.asarray(cam.camera_to_world, np.float64)
        if cam.projection == "ortho":
            dirs = [-m[:3, 2]]
        else:
            hx, hy = half_extent(cam, width, height)
            dirs = [m[:3, :3] @ (sx * hx, sy * hy, -1.0) for sx in (-1, 1) for sy in (-1, 1)]
        world_to_index = np.linalg.inv(self.volume.index_to_world())[:3, :3]
        d = np.array([(world_to_index @ x)[::-1] for x in dirs])      # (x, y, z)
        margin = 1e-5 * np.abs(d).max()
        signs = [[bit for bit, present in ((0, (d[:, a] >= -margin).any()), (1 << a, (d[:, a] < margin).any()))
                  if present] for a in range(3)]
        return {sx + sy + sz for sx in signs[0] for sy in signs[1] for sz in signs[2]}

    def _reach_keys(self, v: View, width, height) -> list:
        """The (opacities, octant) empty-reach tables the view reads."""
        if not self.skip_empty:
            return []
        key = (v.tf or self.base_tf).lut(self.lut_size, self.domains[0])[:, 3].tobytes()
        return [(key, o) for o in sorted(self._octants(v, width, height))]

    def _reach(self, key):
        """One empty-reach table (core.raycast.empty_reach), from the cache when it is there."""
        if key in self._reach_cache:
            self._reach_cache.move_to_end(key)
            return self._reach_cache[key]
        alpha, octant = np.frombuffer(key[0], np.float64), key[1]
        visible = visible_blocks(self._block_lo, self._block_hi, alpha, self.domains[0])
        signs = tuple(-1 if octant & (1 << a) else 1 for a in (2, 1, 0))      # (z, y, x)
        reach = empty_reach(visible, signs).astype(np.float32)
        self._reach_cache[key] = reach
        while len(self._reach_cache) > REACH_CACHE:
            self._reach_cache.popitem(last=False)
        return reach

    def _blocks(self, view_keys):
        """The block texture, a stack of empty-reach tables (one per transfer function of the
        batch and octant its rays head into: the views mostly share a few), and per view the
        first layer of its table for each of the eight octants (-1 where it has none: a view
        whose tables alone overflow the texture marches the rays of its last octants)."""
        if not self.skip_empty:
            return texture(self.gpu, np.zeros((1, 1, 1)), "R32F", False), [[-1.0] * 8 for _ in view_keys]
        nbz = self._block_lo.shape[0]
        slots, tables = {}, []
        for keys in view_keys:
            table = [-1.0] * 8
            for key in keys:
                if key in slots or len(slots) < self.max_reach_tables:
                    table[key[1]] = float(nbz * slots.setdefault(key, len(slots)))
            tables.append(table)
        stack = np.concatenate([self._reach(key) for key in slots], axis=0)
        return texture(self.gpu, stack, "R32F", False), tables

    def render(self, camera: Camera, width: int, height: int, **view) -> np.ndarray:
        """One (height, width, 4) float32 image; ``view`` as the fields of :class:`View`."""
        return self.render_batch([View(camera=camera, **view)], width, height)[0]

    def render_batch(self, views, width: int, height: int) -> np.ndarray:
        """(len(views), height, width, 4) float32, rows from the top like core.raycast."""
        check_image_size(width, height, limit=min(self.max_size, TILE_LIMIT))
        views = list(views)
        if not views:
            raise ParameterError("a batch needs at least one view")
        for v in views:
            self._check_view(v)
            check_camera(self.volume, v.camera)
        cols = max(1, TILE_LIMIT // width)
        per = cols * max(1, TILE_LIMIT // height)
        out = np.empty((len(views), height, width, 4), np.float32)
        keys = [self._reach_keys(v, width, height) for v in views]
        for b0, b1 in self._groups(keys, per):
            out[b0:b1] = self._draw(views[b0:b1], keys[b0:b1], width, height, cols)
        return out

    def _groups(self, view_keys, per):
        """(first, past last) image of each draw: at most ``per`` images (the tiles of one
        framebuffer) and as many empty-reach tables (``view_keys``: each view's) as one
        texture holds."""
        b0, tables = 0, set()
        for b, keys in enumerate(view_keys):
            need = tables | set(keys)
            if b > b0 and (b - b0 == per or len(need) > self.max_reach_tables):
                yield b0, b
                b0, need = b, set(keys)
            tables = need
        yield b0, len(view_keys)

    def _draw(self, views, view_keys, width, height, cols):
        gpu = self.gpu
        luts, (blocks, reach_tables) = self._luts(views), self._blocks(view_keys)
        ncols = min(cols, len(views))
        nrows = math.ceil(len(views) / ncols)
        tw, th = ncols * width, nrows * height
        vol = self.volume
        m = np.linalg.inv(vol.index_to_world())
        w2i = m.copy()
        w2i[:3] = m[[2, 1, 0]]                       # (z, y, x) -> texture (x, y, z)
        shape_xyz = tuple(float(s) for s in reversed(vol.shape))
        offscreen = gpu.types.GPUOffScreen(tw, th, format="RGBA32F")
        try:
            with offscreen.bind():
                fb = gpu.state.active_framebuffer_get()
                fb.clear(color=(0.0, 0.0, 0.0, 0.0))
                reset_draw_state(gpu)
                sh = self.shader
                sh.bind()
                for name, tex in self.textures.items():
                    sh.uniform_sampler(name, tex)
                for j, tex in enumerate(luts):
                    sh.uniform_sampler(f"lut{j}", tex)
                sh.uniform_sampler("blocks", blocks)
                s = self.shading
                static = {
                    "world_to_index": w2i, "vol_shape": shape_xyz,
                    "shading": (s.ambient, s.diffuse, s.specular, s.shininess),
                    "light": tuple(s.light or (0.0, 0.0, 1.0)) + (float(s.light is not None),),
                    "outline": tuple(self.outline.color if self.outline else (0.0, 0.0, 0.0))
                    + (0.0 if self.outline is None else 1.0 + (self.outline.mode == "smooth"),),
                    "dom": self.domains[:self.n_tf] if self.tf_kind != "pre" else [],
                }
                def params():     # (not "blocks": that name holds the bound block texture)
                    for b, v in enumerate(views):
                        x0, y0 = (b % ncols) * width, (b // ncols) * height
                        gpu.state.viewport_set(x0, y0, width, height)
                        yield self._pack(static, v, b, len(views), reach_tables[b], (x0, y0, width, height))
                ubo = draw_each(gpu, sh, self.batch, params())
                px = read_pixels(fb, tw, th)
                del ubo
        finally:
            offscreen.free()
        images = []
        for b in range(len(views)):
            x0, y0 = (b % ncols) * width, (b // ncols) * height
            images.append(px[y0:y0 + height, x0:x0 + width][::-1])
        return np.stack(images)


    def _pack(self, static, v: View, b, n, reach_table, tile) -> bytes:
        """The RayParams block (std140: every member a vec4 or mat4) for image ``b``, whose
        empty-reach table for octant o starts at layer ``reach_table[o]`` of the block texture."""
        cam = v.camera
        hx, hy = half_extent(cam, tile[2], tile[3])
        t = v.outline_thickness_mm if v.outline_thickness_mm is not None else (
            self.outline.thickness_mm if self.outline else 1.0)
        rows = [np.asarray(cam.camera_to_world, np.float32).T, np.asarray(static["world_to_index"], np.float32).T]
        vecs = [tile, (*static["vol_shape"], 0.0),
                (hx, hy, float(cam.projection == "perspective"),
                 float(v.step_voxels) * float(min(self.volume.spacing))),
                (float(v.opacity_scale), self.ert, (b + 0.5) / n, 0.0),
                (*(float(c) for c in v.background), float(MODEL_IDS[self.model])),
                static["shading"], static["light"], static["outline"],
                (float(t), float(self.skip_empty), 0.0, 0.0),
                tuple(reach_table[:4]), tuple(reach_table[4:])]
        vecs += [(lo, hi, 0.0, 0.0) for lo, hi in static["dom"]]
        if self.tf_kind == "tree":
            tree = v.tree or self.base_tree
            for kind, count in (("threshold", self.n_th), ("weight", self.n_w)):
                values = [t.value for t in tt.tunables(tree, kind)]
                padded = list(values) + [0.0] * (-len(values) % 4)
                vecs += [tuple(padded[i:i + 4]) for i in range(0, max(count, 0), 4)]
        block = np.concatenate([r.ravel() for r in rows] + [np.asarray(vecs, np.float32).ravel()])
        return block.astype(np.float32).tobytes()


# The parameter block: mat4s and vec4s only, so std140 packs it with no padding.
def _params_struct(n_tf, n_th, n_w) -> str:
    members = ["mat4 cam_to_world;", "mat4 world_to_index;", "vec4 tile;", "vec4 vol_shape4;",
               "vec4 camera4;", "vec4 opacity4;", "vec4 background4;", "vec4 shading;", "vec4 light4;",
               "vec4 outline4;", "vec4 outline_t4;", "vec4 reach_z0_4[2];"]
    members += [f"vec4 dom{j}_4;" for j in range(n_tf)]
    if n_th:
        members.append(f"vec4 th4[{(n_th + 3) // 4}];")
    if n_w:
        members.append(f"vec4 w4[{(n_w + 3) // 4}];")
    return "struct RayParams {\n  " + "\n  ".join(members) + "\n};\n"


_PARAM_NAMES = """
#define cam_to_world P.cam_to_world
#define world_to_index P.world_to_index
#define tile P.tile
#define vol_shape P.vol_shape4.xyz
#define half_extent P.camera4.xy
#define projection int(P.camera4.z)
#define step_mm P.camera4.w
#define opacity_scale P.opacity4.x
#define ert P.opacity4.y
#define lut_row P.opacity4.z
#define reach_z0(octant) int(P.reach_z0_4[(octant) / 4][(octant) % 4])
#define background P.background4.rgb
#define model MODEL_ID
#define shading P.shading
#define light_dir P.light4.xyz
#define use_light int(P.light4.w)
#define outline_color P.outline4.rgb
#define outline_mode OUTLINE_ID
#define outline_t P.outline_t4.x
#define use_blocks USE_BLOCKS
#define th(j) P.th4[(j) / 4][(j) % 4]
#define w(j) P.w4[(j) / 4][(j) % 4]
"""


