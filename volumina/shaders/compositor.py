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

from ..core import enhance as E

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
    name, params = E.parse_post(spec)
    if name == "highpass":
        return name, E.highpass_kernel(params["m"])
    return name, {"blur": E.BLUR, "sharpen": E.SHARPEN, "emboss": E.EMBOSS}[name]


def build_post_group(spec: str, source=None) -> bpy.types.NodeTree:
    """A compositor node group applying ``spec`` ('highpass:m=0.5', 'blur', ...) to the
    render (or to ``source``, an Image, for tests)."""
    name, kernel = kernel_for(spec)
    ng = bpy.data.node_groups.get(GROUP_NAME)
    if ng is not None:
        bpy.data.node_groups.remove(ng)
    ng = bpy.data.node_groups.new(GROUP_NAME, "CompositorNodeTree")
    ng.interface.new_socket("Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    if source is None:
        src = ng.nodes.new("CompositorNodeRLayers")
    else:
        src = ng.nodes.new("CompositorNodeImage")
        src.image = source
    kern = ng.nodes.new("CompositorNodeImage")
    kern.image = _kernel_image(f"{GROUP_NAME} kernel", kernel)
    conv = ng.nodes.new("CompositorNodeConvolve")
    conv.inputs["Kernel Data Type"].default_value = "Color"
    conv.inputs["Normalize Kernel"].default_value = False
    ng.links.new(src.outputs["Image"], conv.inputs["Image"])
    color_kernel = [s for s in conv.inputs if s.name == "Kernel" and s.bl_idname == "NodeSocketColor"][0]
    ng.links.new(kern.outputs["Image"], color_kernel)
    out = ng.nodes.new("NodeGroupOutput")
    result = conv.outputs["Image"]
    if name == "highpass":
        mix = ng.nodes.new("ShaderNodeMix")
        mix.data_type, mix.blend_type, mix.clamp_result = "RGBA", "SCREEN", True
        _socket(mix.inputs, "Factor_Float").default_value = 1.0
        ng.links.new(src.outputs["Image"], _socket(mix.inputs, "A_Color"))
        ng.links.new(conv.outputs["Image"], _socket(mix.inputs, "B_Color"))
        result = _socket(mix.outputs, "Result_Color")
    ng.links.new(result, out.inputs[0])
    return ng


def _socket(sockets, identifier):
    return next(s for s in sockets if s.identifier == identifier)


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
