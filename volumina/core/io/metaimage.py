"""MetaImage (ITK, 3D Slicer and most challenge data sets): ``.mha`` (header and data in one
file) and ``.mhd`` with its ``.raw`` or ``.zraw`` data file, or a LIST of slice files.

The header is text, ``Key = Value`` lines ending with ``ElementDataFile``. Geometry is
ITK's, whose physical space is LPS like Volumina's: ``Offset`` (or Position, Origin) is the
centre of the first voxel, ``TransformMatrix`` (or Rotation, Orientation) holds the unit
vectors of the x, y and z axes one after the other (the columns of ITK's direction),
``ElementSpacing`` (or ElementSize) the voxel size in mm. Without a matrix the
``AnatomicalOrientation`` letters give the axes (each letter is the side an axis starts
from: RAI is the identity); without either, an axial stack is assumed and said.
Compressed data (``CompressedData = True``) is a zlib stream, inflated a chunk at a time
straight into the array.
"""
from __future__ import annotations

import os
import re
import zlib

import numpy as np

from ..channels import MAX_CHANNELS, RGB_NAMES, Channel, luma_of_channels
from ..errors import VolumeReadError, missing_file
from ..volume import Volume
from .header_values import number, numbers
from .limits import CHUNK_BYTES, check_declared, check_frame_count, read_into

HEADER_LIMIT = 1 << 16       # bytes of header text before ElementDataFile
ELEMENT_TYPES = {
    "MET_CHAR": "i1", "MET_UCHAR": "u1", "MET_SHORT": "i2", "MET_USHORT": "u2", "MET_INT": "i4",
    "MET_UINT": "u4", "MET_LONG": "i4", "MET_ULONG": "u4", "MET_LONG_LONG": "i8", "MET_ULONG_LONG": "u8",
    "MET_FLOAT": "f4", "MET_DOUBLE": "f8",
}
# The side each letter's axis starts from, and the LPS direction it runs in.
_FROM_SIDE = {"R": (1, 0, 0), "L": (-1, 0, 0), "A": (0, 1, 0), "P": (0, -1, 0), "I": (0, 0, 1), "S": (0, 0, -1)}


def read_header(path: str) -> tuple[dict, int]:
    """The header's {key: value text} (keys as written) and the byte offset where a LOCAL
    data block starts."""
    try:
        with open(path, "rb") as f:
            head = f.read(HEADER_LIMIT)
    except FileNotFoundError as err:
        raise missing_file(path) from err
    except OSError as err:
        raise VolumeReadError(f"cannot read '{path}': {err.strerror}") from err
    fields, pos = {}, 0
    while True:
        end = head.find(b"\n", pos)
        if end < 0 and len(head) < HEADER_LIMIT and head[pos:].strip().lower().startswith(b"elementdatafile"):
            end = len(head)                 # a last line without its newline (a .mhd: SimpleITK reads it)
        if end < 0:
            raise VolumeReadError(f"'{path}' is not a MetaImage header: no 'ElementDataFile = ...' line in its "
                                  f"first {HEADER_LIMIT // 1024} KiB")
        line = head[pos:end].decode("latin-1").strip()
        pos = end + 1
        if not line:
            continue
        key, eq, value = line.partition("=")
        if not eq:
            raise VolumeReadError(f"'{path}': header line '{line[:80]}' is not 'Key = Value'")
        fields[key.strip()] = value.strip()
        if key.strip().lower() == "elementdatafile":
            return fields, pos


def _get(fields: dict, *keys, default=None):
    lower = {k.lower(): v for k, v in fields.items()}
    for k in keys:
        if k.lower() in lower:
            return lower[k.lower()]
    return default


