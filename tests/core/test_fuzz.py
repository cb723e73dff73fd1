"""Fuzzing the parsers of user files with hypothesis: for any input, a valid result or a
VoluminaError (one clear message), never another exception. CI runs a bounded number of
examples (FUZZ_EXAMPLES, default 150 per parser); `bench/bench_fuzz.py` (./volumina.sh bench fuzz) runs long."""
import io
import json
import os
import struct
import tarfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from volumina.core import transfer_tree as tt
from volumina.core.errors import VoluminaError
from volumina.core.io.arrays import read_numpy, read_raw
from volumina.core.io.inv3 import read_inv3
from volumina.core.io.label_tables import read_label_table

EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "150"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                             HealthCheck.too_slow])

json_values = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=True) | st.integers() | st.text(max_size=12),
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=10), inner, max_size=5),
    max_leaves=40)
FIELDS = ["scalar", "gradient_magnitude", "curvature", "distance", "labels", "label:x", "label:", "nope", 3, None]
tf_dicts = st.fixed_dictionaries({
    "opacity_points": st.lists(st.lists(st.floats(-1e4, 1e4) | st.text(max_size=2), max_size=3), max_size=5),
    "color_stops": st.lists(st.lists(st.floats(-1e4, 1e4) | st.lists(st.floats(-2, 2), max_size=4),
                                     max_size=3), max_size=4)})
nodes = st.recursive(
    st.fixed_dictionaries({"type": st.sampled_from(["component", "field", "x"]),
                           "field": st.sampled_from(FIELDS), "tf": tf_dicts | json_values}),
    lambda inner: st.fixed_dictionaries({
        "type": st.sampled_from(["sum", "product", "max", "min", "threshold", "component"]),
        "inputs": st.lists(inner, max_size=3), "weights": st.lists(st.floats(-2, 5) | st.text(max_size=2),
                                                                   max_size=3),
        "field": st.sampled_from(FIELDS), "threshold": st.floats() | st.text(max_size=3),
        "below": inner, "above": inner}),
    max_leaves=8)


def only_volumina_errors(call):
    try:
        call()
    except VoluminaError:
        pass


@FUZZ
@given(st.one_of(json_values.map(json.dumps), nodes.map(json.dumps), st.text(max_size=200)))
def test_transfer_function_json(text):
    only_volumina_errors(lambda: tt.from_json(text))


def test_deeply_nested_json_is_one_clear_error():
    with pytest.raises(VoluminaError, match="nested too deeply"):
        tt.from_json("[" * 100000 + "]" * 100000)


@FUZZ
@given(st.binary(max_size=400) | st.text(max_size=400).map(str.encode))
def test_label_tables(tmp_path_factory, raw):
    path = tmp_path_factory.mktemp("t") / "x.txt"
    path.write_bytes(raw)
    only_volumina_errors(lambda: read_label_table(str(path)))


def npy_bytes(draw_shape, dtype, payload):
    header = {"descr": dtype, "fortran_order": False, "shape": tuple(draw_shape)}
    text = repr(header).encode() + b" " * 10 + b"\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(text)) + text + payload


@FUZZ
@given(st.lists(st.integers(-5, 1 << 40), max_size=4), st.sampled_from(["<i2", "<f4", "|O", "<u1", "xx"]),
       st.binary(max_size=300))
def test_numpy_headers(tmp_path_factory, shape, dtype, payload):
    path = tmp_path_factory.mktemp("n") / "x.npy"
    path.write_bytes(npy_bytes(shape, dtype, payload))
    only_volumina_errors(lambda: read_numpy(str(path)))


@FUZZ
@given(st.binary(max_size=300))
def test_numpy_random_bytes(tmp_path_factory, raw):
    folder = tmp_path_factory.mktemp("r")
    for name in ("x.npy", "x.npz"):
        (folder / name).write_bytes(raw)
        only_volumina_errors(lambda name=name: read_numpy(str(folder / name)))


@FUZZ
@given(st.lists(st.integers(-3, 1 << 62), min_size=0, max_size=4), st.sampled_from(["int16", "uint8", "float32",
                                                                                      "nonsense"]))
def test_raw_shapes(tmp_path_factory, shape, dtype):
    path = tmp_path_factory.mktemp("raw") / "x.raw"
    path.write_bytes(b"\x00" * 64)
    only_volumina_errors(lambda: read_raw(str(path), shape, dtype))


def inv3_bytes(main: dict, members: dict) -> bytes:
    import plistlib
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        for name, data in {"main.plist": plistlib.dumps(main, fmt=plistlib.FMT_XML), **members}.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
    return buf.getvalue()


