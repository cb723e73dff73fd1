"""DICOM series reader (pydicom).

Geometry comes from ImagePositionPatient and ImageOrientationPatient only: slices are ordered
by their position projected on the slice normal, and the slice step is the mean vector between
consecutive positions (so a gantry tilt becomes a sheared slice axis instead of a distortion).
SliceThickness and SliceLocation are ignored: they are often wrong or missing. Several
images at one position make a cine series, ordered into phases by TriggerTime.

Compressed pixel data (JPEG baseline, extended, lossless; JPEG-LS; JPEG 2000; HTJ2K; RLE) is
decoded by pydicom's pixel-data plugins: pylibjpeg with its libjpeg and openjpeg decoders,
shipped in each platform's extension zip. Color images (RGB, YBR) become one value per
pixel (units.luma), said in a note.
"""
from __future__ import annotations

import os
import stat
from collections import defaultdict

import numpy as np

from ..errors import VolumeReadError
from ..lazy import lazy_module
from ..volume import Volume
from .header_values import FLOAT32_SAFE, number, numbers
from .limits import check_declared
from .slice_stream import SliceStream
from .units import luma

pydicom = lazy_module("pydicom")

_POSITION_TOL_MM = 1e-3
_SPACING_REL_TOL = 0.05


MAX_FILES = 100_000       # files below a DICOM folder, as for image stacks (core/io/stacks.py MAX_SLICES)


def list_series(folder: str) -> dict[str, list[pydicom.Dataset]]:
    """Headers of every DICOM image below ``folder``, grouped by SeriesInstanceUID."""
    if not os.path.isdir(folder):
        raise VolumeReadError(f"'{folder}' is not a folder; give the folder holding the DICOM series")
    series: dict[str, list] = defaultdict(list)
    seen = 0
    for dirpath, _, names in os.walk(folder):
        seen += len(names)
        if seen > MAX_FILES:             # bounded before the headers are read (each read takes a while)
            raise VolumeReadError(f"'{folder}' holds more than {MAX_FILES} files; Volumina reads one series "
                                  "folder at a time: give the folder of the series you want")
        for name in sorted(names):
            path = os.path.join(dirpath, name)
            if not _regular_file(path):
                continue  # a FIFO, socket or device would block or never end
            try:
                ds = pydicom.dcmread(path, stop_before_pixels=True)
            except (pydicom.errors.InvalidDicomError, OSError, EOFError, ValueError, TypeError):
                continue  # not a DICOM file (README, thumbnails, DICOMDIR-less junk)
            if "PixelData" not in ds and "Rows" not in ds:
                continue
            ds.filename = path
            series[str(ds.get("SeriesInstanceUID", "unknown"))].append(ds)
    return dict(series)


def read_dicom(path: str, series_uid: str | None = None, progress=None, limit: int | None = None) -> Volume:
    """Read a DICOM series from a folder (or one multi-frame file) into a Volume.

    ``series_uid`` chooses one series when the folder holds several; ``limit`` caps the
    voxels read (core/io/limits.py)."""
    if os.path.isfile(path):
        ds = _read_full(path)
        if int(ds.get("NumberOfFrames", 1) or 1) > 1:
            return _read_multiframe(ds, limit)
        # One image of a series was chosen: read its whole series from its folder.
        series_uid = series_uid or str(ds.get("SeriesInstanceUID", "")) or None
        path = os.path.dirname(path) or "."
    series = list_series(path)
    if not series:
        raise VolumeReadError(f"no DICOM images found in '{path}'")
    if series_uid is None:
        if len(series) > 1:
            listing = "; ".join(
                f"{uid} ({len(items)} images, '{items[0].get('SeriesDescription', '')}')"
                for uid, items in series.items())
            raise VolumeReadError(
                f"'{path}' holds {len(series)} DICOM series; choose one by its "
                f"SeriesInstanceUID: {listing}")
        series_uid = next(iter(series))
    if series_uid not in series:
        raise VolumeReadError(
            f"series {series_uid} is not in '{path}'; it holds: {', '.join(series)}")
    headers = series[series_uid]
    if len(headers) == 1 and int(headers[0].get("NumberOfFrames", 1) or 1) > 1:
        return _read_multiframe(_read_full(headers[0].filename), limit)
    return _read_single_frame_series(headers, progress, limit)


