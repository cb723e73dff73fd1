"""Image stacks: a folder of TIFF, PNG, JPEG or BMP slices, a multi-page TIFF, an OME-TIFF or
an ImageJ hyperstack (micro-CT, microscopy, museum and lab scans).

TIFF goes through tifffile (structure, OME-XML and ImageJ metadata, and the pixels of
uncompressed, deflate and PackBits pages); pages in a compression tifffile cannot decode
without imagecodecs (LZW, JPEG) are decoded by Pillow's libtiff, and PNG, JPEG and BMP
slices by Pillow. Anything neither decodes is one line naming the compression.

Geometry. Slices are placed as an axial stack: the first slice (in natural order of the file
names, ``slice_2`` before ``slice_10``) lowest, each image's row 0 at the top, as a viewer
shows it. Spacing comes from the files where they hold it: OME's PhysicalSize (µm unless
its unit says otherwise), ImageJ's ``spacing`` and ``unit`` with its resolution tags, a TIFF's
resolution in centimetres or inches, a PNG/JPEG/BMP resolution; 72 and 96 dpi are writers'
defaults and never taken as a size. What no file says is assumed and said in a note: the
slice distance equal to the pixel size, or 1 mm voxels when nothing is known.

Memory: the declared shape is checked against the read limit before anything is allocated;
pages are decoded one at a time into the one array of the stack's own type (a 16-bit stack
costs 2 bytes a voxel). Color pages are reduced to their luma (units.luma), with a note;
of several channels the first is read, with a note.
"""
from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET

import numpy as np
from PIL import Image, UnidentifiedImageError

from ..channels import MAX_CHANNELS, RGB_NAMES, Channel, color_from_int, color_from_wavelength, luma_of_channels
from ..errors import VolumeReadError
from ..lazy import lazy_module
from ..volume import AXIAL, Volume
from .header_values import number
from .limits import check_declared, check_frame_count
from .slice_stream import SliceStream
from .units import DEFAULT_DPI, luma, mm_per

tifffile = lazy_module("tifffile")

