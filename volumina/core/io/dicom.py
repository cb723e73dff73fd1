"""DICOM series reader (pydicom).

Which images make the study: a folder's images grouped by SeriesInstanceUID (one chosen by
``series_uid`` when it holds several); a file given stands for its own series, which is the
images of its folder with its SeriesInstanceUID that are slices of the same stack (size,
modality, orientation and kind), so a shared or empty UID never pulls in other studies'
images; an image stored twice (one SOPInstanceUID at one place, in several encodings) is
read once (the file given, else the first by name), said in a note. Multi-frame objects
are read alone (core/io/dicom_frames.py).

Geometry comes from ImagePositionPatient and ImageOrientationPatient: slices are ordered by
their position projected on the slice normal, and the slice step is the mean vector between
consecutive positions (so a gantry tilt becomes a sheared slice axis instead of a
distortion). SliceThickness and SliceLocation are ignored where positions exist: they are
often wrong or missing. Several images at one position make a cine series, ordered into
phases by TriggerTime (without it, by InstanceNumber, said in a note). Images without a
place in the body (secondary capture, ultrasound, CR/DX) are a slice, or a stack in
InstanceNumber order, at an assumed place (dicom_frames.assumed_plane), said in a note.

Pixels, color, rescale and units: core/io/dicom_pixels.py.
"""
from __future__ import annotations

import os
import stat
from collections import defaultdict

import numpy as np

from ..channels import luma_of_channels
from ..errors import ParameterError, VolumeReadError
from ..lazy import lazy_module
from ..volume import Volume
from .dicom_frames import (
    assumed_plane,
    color_channels,
    even_step,
    has_place,
    pixel_spacing,
    position_of,
    read_multiframe,
    slice_distance,
    unit_axes,
)
from .dicom_pixels import (
    decoded_pixels,
    field_of,
    frame_count,
    holds_image,
    is_color,
    is_segmentation,
    kind_of,
    narrow,
    no_image,
    rescale_of,
    unit_of,
    where_of,
)
from .header_values import number
from .limits import check_declared, check_frame_count
from .slice_stream import SliceStream

pydicom = lazy_module("pydicom")

__all__ = ["field_of", "position_of", "unit_axes", "decoded_pixels", "read_dicom", "list_series", "dicom_stream",
           "has_dicom_preamble", "trigger_time"]

_POSITION_TOL_MM = 1e-3
MAX_FILES = 100_000       # files below a DICOM folder, as for image stacks (core/io/stacks.py MAX_SLICES)
LISTED = 6                # series named in a "choose one" line, at most
_DICOM_NAMES = (".dcm", ".ima", ".dicom")


def read_header(path: str, strict: bool = True):
    """A file's header (no pixels), or None when it is no DICOM file. Files without the
    128-byte preamble (old writers) are read too when their name says DICOM or has no
    extension, or when ``strict`` is False (a file given by name)."""
    try:
        return pydicom.dcmread(path, stop_before_pixels=True)
    except pydicom.errors.InvalidDicomError:
        name = os.path.basename(path).lower()
        if strict and not (name.endswith(_DICOM_NAMES) or "." not in name):
            return None
    except (OSError, EOFError, ValueError, TypeError, AttributeError, KeyError, IndexError):
        return None
    try:
        ds = pydicom.dcmread(path, stop_before_pixels=True, force=True)
    except Exception:         # pydicom's forced parse of a foreign file fails in many ways
        return None
    if not strict:
        return ds if len(ds) else None
    return ds if ("Rows" in ds or "SOPClassUID" in ds or "Modality" in ds) else None


def list_series(folder: str, skipped: dict | None = None) -> dict[str, list]:
    """Headers of every DICOM image below ``folder``, grouped by SeriesInstanceUID;
    ``skipped`` counts the DICOM objects that are no study image, by kind ('RT Plan',
    'Segmentation')."""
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
            ds = read_header(path)
            if ds is None:
                continue  # not a DICOM file (README, thumbnails, DICOMDIR-less junk)
            ds.filename = path
            if not holds_image(ds) or is_segmentation(ds):
                if skipped is not None and name.upper() != "DICOMDIR":
                    skipped[kind_of(ds)] = skipped.get(kind_of(ds), 0) + 1
                continue
            series[str(ds.get("SeriesInstanceUID", "") or "")].append(ds)
    return dict(series)


