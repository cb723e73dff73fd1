"""Reading the images Blender writes (its PNGs use row filters core's small reader does not)."""
import numpy as np


def blender_pixels(bpy, path) -> np.ndarray:
    """(h, w, 4) 0-255 floats as stored (sRGB), row 0 at the top, via Blender's loader."""
    img = bpy.data.images.load(str(path))
    try:
        img.colorspace_settings.name = "Non-Color"          # the stored bytes, not linearised
        w, h = img.size
        px = np.array(img.pixels[:], np.float32).reshape(h, w, 4)[::-1]
    finally:
        bpy.data.images.remove(img)
    return px * 255.0