def _numbers(fields: dict, keys, n: int, path: str, default=None, whole: bool = False,
             positive: bool = False) -> np.ndarray | None:
    """The first ``n`` numbers of the first of ``keys`` the header has (``default`` when
    none), checked: finite, whole numbers or above 0 where asked; else one line naming the
    field and the file."""
    text = _get(fields, *keys)
    if text is None:
        return None if default is None else np.asarray(default, float)
    field = next(k for k in keys if _get(fields, k) is not None)
    what = "whole numbers above 0" if whole else "numbers above 0" if positive else "finite numbers"
    values = numbers(text.split(), field, path, None, whole=whole, positive=positive or whole,
                     fix=f"'{field} = {text[:60]}' must hold {n} {what}: correct the header")
    if values.size < n:
        raise VolumeReadError(f"'{path}': {field} = '{text[:60]}' is not {n} {what}; correct the header")
    return values[:n]


def _flag(fields: dict, *keys) -> bool:
    return str(_get(fields, *keys, default="False")).strip().lower() in ("true", "1", "yes")


def declared_shape(path: str) -> tuple:
    """(z, y, x) or (t, z, y, x) from the header alone."""
    fields, _ = read_header(path)
    dims = [int(d) for d in _numbers(fields, ("DimSize",), int(_ndims(fields, path)), path, whole=True)]
    shape = dims[::-1]
    return tuple(shape) if len(shape) != 2 else (1, *shape)


def _ndims(fields, path) -> int:
    text = _get(fields, "NDims")
    if text is None or not text.strip().isdigit() or not 2 <= int(text) <= 4:
        raise VolumeReadError(f"'{path}': NDims = {text!r}; Volumina reads 2D, 3D and 4D MetaImages")
    return int(text)


def read_metaimage(path: str, limit: int | None = None) -> Volume:
    """Read a .mha or .mhd study (its geometry in LPS, as ITK writes it)."""
    fields, local_offset = read_header(path)
    if str(_get(fields, "ObjectType", default="Image")).lower() != "image":
        raise VolumeReadError(f"'{path}' holds a MetaIO '{_get(fields, 'ObjectType')}', not an image")
    nd = _ndims(fields, path)
    dims = [int(d) for d in _numbers(fields, ("DimSize",), nd, path, whole=True)]
    if nd == 4:
        check_frame_count(path, dims[3], "DimSize (its fourth axis)")
    etype = str(_get(fields, "ElementType", default=""))
    if etype.upper() not in ELEMENT_TYPES:
        raise VolumeReadError(f"'{path}': ElementType '{etype}' is not one Volumina reads "
                              f"({', '.join(ELEMENT_TYPES)})")
    channels = int(number(_get(fields, "ElementNumberOfChannels", default="1"), "ElementNumberOfChannels", path,
                          whole=True, lo=1, hi=64, fix="give the number of values per voxel (1, 3 for RGB...)"))
    if channels not in (1, 3, 4):
        raise VolumeReadError(f"'{path}' holds {channels} values per voxel; Volumina reads one value per voxel "
                              "(or RGB, read as luma)")
    big = _flag(fields, "BinaryDataByteOrderMSB", "ElementByteOrderMSB")
    dtype = np.dtype(ELEMENT_TYPES[etype.upper()]).newbyteorder(">" if big else "<")
    check_declared(path, dims + ([channels] if channels > 1 else []), dtype.itemsize, limit)
    count = int(np.prod(dims, dtype=np.int64)) * channels
    flat = _read_data(path, fields, local_offset, dtype, count, nd)
    notes = []
    shape = dims[::-1] + ([channels] if channels > 1 else [])
    arr = flat.reshape(shape)
    planes = []
    if channels > 1:
        if channels > MAX_CHANNELS:
            raise VolumeReadError(f"'{path}' holds {channels} values per voxel; Volumina shows up to {MAX_CHANNELS} "
                                  "channels")
        planes = [np.ascontiguousarray(arr[..., k]).astype(dtype.newbyteorder("="), copy=False)
                  for k in range(channels)]
        if nd == 2:
            planes = [p[None] for p in planes]
        color = channels == 3 and dtype.kind == "u" and dtype.itemsize == 1    # (ITK's RGB pixels; 4 values
        #                                                                           are read as channels)
        chans = [Channel(RGB_NAMES[k] if color else f"channel {k + 1}", p) for k, p in enumerate(planes)]
        if color:
            chans = chans[:3]
            notes.append("a color image (RGB bytes): shown in its own colors")
            arr = luma_of_channels(chans)
        else:
            notes.append(f"{channels} channels per voxel, each in its own color")
            arr = chans[0].data
        planes = chans
    arr = arr.astype(dtype.newbyteorder("="), copy=False)
    if nd == 2 and arr.ndim == 2:
        arr = arr[None]
    spacing = _numbers(fields, ("ElementSpacing", "ElementSize"), nd, path, default=[1.0] * nd, positive=True)
    if _get(fields, "ElementSpacing", "ElementSize") is None:
        notes.append("the MetaImage gives no ElementSpacing: 1 mm voxels are assumed")
    origin = _numbers(fields, ("Offset", "Position", "Origin"), min(nd, 3), path, default=[0.0] * min(nd, 3))
    axes = _axes(fields, nd, path, notes)
    sp3 = list(spacing[:3]) + [1.0] * (3 - min(nd, 3))
    org3 = list(origin[:3]) + [0.0] * (3 - min(nd, 3))
    times = None
    if nd == 4:
        notes.append("the fourth axis is read as time, one frame per step")
        times = np.arange(dims[3]) * float(spacing[3])
    direction = np.column_stack([axes[2], axes[1], axes[0]])       # (z, y, x) columns
    name = os.path.splitext(os.path.basename(path))[0]
    return Volume(data=np.ascontiguousarray(arr), spacing=(sp3[2], sp3[1], sp3[0]), origin=np.array(org3),
                  direction=direction, times=times, name=name, modality=str(_get(fields, "Modality", default="")
                                                                               ).replace("MET_MOD_", ""),
                  meta={"source": "metaimage", "notes": notes}, channels=planes,
                  true_color=bool(planes) and planes[0].name == RGB_NAMES[0])