def read_dicom(path: str, series_uid: str | None = None, progress=None, limit: int | None = None,
               spacing=None) -> Volume:
    """Read a DICOM series from a folder, or the series of one file (a multi-frame file
    alone), into a Volume. ``series_uid`` chooses one series of a folder; ``limit`` caps
    the voxels read (core/io/limits.py); ``spacing`` (z, y, x mm) is for images that give no
    geometry of their own (refused for the others)."""
    headers, notes = series_headers(path, series_uid)
    if len(headers) == 1 and frame_count(headers[0]) > 1:
        vol = read_multiframe(_read_full(headers[0].filename), limit, spacing)
        vol.meta["notes"] = notes + vol.meta["notes"]
        return vol
    return _read_single_frame_series(headers, progress, limit, spacing, notes)


def series_headers(path: str, series_uid: str | None = None) -> tuple[list, list]:
    """(the headers of the images that make the study at ``path``, notes on what was left
    out): see the module docstring for which images those are."""
    if os.path.isfile(path):
        given = read_header(path, strict=False)
        if given is None:
            raise VolumeReadError(f"'{path}' is not a readable DICOM file (no DICOM header); give a DICOM image "
                                  "or the folder of its series")
        given.filename = path
        _check_image(given)
        if series_uid and str(given.get("SeriesInstanceUID", "")) != series_uid:
            raise ParameterError(f"'{path}' belongs to series {given.get('SeriesInstanceUID', '(none)')}, not "
                                 f"{series_uid}; give that series' folder, or leave the series out")
        if frame_count(given) > 1 or not str(given.get("SeriesInstanceUID", "")).strip():
            return [given], []
        folder = os.path.dirname(os.path.abspath(path))
        mates = [h for h in list_series(folder).get(str(given.SeriesInstanceUID), [])
                 if not os.path.samefile(h.filename, path)]
        if not has_place(given):          # nothing says which images are its stack: the file alone
            same = sum(_stack_key(h) == _stack_key(given) and _identity(h) != _identity(given) for h in mates)
            return [given], [f"{same} other image(s) of its series lie in its folder without positions either; "
                             "give the folder to stack them in InstanceNumber order"] if same else []
        return _stack_of(given, mates)
    skipped: dict = {}
    series = list_series(path, skipped)
    if not series:
        held = f" (it holds {', '.join(f'{n} {k}' for k, n in skipped.items())})" if skipped else ""
        raise VolumeReadError(f"no DICOM images found in '{path}'{held}; give the folder of an image series")
    if series_uid is None:
        if len(series) > 1:
            raise VolumeReadError(_choose_line(path, series))
        series_uid = next(iter(series))
    if series_uid not in series:
        shown = ", ".join(list(series)[:LISTED]) + (f" and {len(series) - LISTED} more" if len(series) > LISTED
                                                    else "")
        raise VolumeReadError(f"series {series_uid} is not in '{path}'; it holds: {shown}")
    headers = series[series_uid]
    placed = [h for h in headers if has_place(h)] or headers
    first = max(placed, key=lambda h: sum(_stack_key(h) == _stack_key(o) for o in headers))
    if _stack_key(first)[-1]:             # multi-frame files are read one at a time
        others = [h for h in headers if h is not first]
        return [first], [f"the series holds {len(others) + 1} multi-frame files; '{os.path.basename(first.filename)}' "
                         "is read (give another of its files to read that one)"] if others else []
    return _stack_of(first, [h for h in headers if h is not first])


def _choose_line(path: str, series: dict) -> str:
    def one(uid, items):
        desc = str(items[0].get("SeriesDescription", "") or items[0].get("Modality", "") or "")
        return f"{uid or '(no UID)'} ({len(items)} image{'s' if len(items) > 1 else ''}{', ' + desc if desc else ''})"
    listed = "; ".join(one(uid, items) for uid, items in list(series.items())[:LISTED])
    more = f"; and {len(series) - LISTED} more" if len(series) > LISTED else ""
    return (f"'{path}' holds {len(series)} DICOM series; choose one by its SeriesInstanceUID (--series), or give "
            f"one of its files: {listed}{more}")


