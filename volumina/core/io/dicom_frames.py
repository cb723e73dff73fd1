"""Multi-frame DICOM objects, each placed by what its kind carries:

- enhanced images (CT, MR, PET...): per-frame positions in the functional groups;
- RT Dose: ImagePositionPatient plus GridFrameOffsetVector along the slice normal, values
  times DoseGridScaling (grays), so a dose lies on its CT wherever both are loaded;
- nuclear-medicine tomograms (RECON TOMO): the detector's orientation and position and
  SpacingBetweenSlices;
- cines (ultrasound, secondary capture, angiography): FrameTime or FrameTimeVector, one 2D
  image per time frame;
- anything else: frames stacked at an assumed slice distance, said in a note.

An image without a place in the body (assumed_plane) lies at the origin as an axial plane,
its pixels PixelSpacing, ImagerPixelSpacing or the ultrasound region's physical size apart,
else 1 mm; a note says so and how to set it."""
from __future__ import annotations

import numpy as np

from ..channels import RGB_NAMES, Channel, luma_of_channels
from ..errors import VolumeReadError
from ..volume import Volume
from .dicom_pixels import decoded_pixels, field_of, frame_count, is_color, narrow, rescale_of, unit_of, where_of
from .header_values import number, numbers
from .limits import check_declared, check_frame_count

SPACING_REL_TOL = 0.05
AXIAL = (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))     # row (x) and column (y) directions
_US_CM = 3                                                         # PhysicalUnits code for cm


def position_of(ds, where: str | None = None) -> np.ndarray:
    """ImagePositionPatient as three finite millimetre values."""
    return numbers(field_of(ds, "ImagePositionPatient"), "ImagePositionPatient", where or where_of(ds), 3)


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


def has_place(ds) -> bool:
    """Whether the image says where it lies in the body (position and orientation)."""
    return field_of(ds, "ImagePositionPatient") is not None and field_of(ds, "ImageOrientationPatient") is not None


def pixel_spacing(ds, notes: list | None = None) -> tuple[float, float]:
    """(between rows, between columns) in mm: PixelSpacing, else ImagerPixelSpacing (at the
    detector: a projection's magnification is not known), else an ultrasound region's
    physical size, else 1 mm; a note says which it took when it is not PixelSpacing."""
    where = where_of(ds)
    if field_of(ds, "PixelSpacing") is not None:
        dy, dx = numbers(field_of(ds, "PixelSpacing"), "PixelSpacing", where, 2, positive=True)
        return float(dy), float(dx)
    if field_of(ds, "ImagerPixelSpacing") is not None:
        dy, dx = numbers(field_of(ds, "ImagerPixelSpacing"), "ImagerPixelSpacing", where, 2, positive=True)
        _note(notes, f"the pixels are ImagerPixelSpacing {dy:g} x {dx:g} mm apart (at the detector: the "
                     "projection's magnification is not corrected)")
        return float(dy), float(dx)
    for region in ds.get("SequenceOfUltrasoundRegions", None) or []:
        if region.get("PhysicalUnitsXDirection") == _US_CM and region.get("PhysicalUnitsYDirection") == _US_CM:
            dx = 10.0 * number(region.get("PhysicalDeltaX"), "PhysicalDeltaX", where, positive=True)
            dy = 10.0 * number(region.get("PhysicalDeltaY"), "PhysicalDeltaY", where, positive=True)
            _note(notes, f"the pixels are {dy:.4g} x {dx:.4g} mm apart, the size of the ultrasound region's pixels")
            return dy, dx
    _note(notes, "the DICOM images give no PixelSpacing: 1 mm pixels are assumed")
    return 1.0, 1.0