IMAGE_SUFFIXES = {".tif": "TIFF", ".tiff": "TIFF", ".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".bmp": "BMP"}
MAX_SLICES = 100_000           # files in one stack folder
MAX_SLICE_PIXELS = 1 << 28     # pixels of one slice (16384 x 16384), checked from its header before decoding
_XML_LIMIT = 1 << 22           # bytes of OME-XML parsed


def natural_key(name: str):
    """Sort key that orders numbers by value: slice_2 before slice_10."""
    return [(0, int(t), "") if t.isdigit() else (1, 0, t.lower()) for t in re.split(r"(\d+)", name) if t]


def image_files(folder: str) -> dict[str, list[str]]:
    """{kind: [paths in natural order]} of the image slices directly in ``folder`` (TIFF,
    PNG, JPEG, BMP; hidden files and others left out)."""
    found: dict[str, list[str]] = {}
    try:
        names = os.listdir(folder)
    except OSError as err:
        raise VolumeReadError(f"cannot list the folder '{folder}': {err.strerror}") from err
    for name in sorted(names, key=natural_key):
        kind = IMAGE_SUFFIXES.get(os.path.splitext(name)[1].lower())
        path = os.path.join(folder, name)
        if kind and not name.startswith(".") and os.path.isfile(path):
            found.setdefault(kind, []).append(path)
    return found


def read_image_stack(path: str, spacing=None, limit: int | None = None, progress=None) -> Volume:
    """A folder of slices or one (multi-page, OME, ImageJ) TIFF as a Volume; ``spacing``
    (z, y, x) mm, when given, replaces what the files say (a note tells both). One slice
    of a stack chosen (a PNG, JPEG or BMP file, or a one-page TIFF beside others) stands
    for its folder, as one DICOM file stands for its series."""
    if os.path.isdir(path):
        return _read_folder(path, spacing, limit, progress)
    folder = os.path.dirname(os.path.abspath(path))
    kind = IMAGE_SUFFIXES.get(os.path.splitext(path)[1].lower())
    if (kind and kind != "TIFF") or (kind == "TIFF" and _one_page(path)
                                     and len(image_files(folder).get(kind, [])) > 1):
        volume = _read_folder(folder, spacing, limit, progress)
        volume.meta["notes"].insert(0, f"'{os.path.basename(path)}' is one slice of a stack: the "
                                       f"{volume.shape[0]} slices of its folder are read")
        return volume
    return _read_tiff_file(path, spacing, limit, progress)


def _one_page(path: str) -> bool:
    """Whether ``path`` is a whole one-page TIFF (a slice of its folder's stack); a file
    whose page data runs past its end is not (it is read alone, and said truncated)."""
    try:
        size = os.path.getsize(path)
        with tifffile.TiffFile(path) as tif:
            if len(tif.pages) != 1:
                return False
            page = tif.pages[0]
            declared = int(np.prod(tif.series[0].shape[:-2])) if tif.series and len(tif.series[0].shape) > 2 \
                and tif.series[0].shape[-1] not in (3, 4) else 1       # (a writer's metadata says how many pages)
            return declared == 1 and all(o + n <= size for o, n in zip(page.dataoffsets, page.databytecounts))
    except Exception:         # (tifffile raises many types for damaged files: the reader says what is wrong)
        return False


# ----------------------------------------------------------------------------- folders

def _read_folder(folder: str, spacing, limit, progress) -> Volume:
    kinds = image_files(folder)
    if not kinds:
        raise VolumeReadError(f"'{folder}' holds no image slices (TIFF, PNG, JPEG or BMP)")
    kind = max(kinds, key=lambda k: len(kinds[k]))
    files = kinds[kind]
    notes = []
    others = sum(len(v) for k, v in kinds.items() if k != kind)
    if others:
        notes.append(f"{others} image file(s) of another kind beside the {len(files)} {kind} slices are left out")
    if len(files) > MAX_SLICES:
        raise VolumeReadError(f"'{folder}' holds {len(files)} {kind} files, more than a stack Volumina reads "
                              f"({MAX_SLICES}); give a folder of one stack")
    first = _slice_info(files[0])
    for f in files[1:]:
        info = _slice_info(f)
        if info.shape != first.shape:
            raise VolumeReadError(f"slice '{os.path.basename(f)}' is {info.shape[1]} x {info.shape[0]} pixels, "
                                  f"'{os.path.basename(files[0])}' {first.shape[1]} x {first.shape[0]}: a stack "
                                  "needs slices of one size")
    h, w = first.shape
    check_declared(folder, (len(files), h, w), max(first.dtype.itemsize, 1) * (4 if first.color else 1), limit,
                   what="voxels (slices x rows x columns)")        # (color: red, green, blue and luma)
    sample = _decode_raw(files[0], kind)                   # its type (and color) is the stack's
    if sample.ndim == 3 and sample.shape[-1] in (3, 4):     # color slices: red, green, blue kept
        return _read_color_folder(folder, files, kind, sample, first, spacing, notes, progress)
    sample = _one_value(sample, notes, files[0])
    data = np.empty((len(files), h, w), sample.dtype)
    data[0] = sample
    for z, f in enumerate(files[1:], 1):
        data[z] = _cast(_decode_slice(f, kind, notes), sample.dtype, f)
        if progress and z % 8 == 7:
            progress((z + 1) / len(files), f"reading {kind} slices")
    if first.pages > 1:
        notes.append(f"'{os.path.basename(files[0])}' holds {first.pages} pages; the first page of each file is "
                     "a slice")
    found = first.spacing_yx
    z_mm = first.z_mm
    return _volume(data, found, z_mm, first.source, spacing, notes, os.path.basename(os.path.normpath(folder)),
                   f"{kind.lower()} stack")


def _read_color_folder(folder, files, kind, sample, first, spacing, notes, progress) -> Volume:
    """A folder of color slices: their red, green and blue as channels (a color study, its
    luma the scalar); alpha is left out."""
    h, w = sample.shape[:2]
    rgb = np.empty((3, len(files), h, w), sample.dtype)
    for z, f in enumerate(files):
        arr = sample if z == 0 else _decode_raw(f, kind)
        if arr.ndim != 3 or arr.shape[-1] not in (3, 4):
            raise VolumeReadError(f"slice '{os.path.basename(f)}' is not a color image like "
                                  f"'{os.path.basename(files[0])}': a stack needs slices of one kind")
        rgb[:, z] = np.moveaxis(_cast(arr[..., :3], sample.dtype, f), -1, 0)
        if progress and z % 8 == 7:
            progress((z + 1) / len(files), f"reading {kind} slices")
    channels = [Channel(RGB_NAMES[k], rgb[k]) for k in range(3)]
    notes.append("color slices: shown in their own colors" + ("; their alpha is left out"
                                                              if sample.shape[-1] == 4 else ""))
    return _volume(luma_of_channels(channels), first.spacing_yx, first.z_mm, first.source, spacing, notes,
                   os.path.basename(os.path.normpath(folder)), f"{kind.lower()} stack", channels=channels,
                   true_color=True)


def _decode_raw(path: str, kind: str) -> np.ndarray:
    """A slice's pixels as its file holds them (color samples last), decoded."""
    if kind == "TIFF":
        try:
            with tifffile.TiffFile(path) as tif:
                return _tiff_page(tif, tif.pages[0], 0, path)
        except (tifffile.TiffFileError, OSError, ValueError) as err:
            raise VolumeReadError(f"'{path}' is not a readable TIFF file: {_line(err)}") from err
    return _pillow_pixels(path, 0)


class _SliceInfo:
    def __init__(self, shape, dtype, spacing_yx=None, z_mm=None, source="", pages=1, color=False):
        self.shape, self.dtype, self.spacing_yx, self.z_mm, self.source, self.pages = \
            tuple(shape), np.dtype(dtype), spacing_yx, z_mm, source, pages
        self.color = color


def _slice_info(path: str) -> _SliceInfo:
    """Size, value type and what the file says of its pixel size, from its header only; a
    slice larger than MAX_SLICE_PIXELS is refused before it is decoded."""
    info = _header_info(path)
    if info.shape[0] * info.shape[1] > MAX_SLICE_PIXELS:
        raise VolumeReadError(f"'{path}' declares {info.shape[1]} x {info.shape[0]} pixels, more than a slice "
                              f"Volumina decodes ({MAX_SLICE_PIXELS:.3g} pixels); downsample the slices first")
    return info


def _header_info(path: str) -> _SliceInfo:
    if path.lower().endswith((".tif", ".tiff")):
        try:
            with tifffile.TiffFile(path) as tif:
                page = tif.pages[0]
                shape, dtype = page.shape, page.dtype
                spacing, z_mm, source = _tiff_spacing(tif, page, path)
                pages = len(tif.pages)
        except (tifffile.TiffFileError, OSError, ValueError, KeyError, IndexError) as err:
            raise VolumeReadError(f"'{path}' is not a readable TIFF file: {_line(err)}") from err
        color = len(shape) == 3 and shape[-1] in (3, 4)
        if color:
            shape = shape[:2]
        elif len(shape) != 2:
            raise VolumeReadError(f"'{path}' holds a page of shape {shape}; a slice is one 2D image")
        return _SliceInfo(shape, dtype if dtype is not None else np.uint8, spacing, z_mm, source, pages, color)
    image = _open_pillow(path)
    with image:
        mode, size = image.mode, image.size
        dpi = image.info.get("dpi")
    dtype = {"I;16": np.uint16, "I;16L": np.uint16, "I;16B": np.uint16, "I": np.int32, "F": np.float32}.get(
        mode, np.uint8)                                   # (for the size check; the pixels say their own)
    spacing = None
    if dpi and all(_measured_dpi(d) for d in dpi[:2]):
        spacing = (25.4 / float(dpi[1]), 25.4 / float(dpi[0]))
    return _SliceInfo((size[1], size[0]), dtype, spacing, None, "the images' resolution" if spacing else "",
                      color=mode in ("RGB", "RGBA", "P", "PA", "CMYK", "YCbCr", "LAB", "HSV"))


def _open_pillow(path: str):
    """The image at ``path`` opened (its header only, until pixels are asked for). Pillow's
    own bomb check is off: every slice's size is checked against the read limit from its
    header (check_declared) before a pixel is decoded, with the sizes named."""
    previous = Image.MAX_IMAGE_PIXELS
    Image.MAX_IMAGE_PIXELS = None
    try:
        return Image.open(path)
    except (UnidentifiedImageError, OSError, ValueError) as err:
        raise VolumeReadError(f"'{path}' is not a readable image: {_line(err)}") from err
    finally:
        Image.MAX_IMAGE_PIXELS = previous


def _decode_slice(path: str, kind: str, notes: list) -> np.ndarray:
    if kind == "TIFF":
        try:
            with tifffile.TiffFile(path) as tif:
                page = tif.pages[0]
                arr = _tiff_page(tif, page, 0, path)
        except (tifffile.TiffFileError, OSError, ValueError) as err:
            raise VolumeReadError(f"'{path}' is not a readable TIFF file: {_line(err)}") from err
    else:
        arr = _pillow_pixels(path, 0)
    return _one_value(arr, notes, path)


def _pillow_pixels(path: str, frame: int) -> np.ndarray:
    """Pixels of image ``frame`` of ``path`` decoded by Pillow (gray as it is, palette and
    color as RGB for luma)."""
    image = _open_pillow(path)
    try:
        with image:
            if frame:
                image.seek(frame)
            if image.mode in ("P", "PA", "CMYK", "YCbCr", "LAB", "HSV"):
                image = image.convert("RGB")
            elif image.mode == "LA":
                image = image.getchannel("L")
            arr = np.asarray(image)
    except (OSError, ValueError, EOFError) as err:
        raise VolumeReadError(f"cannot decode '{path}': {_line(err)}") from err
    return arr.astype(np.uint8) if arr.dtype == bool else arr


def _one_value(arr: np.ndarray, notes: list, path: str) -> np.ndarray:
    if arr.ndim == 3 and arr.shape[-1] in (3, 4):
        note = "the slices are color images; each pixel is read as its luma (0.2126 R + 0.7152 G + 0.0722 B)"
        if note not in notes:
            notes.append(note)
        return luma(arr)
    if arr.ndim != 2:
        raise VolumeReadError(f"'{path}' holds an image of shape {arr.shape}; a slice is one 2D image")
    return arr


def _cast(arr: np.ndarray, dtype, path: str) -> np.ndarray:
    if arr.dtype != dtype and not np.can_cast(arr.dtype, dtype, "safe"):
        raise VolumeReadError(f"slice '{os.path.basename(path)}' holds {arr.dtype} values, the first slice "
                              f"{dtype}: a stack needs slices of one type")
    return arr


# ----------------------------------------------------------------------------- TIFF files

_SLICE_AXES = "ZIQ"     # tifffile's axis letters for slices: Z, a generic image sequence I, unknown Q


def _read_tiff_file(path: str, spacing, limit, progress) -> Volume:
    notes = []
    try:
        with tifffile.TiffFile(path) as tif:
            if not tif.series:
                raise VolumeReadError(f"'{path}' holds no images")
            if len(tif.series) > 1:
                notes.append(f"'{os.path.basename(path)}' holds {len(tif.series)} image series; the first is read")
            series = tif.series[0]
            axes, shape = series.axes, tuple(series.shape)
            planar = [(a, n) for a, n in zip(axes, shape) if a not in "YXS"]
            if "Y" not in axes or "X" not in axes:
                raise VolumeReadError(f"'{path}' holds images with axes {axes}; Volumina reads stacks of 2D images")
            sizes = {a: n for a, n in planar}
            for a, n in planar:
                if a not in _SLICE_AXES + "TC" and n > 1:
                    raise VolumeReadError(f"'{path}' has a '{a}' axis of {n} images besides its slices; Volumina "
                                          "reads slices (Z), time (T) and channels (C)")
            slices = next((a for a in axes if a in _SLICE_AXES), None)
            nz = sizes.get(slices, 1)
            nt, nc = sizes.get("T", 1), sizes.get("C", 1)
            check_frame_count(path, nt, "its time axis (T)")
            samples = shape[axes.index("S")] if "S" in axes else 1
            h, w = shape[axes.index("Y")], shape[axes.index("X")]
            dtype = series.dtype
            if nc > MAX_CHANNELS:
                raise VolumeReadError(f"'{path}' holds {nc} channels; Volumina shows up to {MAX_CHANNELS}: keep "
                                      "the ones you need (Fiji: Image > Color > Arrange Channels)")
            color = samples in (3, 4) and nc == 1
            planes = samples if color else nc
            check_declared(path, (nt, nz, h, w), dtype.itemsize * max(planes, 1), limit,
                           what="voxels (frames x slices x rows x columns)")
            page_shape = [n for a, n in planar]
            pages = series.pages
            if len(pages) != int(np.prod(page_shape, dtype=np.int64)):
                raise VolumeReadError(f"'{path}' declares {int(np.prod(page_shape))} images but holds {len(pages)}; "
                                      "the file is incomplete")
            stack = np.empty((planes, nt, nz, h, w), dtype)
            total, done = nt * nz * nc, 0
            for c in range(nc):
                for t in range(nt):
                    for z in range(nz):
                        index = {"T": t, "C": c, **({slices: z} if slices else {})}
                        k = int(np.ravel_multi_index([index.get(a, 0) for a, _ in planar], page_shape)) \
                            if planar else 0
                        page = _tiff_page(tif, pages[k], k, path)
                        if color:            # (contiguous samples come last, planar ones first)
                            stack[:, t, z] = page if page.shape == (samples, h, w) else \
                                np.moveaxis(page.reshape(h, w, samples), -1, 0)
                        else:
                            stack[c, t, z] = page.reshape(h, w) if page.ndim == 2 or samples == 1 else \
                                _one_value(page, notes, path)
                        done += 1
                        if progress and done % 8 == 0:
                            progress(done / total, "reading TIFF pages")
            spacing_yx, z_mm, source = _tiff_spacing(tif, tif.pages[0], path, notes)
            times = _tiff_times(tif, nt, path)
            described = _tiff_channels(tif, planes, color, path)
    except (tifffile.TiffFileError, OSError, ValueError, KeyError, IndexError) as err:
        raise VolumeReadError(f"'{path}' is not a readable TIFF file: {_line(err)}") from err
    name = os.path.basename(path)
    for ext in (".ome.tiff", ".ome.tif", ".tiff", ".tif"):
        if name.lower().endswith(ext):
            name = name[:-len(ext)]
            break
    if nt == 1:
        stack = stack[:, 0]
    channels = [Channel(d["name"], stack[k], d.get("color"), d.get("window")) for k, d in enumerate(described)]
    if color:
        notes.append(f"a color image ({'RGBA' if samples == 4 else 'RGB'}): shown in its own colors")
        return _volume(luma_of_channels(channels), spacing_yx, z_mm, source, spacing, notes, name, "tiff", times,
                       channels=channels[:3], true_color=True)
    if nc > 1:
        notes.append(f"{nc} channels: {', '.join(c.name for c in channels)}, each in its own color")
        return _volume(channels[0].data, spacing_yx, z_mm, source, spacing, notes, name, "tiff", times,
                       channels=channels)
    return _volume(stack[0], spacing_yx, z_mm, source, spacing, notes, name, "tiff", times)


def _tiff_channels(tif, planes: int, color: bool, path: str) -> list[dict]:
    """{'name', 'color', 'window'} of each channel as the file says it: OME's Channel
    elements (Name, Color, EmissionWavelength), ImageJ's LUTs and Ranges; a color image's
    red, green, blue (alpha)."""
    if color:
        return [{"name": RGB_NAMES[k]} for k in range(planes)]
    out = [{"name": f"channel {k + 1}"} for k in range(planes)]
    if tif.is_ome:
        for k, ch in enumerate(_ome_channels(tif.ome_metadata)[:planes]):
            if ch.get("Name"):
                out[k]["name"] = str(ch["Name"])
            if ch.get("Color") is not None:
                try:
                    out[k]["color"] = color_from_int(int(ch["Color"]))
                except ValueError:
                    pass          # (a color that is no number: the defaults choose one)
            elif ch.get("EmissionWavelength") is not None:
                out[k]["color"] = color_from_wavelength(number(ch["EmissionWavelength"], "EmissionWavelength", path,
                                                               positive=True))
    elif tif.is_imagej:
        meta = tif.imagej_metadata or {}
        luts = meta.get("LUTs") or []
        for k, lut in enumerate(luts[:planes]):
            lut = np.asarray(lut)
            if lut.shape == (3, 256):
                top = lut[:, 255].astype(float) / 255.0
                if top.max() > 0:
                    out[k]["color"] = tuple(float(v) for v in top / top.max())
        ranges = meta.get("Ranges")
        if ranges is not None and len(ranges) >= 2 * planes:
            for k in range(planes):
                lo, hi = float(ranges[2 * k]), float(ranges[2 * k + 1])
                if np.isfinite(lo) and np.isfinite(hi) and hi > lo:
                    out[k]["window"] = (lo, hi)
        labels = meta.get("Labels")
        if isinstance(labels, (list, tuple)) and len(labels) == planes and all(isinstance(x, str) and x
                                                                              for x in labels):
            for k, label in enumerate(labels):
                out[k]["name"] = label
    names = [d["name"] for d in out]
    for k, d in enumerate(out):              # two channels of one name stay two
        if names.count(d["name"]) > 1:
            d["name"] = f"{d['name']} ({k + 1})"
    return out


def _ome_channels(xml: str | None) -> list[dict]:
    """The attributes of the OME-XML's first Pixels' Channel elements, in order."""
    if not xml or len(xml) > _XML_LIMIT:
        return []
    try:
        root = ET.fromstring(xml)
    except ET.ParseError:
        return []
    for el in root.iter():
        if el.tag.rsplit("}", 1)[-1] == "Pixels":
            return [dict(c.attrib) for c in el if c.tag.rsplit("}", 1)[-1] == "Channel"]
    return []


def _tiff_page(tif, page, index: int, path: str) -> np.ndarray:
    """One page's pixels: tifffile's decoders, else Pillow's libtiff (LZW, JPEG...)."""
    try:
        return page.asarray()
    except Exception as err:         # tifffile's decoders (zlib, LZW...) raise many types for damaged pages
        if "imagecodecs" not in str(err):
            raise VolumeReadError(f"cannot decode page {index + 1} of '{path}': its data is damaged or truncated "
                                  f"({_line(err)})") from err
        compression = getattr(getattr(page, "compression", None), "name", "this compression")
    try:
        return _pillow_pixels(path, index)
    except VolumeReadError as err:
        raise VolumeReadError(f"'{path}' is compressed as {compression}, which Volumina cannot decode ({err}); "
                              "save the stack uncompressed or with deflate, LZW or PackBits") from None


def _rational(tag) -> float | None:
    if tag is None:
        return None
    value = tag.value
    try:
        num, den = value if isinstance(value, tuple) else (value, 1)
        r = float(num) / float(den)
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    return r if np.isfinite(r) and r > 0 else None


def _tiff_spacing(tif, page, path: str, notes: list | None = None):
    """((dy, dx) mm or None, slice distance in mm or None, where they come from)."""
    if tif.is_ome:
        pixels = _ome_pixels(tif.ome_metadata, path, notes)
        if pixels is not None:
            sizes = []
            for ax in "YXZ":
                value = pixels.get(f"PhysicalSize{ax}")
                unit = pixels.get(f"PhysicalSize{ax}Unit", "µm")
                sizes.append(None if value is None else _positive(value, f"PhysicalSize{ax}", path)
                             * mm_per(unit, path, default="µm"))
            yx = (sizes[0], sizes[1]) if sizes[0] and sizes[1] else None
            return yx, sizes[2], "the OME-XML PhysicalSize"
    xres, yres = _rational(page.tags.get("XResolution")), _rational(page.tags.get("YResolution"))
    if tif.is_imagej:
        meta = tif.imagej_metadata or {}
        unit = str(meta.get("unit", "") or "")
        per = mm_per(unit, path) if unit and unit.lower() not in ("pixel", "pixels") else None
        if per is not None:
            yx = (per / yres, per / xres) if xres and yres else None
            z = meta.get("spacing")
            z_mm = _positive(z, "spacing", path) * per if z is not None else None
            return yx, z_mm, f"the ImageJ metadata (unit {unit})"
    unit_tag = page.tags.get("ResolutionUnit")
    unit = int(getattr(unit_tag, "value", 2) or 2)
    if xres and yres and unit in (2, 3):
        per = 25.4 if unit == 2 else 10.0
        if unit == 3 or (_measured_dpi(xres) and _measured_dpi(yres)):
            return (per / yres, per / xres), None, "the TIFF resolution tags"
    return None, None, ""


def _measured_dpi(dpi) -> bool:
    try:
        d = float(dpi)
    except (TypeError, ValueError):
        return False
    return np.isfinite(d) and d > 1.0 and not any(abs(d - x) < 0.5 for x in DEFAULT_DPI)


def _ome_pixels(xml: str | None, path: str, notes: list | None = None) -> dict | None:
    """The OME-XML's Pixels attributes; None (and a note) when the XML is not well-formed:
    the pixels are read without its sizes."""
    if not xml:
        return None
    if len(xml) > _XML_LIMIT:
        raise VolumeReadError(f"'{path}': its OME-XML is {len(xml) / 2**20:.1f} MiB, more than Volumina parses "
                              f"({_XML_LIMIT >> 20} MiB)")
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as err:
        note = f"its OME-XML metadata is not well-formed ({err}): its sizes and times are not used"
        if notes is not None and note not in notes:
            notes.append(note)
        return None
    for el in root.iter():
        if el.tag.rsplit("}", 1)[-1] == "Pixels":
            return dict(el.attrib)
    return None


def _tiff_times(tif, nt: int, path: str = ""):
    """The frames' times (ms) from ImageJ's finterval or OME's TimeIncrement (each checked
    as a number naming its field), None when neither says."""
    if nt <= 1:
        return None
    step_ms = None
    if tif.is_imagej:
        fi = (tif.imagej_metadata or {}).get("finterval")
        if fi is not None:
            step_ms = number(fi, "the ImageJ finterval", path, positive=True) * 1000.0
    elif tif.is_ome:
        pixels = _ome_pixels(tif.ome_metadata, path) or {}
        if "TimeIncrement" in pixels:
            per = {"s": 1000.0, "ms": 1.0, "min": 60000.0, "h": 3.6e6, "µs": 1e-3}
            step_ms = number(pixels["TimeIncrement"], "the OME TimeIncrement", path, positive=True) \
                * per.get(pixels.get("TimeIncrementUnit", "s"), 1000.0)
    if step_ms is None or not np.isfinite(step_ms) or step_ms <= 0:
        return None
    return np.arange(nt) * step_ms


def _positive(value, field: str, path: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not (np.isfinite(v) and v > 0):
        raise VolumeReadError(f"'{path}': {field} is {value!r}, not a positive size; give the spacing with --spacing")
    return v


def stack_stream(path: str, spacing=None):
    """A folder of slices (or one slice standing for its folder) as a core/io/streams.py
    SliceStream: each file decoded when its slice is asked for. None for a single TIFF
    file of its own (multi-page, OME, ImageJ): it is read whole."""
    folder = path if os.path.isdir(path) else os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(path):
        kind = IMAGE_SUFFIXES.get(os.path.splitext(path)[1].lower())
        if not kind or (kind == "TIFF" and not (_one_page(path) and len(image_files(folder).get(kind, [])) > 1)):
            return None
    kinds = image_files(folder)
    if not kinds:
        return None
    kind = max(kinds, key=lambda k: len(kinds[k]))
    files = kinds[kind]
    notes: list = []
    first = _slice_info(files[0])
    raw = _decode_raw(files[0], kind)
    if raw.ndim == 3 and raw.shape[-1] in (3, 4):
        return None          # color slices are read whole: their channels come too (_read_color_folder)
    sample = _one_value(raw, notes, files[0])
    if sample.shape != first.shape:
        return None
    found_yx, z_mm = first.spacing_yx, first.z_mm
    spacing_zyx = _spacing(found_yx, z_mm, first.source, spacing, notes)
    notes.append("the files store no orientation: the slices are placed as an axial stack, the first one lowest")

    def read(z: int):
        arr = sample if z == 0 else _decode_slice(files[z], kind, notes)
        if arr.shape != first.shape:
            raise VolumeReadError(f"slice '{os.path.basename(files[z])}' is {arr.shape[1]} x {arr.shape[0]} pixels, "
                                  f"'{os.path.basename(files[0])}' {first.shape[1]} x {first.shape[0]}: a stack "
                                  "needs slices of one size")
        return _cast(arr, sample.dtype, files[z])
    return SliceStream((len(files), *first.shape), sample.dtype, spacing_zyx, np.zeros(3), AXIAL.copy(), read,
                       name=os.path.basename(os.path.normpath(folder)) or "stack",
                       meta={"source": f"{kind.lower()} stack", "notes": notes}, path=folder)


# ----------------------------------------------------------------------------- geometry

def _spacing(found_yx, z_mm, source, given, notes) -> tuple:
    """The stack's spacing (z, y, x) mm: ``given``, else what the files say, else 1 mm; the
    notes say which."""
    if given is not None:
        spacing = tuple(float(s) for s in given)
        if found_yx:
            notes.append(f"the spacing given, {_mm(spacing)}, replaces {_mm((z_mm or found_yx[1], *found_yx))} "
                         f"from {source}")
    elif found_yx:
        if z_mm:
            spacing = (z_mm, *found_yx)
            notes.append(f"spacing {_mm(spacing)} from {source}")
        else:
            spacing = (found_yx[1], *found_yx)
            notes.append(f"pixels of {found_yx[1]:.6g} x {found_yx[0]:.6g} mm from {source}; no file gives the "
                         f"distance between slices, so it is taken equal to the pixel width (give --spacing Z Y X "
                         "to set it)")
    else:
        spacing = (1.0, 1.0, 1.0)
        notes.append("the files give no pixel size: 1 mm voxels are assumed (give --spacing Z Y X, or the import "
                     "dialog's spacing, to set it)")
    return spacing


def _volume(data, found_yx, z_mm, source, given, notes, name, what, times=None, channels=(),
            true_color=False) -> Volume:
    spacing = _spacing(found_yx, z_mm, source, given, notes)
    notes.append("the files store no orientation: the slices are placed as an axial stack, the first one lowest")
    return Volume(data=data, spacing=spacing, name=name or "stack", times=times,
                  meta={"source": what, "notes": notes}, channels=list(channels), true_color=true_color)


def _mm(zyx) -> str:
    """(z, y, x) mm as people read it: x by y by z."""
    z, y, x = zyx
    return f"{x:.6g} x {y:.6g} x {z:.6g} mm (x, y, z)"


def _line(err) -> str:
    return " ".join(str(err).split())[:200]