def _check_image(ds) -> None:
    """A file given as a study must hold an image (not a plan or report), and not be a
    segmentation (those are given with --labels)."""
    if is_segmentation(ds):
        raise VolumeReadError(f"'{where_of(ds)}' is a {kind_of(ds)}: a segmentation, not a study; give it with "
                              "--labels (the import dialog's Segmentation) beside the study it was made on")
    if not holds_image(ds):
        raise VolumeReadError(no_image(ds))


def _stack_key(ds) -> tuple:
    """What images of one stack share: size, samples, modality, kind, whether they are
    placed, and their orientation (rounded)."""
    iop = ()
    if has_place(ds):             # (a damaged orientation is one line naming its file, here)
        row, col = unit_axes(field_of(ds, "ImageOrientationPatient"), where_of(ds))
        iop = tuple(np.round(np.concatenate([row, col]), 2))
    try:
        multi = frame_count(ds) > 1
    except VolumeReadError:
        multi = True                    # (read alone, where its NumberOfFrames is named)
    return (str(ds.get("Rows", "")), str(ds.get("Columns", "")), str(ds.get("SamplesPerPixel", 1)),
            str(ds.get("Modality", "")), has_place(ds), iop, multi)


def _stack_of(first, others) -> tuple[list, list]:
    """``first`` and the ``others`` that are slices of its stack, each image once; notes
    naming what was left out."""
    notes: list = []
    key = _stack_key(first)
    mates = [h for h in others if _stack_key(h) == key]
    foreign = [h for h in others if _stack_key(h) != key]
    if foreign:
        notes.append(f"{len(foreign)} other image(s) with this SeriesInstanceUID are of another size, modality, "
                     f"orientation or kind (e.g. '{os.path.basename(foreign[0].filename)}'): left out")
    kept, copies = [first], defaultdict(list)
    seen = {_identity(first): first}
    for h in sorted(mates, key=lambda h: h.filename):
        ident = _identity(h)
        if ident is not None and ident in seen:
            copies[seen[ident].filename].append(os.path.basename(h.filename))
            continue
        seen[ident] = h
        kept.append(h)
    for keeper, names in copies.items():
        shown = ", ".join(f"'{n}'" for n in names[:4]) + (f" and {len(names) - 4} more" if len(names) > 4 else "")
        notes.append(f"the image '{os.path.basename(keeper)}' is stored {len(names) + 1} times in its series "
                     f"(also {shown}: the same SOPInstanceUID at the same place); read once")
    return kept, notes


def _identity(ds):
    """What makes two files the same image: its SOPInstanceUID and place; without a UID, its
    position, InstanceNumber and TriggerTime."""
    pos = tuple(np.round(np.asarray(field_of(ds, "ImagePositionPatient", ()), float), 3)) \
        if _finite_position(ds) else None
    uid = str(ds.get("SOPInstanceUID", "") or "")
    if uid:
        return ("uid", uid, pos)
    number_ = field_of(ds, "InstanceNumber")
    return None if number_ is None or pos is None else ("place", pos, str(number_), str(field_of(ds, "TriggerTime")))


def _finite_position(ds) -> bool:
    try:
        position_of(ds)
        return True
    except VolumeReadError:
        return False


def _read_full(path: str):
    try:
        try:
            return pydicom.dcmread(path)
        except pydicom.errors.InvalidDicomError:
            return pydicom.dcmread(path, force=True)
    except Exception as err:   # pydicom raises many types for damaged files
        raise VolumeReadError(f"'{path}' is not a readable DICOM file: {' '.join(str(err).split())[:200]}") from err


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


def trigger_time(ds) -> float:
    """TriggerTime (ms) of a cine image, checked finite."""
    return number(field_of(ds, "TriggerTime"), "TriggerTime", where_of(ds))


def _instance(ds) -> float:
    value = field_of(ds, "InstanceNumber")
    return number(value, "InstanceNumber", where_of(ds)) if value is not None else 0.0


def _unplaced_plan(headers, notes, spacing):
    """The layout of images without positions: one slice, or a stack in InstanceNumber
    order (file names break ties), at the assumed place."""
    order = sorted(range(len(headers)), key=lambda i: (_instance(headers[i]), headers[i].filename))
    origin, row, col = assumed_plane(headers[0], notes)
    normal = np.cross(row, col)
    dz = slice_distance(headers[0], notes, spacing) if len(headers) > 1 else 1.0
    if len(headers) > 1:
        notes.append(f"its {len(headers)} images are stacked in InstanceNumber order")
    slice_pos = origin[None, :] + np.arange(len(headers))[:, None] * dz * normal[None, :]
    return [[i] for i in order], slice_pos, dz, normal, row, col, 1