def _read_full(path: str) -> pydicom.Dataset:
    try:
        return pydicom.dcmread(path)
    except (pydicom.errors.InvalidDicomError, OSError, EOFError, ValueError) as err:
        raise VolumeReadError(f"'{path}' is not a readable DICOM file: {err}") from err


def has_dicom_preamble(path: str) -> bool:
    """Whether ``path`` is a DICOM Part 10 file by its signature ('DICM' after the 128-byte
    preamble), whatever its name."""
    try:
        with open(path, "rb") as f:
            f.seek(128)
            return f.read(4) == b"DICM"
    except OSError:
        return False


def _regular_file(path: str) -> bool:
    try:
        return stat.S_ISREG(os.stat(path).st_mode)
    except OSError:
        return False


def field_of(ds, keyword: str, default=None):
    """A header field's value, its raw text when pydicom cannot convert it (header_values
    then says what is wrong with it), ``default`` when the field is missing or empty."""
    try:
        value = ds.get(keyword, default)
    except Exception:            # pydicom converts on access and raises many types for bad text
        raw = ds.get_item(keyword)
        value = getattr(raw, "value", default)
        value = value.decode("latin-1", "replace").strip("\0 ") if isinstance(value, bytes) else value
    if value is None or (isinstance(value, str) and not value.strip()):
        return default
    return value


def rescale_of(ds, where: str | None = None) -> tuple[float, float]:
    """(RescaleSlope, RescaleIntercept), checked finite (a slope of 0 would erase the image)."""
    where = where or getattr(ds, "filename", "?")
    return (number(field_of(ds, "RescaleSlope", 1), "RescaleSlope", where, nonzero=True, lo=-FLOAT32_SAFE,
                   hi=FLOAT32_SAFE),
            number(field_of(ds, "RescaleIntercept", 0), "RescaleIntercept", where, lo=-FLOAT32_SAFE, hi=FLOAT32_SAFE))


def position_of(ds, where: str | None = None) -> np.ndarray:
    """ImagePositionPatient as three finite millimetre values."""
    return numbers(field_of(ds, "ImagePositionPatient"), "ImagePositionPatient",
                   where or getattr(ds, "filename", "?"), 3)


def unit_axes(iop, where: str) -> tuple[np.ndarray, np.ndarray]:
    """The row and column directions of an ImageOrientationPatient, checked: six finite
    numbers, two non-zero, non-parallel vectors."""
    iop = numbers(iop, "ImageOrientationPatient", where, 6)
    row, col = iop[:3], iop[3:]  # row: direction of increasing column (x); col: of rows (y)
    nr, nc = np.linalg.norm(row), np.linalg.norm(col)
    if nr < 1e-6 or nc < 1e-6 or np.linalg.norm(np.cross(row / nr, col / nc)) < 1e-3:
        raise VolumeReadError(f"'{where}': ImageOrientationPatient {iop.tolist()} does not give two independent "
                              "directions (zero or parallel vectors); the file's geometry is damaged")
    return row / nr, col / nc


def _orientation(ds) -> tuple[np.ndarray, np.ndarray]:
    if "ImageOrientationPatient" not in ds or "ImagePositionPatient" not in ds:
        raise VolumeReadError(
            f"'{getattr(ds, 'filename', '?')}' has no ImagePositionPatient/"
            "ImageOrientationPatient, so its place in the body is unknown")
    return unit_axes(field_of(ds, "ImageOrientationPatient"), getattr(ds, "filename", "?"))


def decoded_pixels(ds, notes: list) -> np.ndarray:
    """The pixels of ``ds`` (frames first when several), decoded whatever their transfer
    syntax; color samples reduced to one value (a note says so). A compressed file without
    a decoder here, or one whose decoding fails, is one line naming its transfer syntax."""
    try:
        pix = ds.pixel_array
    except Exception as err:  # pydicom raises many types for bad or undecodable pixel data
        raise VolumeReadError(decode_failure(ds, err)) from err
    if int(ds.get("SamplesPerPixel", 1) or 1) > 1 and pix.shape[-1] in (3, 4):
        note = (f"the images are color ({ds.get('PhotometricInterpretation', 'RGB')}); each pixel is read as "
                "its luma (0.2126 R + 0.7152 G + 0.0722 B)")
        if note not in notes:
            notes.append(note)
        pix = luma(pix)
    return pix