plist_text = st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=8)   # what plists can hold
plist_values = st.recursive(st.booleans() | st.integers(-10, 10 ** 6) | st.floats(allow_nan=False) |
                            plist_text, lambda inner: st.lists(inner, max_size=4) |
                            st.dictionaries(plist_text, inner, max_size=4), max_leaves=20)


@FUZZ
@given(st.fixed_dictionaries({"matrix": st.fixed_dictionaries({"shape": st.lists(st.integers(-2, 40), max_size=4),
                                                               "dtype": st.sampled_from(["int16", "uint8", "<f4",
                                                                                         "bogus"]),
                                                               "filename": st.just("matrix.dat")}),
                              "spacing": st.lists(st.floats(-1, 3) | plist_text, max_size=4),
                              "masks": plist_values}) | plist_values.filter(lambda v: isinstance(v, dict)),
       st.binary(max_size=200))
def test_inv3_projects(tmp_path_factory, main, matrix):
    path = tmp_path_factory.mktemp("i") / "x.inv3"
    path.write_bytes(inv3_bytes(main, {"matrix.dat": matrix}))
    only_volumina_errors(lambda: read_inv3(str(path)))


@FUZZ
@given(st.binary(max_size=300))
def test_inv3_random_bytes(tmp_path_factory, raw):
    path = tmp_path_factory.mktemp("j") / "x.inv3"
    path.write_bytes(raw)
    only_volumina_errors(lambda: read_inv3(str(path)))


from volumina.core.cardiac.io_sunnybrook import read_contour_file  # noqa: E402
from volumina.core.cardiac.io_volumina import read_study  # noqa: E402

point_lists = st.lists(st.lists(st.floats(allow_nan=True) | st.integers(-5, 500) | st.text(max_size=3),
                                max_size=3), max_size=12)
contour_json = st.fixed_dictionaries({
    "format": st.just("volumina-cardiac"), "version": st.just(1) | st.integers(),
    "times_ms": st.lists(st.floats(allow_nan=True) | st.text(max_size=2), max_size=4),
    "planes": st.lists(st.lists(st.lists(st.floats(-5, 5), max_size=3), max_size=3), max_size=3),
    "ed_phase": st.integers(-2, 5) | st.text(max_size=2),
    "septum_angle_deg": st.floats() | st.none() | st.text(max_size=2),
    "levels": st.lists(st.fixed_dictionaries({"phases": st.lists(st.fixed_dictionaries({
        "slices": st.lists(st.fixed_dictionaries({"endo": point_lists, "epi": point_lists | st.none()}),
                           max_size=3)}), max_size=3)}), max_size=2)}) | json_values


@FUZZ
@given(st.binary(max_size=300) | st.lists(st.tuples(st.floats(allow_nan=True), st.floats()), max_size=20).map(
    lambda pts: "\n".join(f"{x} {y}" for x, y in pts).encode()))
def test_sunnybrook_contour_text(tmp_path_factory, raw):
    path = tmp_path_factory.mktemp("c") / "IM-0001-0048-icontour-manual.txt"
    path.write_bytes(raw)
    only_volumina_errors(lambda: read_contour_file(str(path)))