def _series_plan(headers, notes=None):
    """The layout of a single-frame series from its headers alone: (slice groups of header
    indices, each ordered by TriggerTime, slice positions, slice step, its direction, row
    and column directions, phases)."""
    notes = [] if notes is None else notes
    first = headers[0]
    row, col = unit_axes(field_of(first, "ImageOrientationPatient"), where_of(first))
    normal = np.cross(row, col)
    for h in headers:
        r, c = unit_axes(field_of(h, "ImageOrientationPatient"), where_of(h))
        if abs(np.dot(r, row)) < 0.999 or abs(np.dot(c, col)) < 0.999:
            raise VolumeReadError(
                f"image '{h.filename}' is oriented differently from the rest of the series; "
                "a volume needs parallel slices (choose another series)")
    positions = np.array([position_of(h) for h in headers])
    dist = positions @ normal
    order = np.argsort(dist, kind="stable")
    groups: list[list[int]] = []          # images that share a position: cine phases
    for i in order:
        if groups and abs(dist[i] - dist[groups[-1][0]]) < _POSITION_TOL_MM:
            groups[-1].append(i)
        else:
            groups.append([i])
    counts = {len(g) for g in groups}
    if len(counts) != 1:
        small = min(groups, key=len)
        raise VolumeReadError(
            f"slice positions hold different numbers of images ({sorted(counts)}; e.g. "
            f"'{os.path.basename(headers[small[0]].filename)}' at {dist[small[0]]:.2f} mm has "
            f"{len(small)}); the series is incomplete (a missing image?)")
    n_phases = counts.pop()
    if n_phases > 1:
        check_frame_count(where_of(first), n_phases, "the series (images at one position)")
        timed = all("TriggerTime" in headers[i] for g in groups for i in g)
        for g in groups:
            g.sort(key=(lambda i: trigger_time(headers[i])) if timed else
                   (lambda i: (_instance(headers[i]), headers[i].filename)))
        if not timed:
            notes.append(f"{n_phases} images at each slice position and no TriggerTime: read as {n_phases} frames "
                         "in InstanceNumber order (echoes, repetitions or directions)")
    slice_pos = np.array([positions[g[0]] for g in groups])
    nz = len(groups)
    if nz > 1:
        steps = np.diff(slice_pos, axis=0)
        step_len = np.linalg.norm(steps, axis=1)
        mean_len = float(np.median(step_len))
        bad = np.flatnonzero(np.abs(step_len - mean_len) > 0.05 * mean_len)
        if bad.size:
            k = int(bad[0])
            gap = step_len[k]
            what = (f"a missing slice between positions {dist[groups[k][0]]:.2f} and "
                    f"{dist[groups[k + 1][0]]:.2f} mm (gap {gap:.2f} mm, usual step "
                    f"{mean_len:.2f} mm)") if gap > 1.5 * mean_len else (
                    f"uneven slice spacing ({step_len.min():.3f} to {step_len.max():.3f} mm)")
            raise VolumeReadError(
                f"the series of '{os.path.basename(first.filename)}' has {what}; a volume needs evenly spaced "
                "slices: complete the series or choose another one")
        dz, zdir = even_step(slice_pos, where_of(first), "slices")
    else:
        dz, zdir = 1.0, normal
    return groups, slice_pos, dz, zdir, row, col, n_phases


def _plan(headers, notes, spacing):
    if has_place(headers[0]):
        if spacing is not None:
            raise ParameterError(f"'{where_of(headers[0])}' gives its own geometry (ImagePositionPatient, "
                                 "PixelSpacing); leave the spacing (--spacing) unset")
        return _series_plan(headers, notes)
    return _unplaced_plan(headers, notes, spacing)