def assumed_plane(ds, notes: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(origin, row, column) of an image that does not say where it lies: the origin, an
    axial plane; a note says so."""
    _note(notes, "the images give no place in the body (no ImagePositionPatient/ImageOrientationPatient): they "
                 "are placed at the origin as axial slices, x to the left and y to the back (move the study "
                 "object to place it; --spacing Z Y X sets the voxel size)")
    return np.zeros(3), *AXIAL


def slice_distance(ds, notes: list, spacing_given=None) -> float:
    """The distance between slices stacked without positions: SpacingBetweenSlices, else
    SliceThickness, else 1 mm, said in a note."""
    if spacing_given is not None:
        return float(spacing_given[0])
    for keyword in ("SpacingBetweenSlices", "SliceThickness"):
        if field_of(ds, keyword) is not None:
            dz = abs(number(field_of(ds, keyword), keyword, where_of(ds), nonzero=True))
            _note(notes, f"the slices carry no positions: they are stacked {dz:g} mm apart ({keyword})")
            return dz
    _note(notes, "the slices carry no positions or slice distance: they are stacked 1 mm apart (give --spacing "
                 "Z Y X to set it)")
    return 1.0


def _note(notes, text: str) -> None:
    if notes is not None and text not in notes:
        notes.append(text)


def read_multiframe(ds, limit=None, spacing=None) -> Volume:
    """A multi-frame object as a Volume, placed by what its kind carries (module docstring).
    ``spacing`` (z, y, x mm) is for an object that gives no geometry of its own."""
    n = check_frame_count(where_of(ds), frame_count(ds), "NumberOfFrames") if _is_cine(ds) else frame_count(ds)
    rows = int(number(field_of(ds, "Rows"), "Rows", where_of(ds), whole=True, positive=True))
    cols = int(number(field_of(ds, "Columns"), "Columns", where_of(ds), whole=True, positive=True))
    check_declared(where_of(ds), (n, rows, cols), 4, limit, what="voxels (frames x rows x columns)")
    per_frame = ds.get("PerFrameFunctionalGroupsSequence")
    if per_frame is not None and len(per_frame) == n and len(per_frame):
        return _enhanced(ds, n, rows, cols)
    if spacing is not None and has_place(ds):
        raise VolumeReadError(f"'{where_of(ds)}' gives its own geometry; leave the spacing (--spacing) unset")
    if str(ds.get("Modality", "")) == "RTDOSE" and field_of(ds, "GridFrameOffsetVector") is not None:
        return _rt_dose(ds, n, rows, cols)
    if str(ds.get("Modality", "")) == "NM" and _nm_tomogram(ds):
        return _nm(ds, n, rows, cols)
    if _is_cine(ds):
        return _cine(ds, n, rows, cols, spacing)
    return _stack(ds, n, rows, cols, spacing)


def _frames(ds, n, rows, cols, notes):
    """The decoded frames (n, rows, cols), or (n, rows, cols, 3) for color, with their
    (slope, intercept)."""
    pix = decoded_pixels(ds, notes, expected=(n, rows, cols), keep_color=True)
    pix = pix.reshape(n, rows, cols, 3) if is_color(ds) else pix.reshape(n, rows, cols)
    slope, inter = rescale_of(ds)
    return pix, slope, inter


def _volume(ds, data, spacing, origin, direction, notes, times=None, float_needed=False) -> Volume:
    """The Volume of a multi-frame object's ``data``; color data (a last axis of 3) becomes a
    color study: its red, green and blue channels, its luma the scalar."""
    channels = []
    if is_color(ds) and data.shape[-1] == 3:
        channels = color_channels(data)
        data = luma_of_channels(channels)
    return Volume(data=narrow(data, float_needed) if not channels else data, spacing=spacing, origin=origin,
                  direction=direction, modality=str(ds.get("Modality", "")), unit=unit_of(ds), times=times,
                  name=str(ds.get("SeriesDescription", "") or ds.get("Modality", "") or "DICOM"),
                  meta={"series_uid": str(ds.get("SeriesInstanceUID", "")), "source": "dicom", "notes": notes},
                  channels=channels, true_color=bool(channels))


def color_channels(rgb: np.ndarray) -> list:
    """Red, green and blue channels (each contiguous, in the smallest integer type that holds
    them) of an array whose last axis is R, G, B."""
    top = float(rgb.max()) if rgb.size else 0.0
    dtype = np.uint8 if top <= 255 and float(rgb.min()) >= 0 else np.uint16 if top <= 65535 else np.float32
    return [Channel(RGB_NAMES[k], np.ascontiguousarray(rgb[..., k]).astype(dtype, copy=False)) for k in range(3)]


def even_step(positions: np.ndarray, where: str, what: str = "frames") -> tuple[float, np.ndarray]:
    """(distance, direction) between evenly spaced ``positions`` (n, 3), in order; uneven
    ones are one line naming the file."""
    n = len(positions)
    steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    med = float(np.median(steps))
    if med <= 0 or np.any(np.abs(steps - med) > SPACING_REL_TOL * med):
        raise VolumeReadError(f"'{where}': {what} are unevenly spaced ({steps.min():.3f} to {steps.max():.3f} mm); "
                              "a volume needs evenly spaced slices")
    step = (positions[-1] - positions[0]) / (n - 1)
    dz = float(np.linalg.norm(step))
    return dz, step / dz


def _enhanced(ds, n, rows, cols) -> Volume:
    """Enhanced (multi-frame) image: per-frame positions from the functional groups."""
    where = where_of(ds)
    shared = (ds.get("SharedFunctionalGroupsSequence") or [None])[0]

    def item(frame, seq):
        for group in (frame, shared):
            if group is not None and seq in group and len(group[seq].value or []):
                return group[seq][0]
        return None

    positions, slopes, inters, spacings = [], [], [], set()
    row = col = None
    for k, f in enumerate(ds.PerFrameFunctionalGroupsSequence):
        pos, ori = item(f, "PlanePositionSequence"), item(f, "PlaneOrientationSequence")
        meas = item(f, "PixelMeasuresSequence")
        if pos is None or ori is None:
            raise VolumeReadError(f"'{where}': frame {k + 1} has no plane position or orientation "
                                  "(PlanePositionSequence, PlaneOrientationSequence)")
        positions.append(position_of(pos, where))
        row, col = unit_axes(field_of(ori, "ImageOrientationPatient"), where)
        if meas is not None and field_of(meas, "PixelSpacing") is not None:
            spacings.add(tuple(float(v) for v in numbers(field_of(meas, "PixelSpacing"), "PixelSpacing", where,
                                                         2, positive=True)))
        slope, inter = rescale_of(item(f, "PixelValueTransformationSequence") or ds, where)
        slopes.append(slope)
        inters.append(inter)
    if len(spacings) > 1:
        raise VolumeReadError(f"'{where}': its frames have {len(spacings)} different PixelSpacings "
                              f"({', '.join(f'{a:g} x {b:g}' for a, b in sorted(spacings))} mm); a volume needs one")
    notes: list = []
    dy, dx = spacings.pop() if spacings else pixel_spacing(ds, notes)
    positions = np.array(positions)
    normal = np.cross(row, col)
    order = np.argsort(positions @ normal, kind="stable")
    pix = decoded_pixels(ds, notes, expected=(n, rows, cols)).reshape(n, rows, cols)      # (color: its luma)
    s = np.asarray(slopes, dtype=np.float32)[order, None, None]
    c = np.asarray(inters, dtype=np.float32)[order, None, None]
    data = pix[order] * s + c
    float_needed = bool(np.any(s != np.round(s)) or np.any(c != np.round(c)))
    p = positions[order]
    dz, zdir = even_step(p, where) if n > 1 else (1.0, normal)
    return _volume(ds, data, (dz, dy, dx), p[0], np.column_stack([zdir, col, row]), notes,
                   float_needed=float_needed)


def _rt_dose(ds, n, rows, cols) -> Volume:
    """RT Dose: frame k lies GridFrameOffsetVector[k] mm along the normal from the
    position (offsets that do not start at 0 are absolute coordinates along the normal)."""
    where = where_of(ds)
    row, col = unit_axes(field_of(ds, "ImageOrientationPatient"), where)
    normal = np.cross(row, col)
    origin = position_of(ds)
    offsets = numbers(field_of(ds, "GridFrameOffsetVector"), "GridFrameOffsetVector", where, n)
    if offsets[0] != 0:
        offsets = offsets - float(origin @ normal)
    positions = origin[None, :] + offsets[:, None] * normal[None, :]
    order = np.argsort(offsets, kind="stable")
    notes: list = []
    dy, dx = pixel_spacing(ds, notes)
    pix, slope, inter = _frames(ds, n, rows, cols, notes)
    data = pix[order].astype(np.float32) * np.float32(slope) + np.float32(inter)
    p = positions[order]
    dz, zdir = even_step(p, where, "its dose planes (GridFrameOffsetVector)") if n > 1 else (1.0, normal)
    if str(ds.get("DoseUnits", "")).upper() == "RELATIVE":
        notes.append("the dose is relative (DoseUnits RELATIVE), not in grays")
    return _volume(ds, data, (dz, dy, dx), p[0], np.column_stack([zdir, col, row]), notes, float_needed=True)


def _nm_tomogram(ds) -> bool:
    kinds = [str(v).upper() for v in (ds.get("ImageType") or [])]
    detector = (ds.get("DetectorInformationSequence") or [None])[0]
    return any("TOMO" in k and "RECON" in " ".join(kinds) for k in kinds) and detector is not None \
        and has_place(detector)


def _nm(ds, n, rows, cols) -> Volume:
    """A reconstructed nuclear-medicine tomogram: the detector's plane, slices
    SpacingBetweenSlices (else SliceThickness) apart along its normal."""
    where = where_of(ds)
    detector = ds.DetectorInformationSequence[0]
    row, col = unit_axes(field_of(detector, "ImageOrientationPatient"), where)
    origin = position_of(detector, where)
    notes: list = []
    keyword = "SpacingBetweenSlices" if field_of(ds, "SpacingBetweenSlices") is not None else "SliceThickness"
    dz = abs(number(field_of(ds, keyword, 1.0), keyword, where, nonzero=True))
    if field_of(ds, keyword) is None:
        notes.append("the tomogram gives no slice distance: its slices are stacked 1 mm apart")
    dy, dx = pixel_spacing(ds, notes)
    pix, slope, inter = _frames(ds, n, rows, cols, notes)
    data = pix * np.float32(slope) + np.float32(inter)
    return _volume(ds, data, (dz, dy, dx), origin, np.column_stack([np.cross(row, col), col, row]), notes,
                   float_needed=slope != int(slope) or inter != int(inter))


def _is_cine(ds) -> bool:
    return any(field_of(ds, k) is not None for k in ("FrameTime", "FrameTimeVector"))


def frame_times(ds, n: int) -> np.ndarray:
    """The frames' times in ms from the first: FrameTimeVector (each frame's time from the
    one before) or FrameTime (the same for all)."""
    where = where_of(ds)
    if field_of(ds, "FrameTimeVector") is not None:
        steps = numbers(field_of(ds, "FrameTimeVector"), "FrameTimeVector", where, n, nonnegative=True)
        return np.cumsum(steps) - steps[0]
    return np.arange(n) * number(field_of(ds, "FrameTime"), "FrameTime", where, positive=True)


def _cine(ds, n, rows, cols, spacing=None) -> Volume:
    """A 2D cine: one image per time frame, (t, 1, rows, cols), at its place in the body or
    an assumed one."""
    notes: list = []
    origin, row, col = (position_of(ds), *unit_axes(field_of(ds, "ImageOrientationPatient"), where_of(ds))) \
        if has_place(ds) else assumed_plane(ds, notes)
    dy, dx = (float(spacing[1]), float(spacing[2])) if spacing is not None else pixel_spacing(ds, notes)
    pix, slope, inter = _frames(ds, n, rows, cols, notes)
    data = pix.reshape(n, 1, rows, cols, *pix.shape[3:]) * np.float32(slope) + np.float32(inter)
    notes.append(f"a cine of {n} frames ({frame_times(ds, n)[-1] / 1000:.3g} s): one image a time frame")
    return _volume(ds, data, (1.0, dy, dx), origin, np.column_stack([np.cross(row, col), col, row]), notes,
                   times=frame_times(ds, n), float_needed=slope != int(slope) or inter != int(inter))


def _stack(ds, n, rows, cols, spacing) -> Volume:
    """Frames with nothing saying where each lies: stacked along the image's normal (its
    place or the assumed one) at slice_distance, said in a note."""
    notes: list = []
    origin, row, col = (position_of(ds), *unit_axes(field_of(ds, "ImageOrientationPatient"), where_of(ds))) \
        if has_place(ds) else assumed_plane(ds, notes)
    dy, dx = (float(spacing[1]), float(spacing[2])) if spacing is not None else pixel_spacing(ds, notes)
    dz = slice_distance(ds, notes, spacing) if n > 1 else 1.0
    pix, slope, inter = _frames(ds, n, rows, cols, notes)
    data = pix * np.float32(slope) + np.float32(inter)
    if n > 1:
        notes.append(f"its {n} frames carry no positions of their own (no functional groups): they are read as "
                     "slices in their stored order")
    return _volume(ds, data, (dz, dy, dx), origin, np.column_stack([np.cross(row, col), col, row]), notes,
                   float_needed=slope != int(slope) or inter != int(inter))