def decode_failure(ds, err: BaseException) -> str:
    """One line for pixels that cannot be decoded: the transfer syntax, and whether a decoder
    is missing (what to install) or the data is damaged."""
    where = getattr(ds, "filename", None) or "the DICOM file"
    ts = getattr(getattr(ds, "file_meta", None), "TransferSyntaxUID", None)
    name = f"{ts.name} ({ts})" if ts is not None and ts.name != str(ts) else f"transfer syntax {ts or 'unknown'}"
    try:
        available = ts is not None and pydicom.pixels.get_decoder(ts).is_available
    except (NotImplementedError, ValueError):          # a transfer syntax pydicom has no decoder for at all
        available = False
    if ts is not None and ts.is_compressed and not available:
        return (f"'{where}' is compressed as {name} and no decoder for it is installed here; install the Volumina "
                "zip built for your platform (it carries the pylibjpeg decoders), or convert the series to "
                "uncompressed DICOM first (e.g. gdcmconv --raw or dcmdjpeg)")
    first = " ".join(str(err).split())[:240]
    return f"cannot decode the pixels of '{where}' ({name}): {first}; the file may be damaged"


def _pixel_spacing(ds, notes: list | None = None) -> tuple[float, float]:
    keyword = "PixelSpacing" if field_of(ds, "PixelSpacing") is not None else "ImagerPixelSpacing"
    ps = field_of(ds, keyword)
    if ps is None:
        note = "the DICOM images give no PixelSpacing: 1 mm pixels are assumed (give --spacing to set it)"
        if notes is not None and note not in notes:
            notes.append(note)
        return 1.0, 1.0
    dy, dx = numbers(ps, keyword, getattr(ds, "filename", "?"), 2, positive=True)
    return float(dy), float(dx)        # (between rows = y, between columns = x)


def trigger_time(ds) -> float:
    """TriggerTime (ms) of a cine image, checked finite."""
    return number(field_of(ds, "TriggerTime"), "TriggerTime", getattr(ds, "filename", "?"))


def _series_plan(headers):
    """The layout of a single-frame series from its headers alone: (slice groups of header
    indices, each ordered by TriggerTime, slice positions, slice step, its direction, row
    and column directions, phases)."""
    first = headers[0]
    row, col = _orientation(first)
    normal = np.cross(row, col)
    for h in headers:
        r, c = _orientation(h)
        if abs(np.dot(r, row)) < 0.999 or abs(np.dot(c, col)) < 0.999:
            raise VolumeReadError(
                f"image '{h.filename}' is oriented differently from the rest of the series; "
                "a volume needs parallel slices (choose another series)")
    positions = np.array([position_of(h) for h in headers])
    dist = positions @ normal
    order = np.argsort(dist, kind="stable")
    # Group images that share a position (cine phases).
    groups: list[list[int]] = []
    for i in order:
        if groups and abs(dist[i] - dist[groups[-1][0]]) < _POSITION_TOL_MM:
            groups[-1].append(i)
        else:
            groups.append([i])
    counts = {len(g) for g in groups}
    if len(counts) != 1:
        raise VolumeReadError(
            f"slice positions hold different numbers of images ({sorted(counts)}); "
            "the series is incomplete (a missing image?)")
    n_phases = counts.pop()
    if n_phases > 1:
        for g in groups:
            if any("TriggerTime" not in headers[i] for i in g):
                raise VolumeReadError(
                    "several images share a slice position but have no TriggerTime, so they "
                    "cannot be ordered into phases; choose one series of unique positions")
            g.sort(key=lambda i: trigger_time(headers[i]))
    slice_pos = np.array([positions[g[0]] for g in groups])
    nz = len(groups)
    if nz > 1:
        steps = np.diff(slice_pos, axis=0)
        step_len = np.linalg.norm(steps, axis=1)
        mean_len = float(np.median(step_len))
        bad = np.flatnonzero(np.abs(step_len - mean_len) > _SPACING_REL_TOL * mean_len)
        if bad.size:
            k = int(bad[0])
            gap = step_len[k]
            what = (f"a missing slice between positions {dist[groups[k][0]]:.2f} and "
                    f"{dist[groups[k + 1][0]]:.2f} mm (gap {gap:.2f} mm, usual step "
                    f"{mean_len:.2f} mm)") if gap > 1.5 * mean_len else (
                    f"uneven slice spacing ({step_len.min():.3f} to {step_len.max():.3f} mm)")
            raise VolumeReadError(
                f"the series has {what}; a volume needs evenly spaced slices: complete the "
                "series or choose another one")
        step = (slice_pos[-1] - slice_pos[0]) / (nz - 1)
        dz = float(np.linalg.norm(step))
        zdir = step / dz
    else:
        dz, zdir = 1.0, normal
    return groups, slice_pos, dz, zdir, row, col, n_phases