def _read_single_frame_series(headers, progress, limit=None, spacing=None, notes=None) -> Volume:
    notes = list(notes or [])
    first = headers[0]
    groups, slice_pos, dz, zdir, row, col, n_phases = _plan(headers, notes, spacing)
    nz = len(groups)
    rows, cols = int(first.Rows), int(first.Columns)
    check_declared(first.filename, (n_phases, nz, rows, cols), 4, limit, what="voxels (phases x slices x "
                   "rows x columns)")
    color = is_color(first)
    data = np.empty((n_phases, nz, rows, cols, *((3,) if color else ())), dtype=np.float32)
    total = nz * n_phases
    float_needed = False
    done = 0
    for z, g in enumerate(groups):
        for t, i in enumerate(g):
            ds = _read_full(headers[i].filename)
            if int(ds.Rows) != rows or int(ds.Columns) != cols:
                raise VolumeReadError(
                    f"'{ds.filename}' is {ds.Rows}x{ds.Columns}, the series {rows}x{cols}")
            pix = decoded_pixels(ds, notes, expected=(rows, cols), keep_color=color)
            slope, inter = rescale_of(ds)
            data[t, z] = pix.reshape(data.shape[2:]) * np.float32(slope) + np.float32(inter)
            float_needed |= (slope != int(slope)) or (inter != int(inter))
            done += 1
            if progress and done % 8 == 0:
                progress(done / total, "reading DICOM")
    channels = color_channels(data if n_phases > 1 else data[0]) if color else []
    data = luma_of_channels(channels) if color else narrow(data, float_needed)
    dy, dx = (float(spacing[1]), float(spacing[2])) if spacing is not None else pixel_spacing(first, notes)
    times = None
    if n_phases > 1:
        timed = all("TriggerTime" in headers[g[t]] for g in groups for t in range(n_phases))
        times = np.array([np.mean([trigger_time(headers[g[t]]) for g in groups]) for t in range(n_phases)]) \
            if timed else None
    elif not color:
        data = data[0]
    return Volume(data=data, spacing=(dz, dy, dx), origin=slice_pos[0], direction=np.column_stack([zdir, col, row]),
                  modality=str(first.get("Modality", "")), unit=unit_of(first), times=times,
                  name=str(first.get("SeriesDescription", "") or first.get("Modality", "") or "DICOM"),
                  meta={"series_uid": str(first.get("SeriesInstanceUID", "")), "source": "dicom", "notes": notes},
                  channels=channels, true_color=color)


def dicom_stream(path: str, series_uid: str | None = None):
    """The slices of a single-phase, placed DICOM series (a folder, or one file of it) as a
    core/io/slice_stream.py SliceStream, each file decoded when its slice is asked for (a
    study larger than its budget is downsampled as it is read); None for anything else
    (a cine, a multi-frame file, images without positions, an unclear folder): they are
    read whole, and read_dicom says what is wrong."""
    try:
        headers, notes = series_headers(path, series_uid)
    except VolumeReadError:
        return None
    if len(headers) < 2 or not has_place(headers[0]) or is_color(headers[0]) \
            or any(frame_count(h) > 1 for h in headers):
        return None                  # (color series are read whole: their channels come too)
    groups, slice_pos, dz, zdir, row, col, n_phases = _series_plan(headers, notes)
    if n_phases > 1:
        return None
    first = headers[0]
    rows, cols = int(first.Rows), int(first.Columns)

    def read(z: int) -> np.ndarray:
        ds = _read_full(headers[groups[z][0]].filename)
        if int(ds.Rows) != rows or int(ds.Columns) != cols:
            raise VolumeReadError(f"'{ds.filename}' is {ds.Rows}x{ds.Columns}, the series {rows}x{cols}")
        slope, inter = rescale_of(ds)
        return decoded_pixels(ds, notes, expected=(rows, cols)).reshape(rows, cols) * np.float32(slope) \
            + np.float32(inter)
    dy, dx = pixel_spacing(first, notes)
    modality = str(first.get("Modality", ""))
    return SliceStream((len(groups), rows, cols), np.dtype(np.float32), (dz, dy, dx), slice_pos[0],
                       np.column_stack([zdir, col, row]), read, name=str(first.get("SeriesDescription", "")
                                                                         or modality or "DICOM"),
                       modality=modality, unit=unit_of(first),
                       meta={"series_uid": str(first.get("SeriesInstanceUID", "")), "source": "dicom", "notes": notes},
                       path=path)
