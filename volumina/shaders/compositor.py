"""Post-processing of Cycles/EEVEE renders in Blender's compositor, the same kernels as
core/enhance.py (thesis 3.2.2): Render Layers -> Convolve (a 3x3 float kernel image, not
normalised) -> for the high-pass, a Mix node in Screen mode with the original.

Measured against core.enhance on random images (tests/test_blender_render.py): identical
inside the image (max difference 2e-7); on the outer one-pixel frame the compositor's
Convolve pads with zeros where core repeats the edge pixel, so border pixels differ by up
to the kernel's weight on the missing neighbours (for the high-pass 3m/8 of the border
value). The compositor works on linear scene colors before the view transform, as
core.enhance does on Volumina's linear renders.
"""
from __future__ import annotations

import bpy
import numpy as np

from ..core import enhance
from .node_builder import NodeBuilder

GROUP_NAME = "Volumina Post-processing"


def _kernel_image(name: str, kernel: np.ndarray) -> bpy.types.Image:
    img = bpy.data.images.get(name)
    if img is None or tuple(img.size) != (3, 3):
        if img is not None:
            bpy.data.images.remove(img)
        img = bpy.data.images.new(name, 3, 3, float_buffer=True, alpha=True)
    img.colorspace_settings.name = "Non-Color"
    rgba = np.repeat(np.asarray(kernel, np.float32)[..., None], 4, axis=2)
    rgba[..., 3] = 1.0
    img.pixels.foreach_set(rgba[::-1].ravel())   # image rows run from the bottom
    img.pack()
    return img


def kernel_for(spec: str) -> tuple[str, np.ndarray]:
    name, params = enhance.parse_post(spec)
    if name == "highpass":
        return name, enhance.highpass_kernel(params["m"])
    return name, {"blur": enhance.BLUR, "sharpen": enhance.SHARPEN, "emboss": enhance.EMBOSS}[name]


def build_post_group(spec: str, source=None) -> bpy.types.NodeTree:
    """A compositor node group applying ``spec`` ('highpass:m=0.5', 'blur', ...) to the
    render (or to ``source``, an Image, for tests)."""
    name, kernel = kernel_for(spec)
    ng = bpy.data.node_groups.get(GROUP_NAME)
    if ng is not None:
        bpy.data.node_groups.remove(ng)
    ng = bpy.data.node_groups.new(GROUP_NAME, "CompositorNodeTree")
    ng.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    b = NodeBuilder(ng)
    src = b.node("CompositorNodeRLayers") if source is None else b.node("CompositorNodeImage", image=source)
    kern = b.node("CompositorNodeImage", image=_kernel_image(f"{GROUP_NAME} kernel", kernel))
    conv = b.node("CompositorNodeConvolve", inputs={"Image": src.outputs["Image"], "Kernel Data Type": "Color",
                                                    "Normalize Kernel": False})
    color_kernel = [s for s in conv.inputs if s.name == "Kernel" and s.bl_idname == "NodeSocketColor"][0]
    b.link(kern.outputs["Image"], color_kernel)
    result = conv.outputs["Image"]
    if name == "highpass":
        result = b.mix_color(1.0, src.outputs["Image"], conv.outputs["Image"], blend_type="SCREEN", clamp_result=True)
    b.link(result, b.node("NodeGroupOutput").inputs[0])
    return ng


class post_compositor:
    """Context manager: the scene composites with ``spec`` during a render, and gets its
    own compositor setting back afterwards (the scene stays as it was)."""

    def __init__(self, scene, spec: str | None):
        self.scene, self.spec = scene, spec

    def __enter__(self):
        self.saved = (self.scene.compositing_node_group, self.scene.render.use_compositing)
        if self.spec:
            self.scene.compositing_node_group = build_post_group(self.spec)
            self.scene.render.use_compositing = True
        return self

    def __exit__(self, *exc):
        group, use = self.saved
        self.scene.compositing_node_group = group
        self.scene.render.use_compositing = use
        if self.spec:
            ng = bpy.data.node_groups.get(GROUP_NAME)
            if ng is not None:
                bpy.data.node_groups.remove(ng)
            img = bpy.data.images.get(f"{GROUP_NAME} kernel")
            if img is not None:
                bpy.data.images.remove(img)
        return False