@FUZZ
@given(contour_json.map(json.dumps) | st.binary(max_size=200).map(lambda b: b.decode("latin-1")))
def test_volumina_contours_json(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("v") / "contours.json"
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    only_volumina_errors(lambda: read_study(str(path)))


@FUZZ
@given(st.dictionaries(st.sampled_from(["planes", "times_ms", "shape", "name", "endo_0_0_0", "epi_0_0_0",
                                        "endo_1_0_0", "endo_x", "ed_phase", "septum_angle_deg"]),
                       st.lists(st.floats(allow_nan=True, width=32), max_size=12).map(np.array) |
                       st.integers(-3, 3).map(lambda n: np.zeros((max(n, 0), 2))), max_size=5))
def test_volumina_contours_npz(tmp_path_factory, arrays):
    path = tmp_path_factory.mktemp("z") / "contours.npz"
    np.savez(str(path), **arrays)
    only_volumina_errors(lambda: read_study(str(path)))


# --- header fields as values: any number, NaN, infinity or text in a field is a valid read
# or one VoluminaError, with no warning on the way (warnings would be extra output lines)

field_values = st.floats(allow_nan=True, allow_infinity=True) | st.integers(-(1 << 40), 1 << 40) | \
    st.sampled_from(["nan", "inf", "-inf", "abc", "", "1e308", "0"])


def valid_or_one_error(call):
    """The read's result (its values finite) or a VoluminaError; a warning fails the test."""
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        try:
            vol = call()
        except VoluminaError:
            return None
    assert np.all(np.isfinite(np.asarray(vol.spacing))) and np.all(np.isfinite(vol.origin))
    assert np.all(np.isfinite(np.asarray(vol.data, np.float64)))
    return vol


@FUZZ
@given(st.dictionaries(st.sampled_from(["scl_slope", "scl_inter", "vox_offset", "pixdim1", "pixdim3", "srow_x1",
                                        "srow_z3", "sform_code", "qform_code", "quatern_b", "dim5"]),
                       st.floats(allow_nan=True, allow_infinity=True, width=32) | st.integers(-3, 1 << 20),
                       max_size=4))
def test_nifti_header_fields(tmp_path_factory, fields):
    import nibabel as nib

    from volumina.core.io.read import read_volume
    header = nib.Nifti1Header()
    header.set_data_dtype(np.int16)
    frames = fields.pop("dim5", 1)
    shape = (6, 5, 4, 1, frames if isinstance(frames, int) and 1 <= frames <= 3 else 1)   # (trailing unit dims)
    header.set_data_shape(shape)
    header.set_sform(np.eye(4), code=1)
    header["vox_offset"] = 352
    for key, value in fields.items():
        try:
            if key[-1].isdigit():                       # one element of an array field: pixdim[1], srow_z[3]
                arr = np.array(header[key[:-1]], float)
                arr[int(key[-1])] = value
                header[key[:-1]] = arr
            else:
                header[key] = value
        except (ValueError, OverflowError, TypeError):
            continue                                    # (a value the field's type cannot hold: not writable)
    path = tmp_path_factory.mktemp("n") / "f.nii"
    data = np.arange(np.prod(shape), dtype=np.int16).reshape(shape, order="F")
    path.write_bytes(header.binaryblock + b"\0" * 4 + data.tobytes(order="F"))
    valid_or_one_error(lambda: read_volume(str(path)))


@FUZZ
@given(st.dictionaries(st.sampled_from(["space directions", "spacings", "kinds", "space origin", "sizes"]),
                       st.lists(field_values.map(str) | st.just("none") | st.just("(1,0,0)"), max_size=4).map(" ".join),
                       max_size=3))
def test_nrrd_header_fields(tmp_path_factory, fields):
    from volumina.core.io.read import read_volume
    head = {"type": "short", "dimension": "3", "sizes": "4 3 2", "endian": "little", "encoding": "raw",
            "space": "left-posterior-superior", **fields}
    text = "NRRD0004\n" + "".join(f"{k}: {v}\n" for k, v in head.items()) + "\n"
    path = tmp_path_factory.mktemp("r") / "f.nrrd"
    path.write_bytes(text.encode() + np.arange(24, dtype=np.int16).tobytes())
    valid_or_one_error(lambda: read_volume(str(path)))


@FUZZ
@given(st.sampled_from(["RescaleSlope", "RescaleIntercept", "ImagePositionPatient", "ImageOrientationPatient",
                        "PixelSpacing"]), st.lists(field_values.map(str), min_size=0, max_size=7))
def test_dicom_header_fields(tmp_path_factory, field, values):
    import pydicom
    from helpers.dicom_factory import write_series

    from volumina.core.io.read import read_volume
    folder = tmp_path_factory.mktemp("d")
    write_series(str(folder), [(0, 0, 2.0 * k) for k in range(3)])
    first = folder / "img000.dcm"
    ds = pydicom.dcmread(first)
    elem = ds[pydicom.datadict.tag_for_keyword(field)] if field in ds else None
    raw = "\\".join(values).encode("ascii", "replace")[:64]
    if elem is None:
        ds.add_new(pydicom.datadict.tag_for_keyword(field), "DS", "1")
        elem = ds[pydicom.datadict.tag_for_keyword(field)]
    ds.save_as(first, enforce_file_format=False)
    data = first.read_bytes()                          # the value's bytes as given, past pydicom's checks
    ds2 = pydicom.dcmread(first)
    old = ds2.get_item(pydicom.datadict.tag_for_keyword(field)).value
    old = old if isinstance(old, bytes) else str(old).encode()
    if old and data.count(old) == 1 and len(raw) <= len(old):
        first.write_bytes(data.replace(old, raw.ljust(len(old))))
    valid_or_one_error(lambda: read_volume(str(folder)))