def _read_single_frame_series(headers, progress, limit=None) -> Volume:
    first = headers[0]
    groups, slice_pos, dz, zdir, row, col, n_phases = _series_plan(headers)
    nz = len(groups)
    rows, cols = int(first.Rows), int(first.Columns)
    check_declared(first.filename, (n_phases, len(groups), rows, cols), 4, limit, what="voxels (phases x slices x "
                   "rows x columns)")
    data = None
    notes: list = []
    total = nz * n_phases
    float_needed = False
    done = 0
    for z, g in enumerate(groups):
        for t, i in enumerate(g):
            ds = _read_full(headers[i].filename)
            if int(ds.Rows) != rows or int(ds.Columns) != cols:
                raise VolumeReadError(
                    f"'{ds.filename}' is {ds.Rows}x{ds.Columns}, the series {rows}x{cols}")
            pix = decoded_pixels(ds, notes)
            slope, inter = rescale_of(ds)
            if data is None:
                data = np.empty((n_phases, nz, rows, cols), dtype=np.float32)
            data[t, z] = pix * np.float32(slope) + np.float32(inter)
            float_needed |= (slope != int(slope)) or (inter != int(inter))
            done += 1
            if progress and done % 8 == 0:
                progress(done / total, "reading DICOM")
    data = _narrow(data, float_needed)
    dy, dx = _pixel_spacing(first, notes)
    direction = np.column_stack([zdir, col, row])
    modality = str(first.get("Modality", ""))
    times = None
    if n_phases > 1:
        times = np.array([np.mean([trigger_time(headers[g[t]]) for g in groups])
                          for t in range(n_phases)])
    else:
        data = data[0]
    return Volume(data=data, spacing=(dz, dy, dx), origin=slice_pos[0], direction=direction,
                  modality=modality, unit=_unit(first), times=times,
                  name=str(first.get("SeriesDescription", "") or modality or "DICOM"),
                  meta={"series_uid": str(first.get("SeriesInstanceUID", "")),
                        "source": "dicom", "notes": notes})


def dicom_stream(path: str, series_uid: str | None = None):
    """The slices of a single-phase DICOM series (a folder, or one file of it) as a
    core/io/slice_stream.py SliceStream, each file decoded when its slice is asked for (a
    study larger than its budget is downsampled as it is read); None for a cine series or
    a multi-frame file: they are read whole."""
    if os.path.isfile(path):
        head = pydicom.dcmread(path, stop_before_pixels=True, force=True)
        if int(head.get("NumberOfFrames", 1) or 1) > 1:
            return None
        series_uid = series_uid or str(head.get("SeriesInstanceUID", "")) or None
        path = os.path.dirname(path) or "."
    series = list_series(path)
    if not series or (series_uid is None and len(series) > 1) or (series_uid and series_uid not in series):
        return None                     # (read_dicom says which series there are)
    headers = series[series_uid or next(iter(series))]
    if len(headers) < 2 or any(int(h.get("NumberOfFrames", 1) or 1) > 1 for h in headers):
        return None
    groups, slice_pos, dz, zdir, row, col, n_phases = _series_plan(headers)
    if n_phases > 1:
        return None
    first = headers[0]
    rows, cols = int(first.Rows), int(first.Columns)
    notes: list = []

    def read(z: int) -> np.ndarray:
        ds = _read_full(headers[groups[z][0]].filename)
        if int(ds.Rows) != rows or int(ds.Columns) != cols:
            raise VolumeReadError(f"'{ds.filename}' is {ds.Rows}x{ds.Columns}, the series {rows}x{cols}")
        slope, inter = rescale_of(ds)
        return decoded_pixels(ds, notes) * np.float32(slope) + np.float32(inter)
    dy, dx = _pixel_spacing(first, notes)
    modality = str(first.get("Modality", ""))
    return SliceStream((len(groups), rows, cols), np.dtype(np.float32), (dz, dy, dx), slice_pos[0],
                       np.column_stack([zdir, col, row]), read, name=str(first.get("SeriesDescription", "")
                                                                         or modality or "DICOM"),
                       modality=modality, unit=_unit(first),
                       meta={"series_uid": str(first.get("SeriesInstanceUID", "")), "source": "dicom", "notes": notes},
                       path=path)