def _axes(fields, nd, path, notes) -> list[np.ndarray]:
    """Unit vectors (LPS) of the x, y and z axes."""
    n = min(nd, 3)
    matrix = _numbers(fields, ("TransformMatrix", "Rotation", "Orientation"), nd * nd, path)
    if matrix is not None:
        m = matrix.reshape(nd, nd)[:n, :n]              # row i: the direction of axis i
        if abs(np.linalg.det(m)) < 1e-6 or np.any(np.linalg.norm(m, axis=1) < 1e-9):
            field = next(k for k in ("TransformMatrix", "Rotation", "Orientation") if _get(fields, k) is not None)
            raise VolumeReadError(f"'{path}': {field} = '{_get(fields, field)[:60]}' is singular (two axes point the "
                                  "same way, or one has no length); correct the header")
        axes = [np.array(list(m[i]) + [0.0] * (3 - n)) for i in range(n)]
    else:
        letters = str(_get(fields, "AnatomicalOrientation", default="")).strip().upper()
        if len(letters) >= n and all(c in _FROM_SIDE for c in letters[:n]):
            axes = [np.array(_FROM_SIDE[c], float) for c in letters[:n]]
        else:
            notes.append("the MetaImage stores no orientation: the identity (an axial stack) is assumed")
            axes = [np.eye(3)[i] for i in range(n)]
    if len(axes) == 2:                  # a 2D image: its slice normal, however its plane is turned
        normal = np.cross(axes[0], axes[1])
        if not np.linalg.norm(normal) > 1e-9:
            raise VolumeReadError(f"'{path}': its TransformMatrix gives two parallel axes; correct the header")
        axes.append(normal / np.linalg.norm(normal))
    return axes