def _read_multiframe(ds, limit=None) -> Volume:
    """Enhanced (multi-frame) image: per-frame positions from the functional groups."""
    n = int(ds.NumberOfFrames)
    check_declared(ds.filename, (n, int(ds.Rows), int(ds.Columns)), 4, limit, what="voxels (frames x rows x "
                   "columns)")
    shared = ds.get("SharedFunctionalGroupsSequence", [None])[0]
    per_frame = ds.get("PerFrameFunctionalGroupsSequence")
    if per_frame is None or len(per_frame) != n:
        raise VolumeReadError(
            f"'{ds.filename}' is a multi-frame file without per-frame positions "
            "(PerFrameFunctionalGroupsSequence), so its frames cannot be placed as a volume; export the series "
            "as single-frame images, each with its ImagePositionPatient")

    def item(frame, seq):
        for group in (frame, shared):
            if group is not None and seq in group:
                return group[seq][0]
        return None

    positions, row, col = [], None, None
    slopes, inters = [], []
    spacing = (1.0, 1.0)
    for f in per_frame:
        pos = item(f, "PlanePositionSequence")
        ori = item(f, "PlaneOrientationSequence")
        meas = item(f, "PixelMeasuresSequence")
        if pos is None or ori is None:
            raise VolumeReadError(f"'{ds.filename}': a frame has no plane position/orientation")
        positions.append(position_of(pos, ds.filename))
        row, col = unit_axes(field_of(ori, "ImageOrientationPatient"), ds.filename)
        if meas is not None and field_of(meas, "PixelSpacing") is not None:
            spacing = tuple(float(v) for v in numbers(field_of(meas, "PixelSpacing"), "PixelSpacing", ds.filename,
                                                      2, positive=True))
        slope, inter = rescale_of(item(f, "PixelValueTransformationSequence") or ds, ds.filename)
        slopes.append(slope)
        inters.append(inter)
    positions = np.array(positions)
    normal = np.cross(row, col)
    order = np.argsort(positions @ normal, kind="stable")
    notes: list = []
    pix = decoded_pixels(ds, notes).reshape(n, int(ds.Rows), int(ds.Columns))
    s = np.asarray(slopes, dtype=np.float32)[order, None, None]
    c = np.asarray(inters, dtype=np.float32)[order, None, None]
    data = pix[order] * s + c
    float_needed = bool(np.any(s != np.round(s)) or np.any(c != np.round(c)))
    p = positions[order]
    if n > 1:
        steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
        med = float(np.median(steps))
        if np.any(np.abs(steps - med) > _SPACING_REL_TOL * med):
            raise VolumeReadError(
                f"'{ds.filename}': frames are unevenly spaced ({steps.min():.3f} to "
                f"{steps.max():.3f} mm); a volume needs evenly spaced slices")
        step = (p[-1] - p[0]) / (n - 1)
        dz = float(np.linalg.norm(step))
        zdir = step / dz
    else:
        dz, zdir = 1.0, normal
    return Volume(data=_narrow(data, float_needed), spacing=(dz, spacing[0], spacing[1]),
                  origin=p[0], direction=np.column_stack([zdir, col, row]),
                  modality=str(ds.get("Modality", "")), unit=_unit(ds),
                  name=str(ds.get("SeriesDescription", "") or "DICOM"),
                  meta={"series_uid": str(ds.get("SeriesInstanceUID", "")), "source": "dicom", "notes": notes})


def _narrow(data: np.ndarray, float_needed: bool) -> np.ndarray:
    """Keep integer-valued data compact (int16 when it fits) instead of float32."""
    if float_needed:
        return data.astype(np.float32, copy=False)
    lo, hi = float(data.min()), float(data.max())
    if -32768 <= lo and hi <= 32767:
        return data.astype(np.int16)
    return data.astype(np.float32, copy=False)


def _unit(ds) -> str:
    if str(ds.get("Modality", "")) == "CT":
        return "HU"
    return str(ds.get("RescaleType", "") or "")