class _Inflating:
    """A zlib (or gzip) stream in a file, read as its inflated bytes, a chunk at a time."""

    def __init__(self, f):
        self.f, self.z, self.out = f, zlib.decompressobj(47), memoryview(b"")

    def readinto(self, view) -> int:
        while not len(self.out):
            if self.z.eof:
                return 0
            data = self.z.unconsumed_tail or self.f.read(CHUNK_BYTES >> 2)
            self.out = memoryview(self.z.decompress(data, CHUNK_BYTES) if data else self.z.flush())
            if not data and not len(self.out):
                return 0                         # the stream ends early: read_into says truncated
        n = min(len(view), len(self.out))
        view[:n] = self.out[:n]
        self.out = self.out[n:]
        return n


def _data_files(path: str, fields: dict, nd: int) -> tuple[list[str], bool]:
    """The data files (absolute paths) and whether the data is LOCAL (in the header file)."""
    spec = str(_get(fields, "ElementDataFile"))
    folder = os.path.dirname(os.path.abspath(path))
    if spec.upper() == "LOCAL":
        return [path], True
    if spec.upper().startswith("LIST"):
        raise _ListFiles()
    m = re.fullmatch(r"(\S*%\d*d\S*)\s+(-?\d+)\s+(-?\d+)(?:\s+(-?\d+))?", spec)
    if m:
        start, stop, step = int(m.group(2)), int(m.group(3)), int(m.group(4) or 1)
        if step == 0 or abs(stop - start) // abs(step) > 100_000:
            raise VolumeReadError(f"'{path}': ElementDataFile '{spec}' is not a usable file pattern")
        return [os.path.join(folder, m.group(1) % i) for i in range(start, stop + (1 if step > 0 else -1), step)], \
            False
    return [os.path.join(folder, spec)], False


class _ListFiles(Exception):
    pass


def _read_data(path, fields, local_offset, dtype, count, nd) -> np.ndarray:
    compressed = _flag(fields, "CompressedData")
    try:
        files, local = _data_files(path, fields, nd)
    except _ListFiles:
        files, local = _listed_files(path, local_offset), False
    header_size = int(float(_get(fields, "HeaderSize", default="0")))
    out = np.empty(count, dtype)
    per = count // len(files)
    if per * len(files) != count:
        raise VolumeReadError(f"'{path}' lists {len(files)} data files for {count} values; they do not divide "
                              "evenly")
    view = out
    for k, f in enumerate(files):
        if not os.path.isfile(f):
            raise missing_file(f, "the MetaImage's data file ")
        start = local_offset if local else 0
        size = os.path.getsize(f)
        if header_size == -1 and not compressed:
            start = size - per * dtype.itemsize
        elif header_size > 0 and not local:
            start = header_size
        if not compressed and size - start < per * dtype.itemsize:
            raise VolumeReadError(f"'{f}' is truncated: the MetaImage header declares {per * dtype.itemsize} bytes "
                                  f"of data but the file holds {max(size - start, 0)}")
        try:
            with open(f, "rb") as stream:
                stream.seek(max(start, 0))
                src = _Inflating(stream) if compressed else stream
                view[k * per:(k + 1) * per] = read_into(src, dtype, per, f)
        except zlib.error as err:
            raise VolumeReadError(f"'{f}': its compressed data is damaged ({err})") from err
    return out


def _listed_files(path: str, local_offset: int) -> list[str]:
    """The file names after 'ElementDataFile = LIST', one per line."""
    folder = os.path.dirname(os.path.abspath(path))
    with open(path, "rb") as f:
        f.seek(local_offset)
        text = f.read(HEADER_LIMIT * 16).decode("latin-1")
    names = [line.strip() for line in text.splitlines() if line.strip()]
    if not names:
        raise VolumeReadError(f"'{path}': ElementDataFile = LIST names no files")
    return [os.path.join(folder, n) for n in names]
