"""Write small synthetic DICOM series (from pydicom's CT_small.dcm) with chosen geometry."""
import copy
import os

import numpy as np
import pydicom
from pydicom.data import get_testdata_file
from pydicom.dataset import Dataset
from pydicom.uid import generate_uid


def write_series(folder, positions, iop=(1, 0, 0, 0, 1, 0), pixels=None, uid=None,
                 slope=1.0, intercept=-1024.0, trigger_times=None, names=None, rng=None):
    """One file per position; returns the series' pixel stack (stored values) in file order."""
    os.makedirs(folder, exist_ok=True)
    template = pydicom.dcmread(get_testdata_file("CT_small.dcm"))
    rows, cols = 16, 12
    uid = uid or generate_uid()
    rng = rng or np.random.default_rng(0)
    stack = []
    for k, pos in enumerate(positions):
        ds = copy.deepcopy(template)
        ds.SeriesInstanceUID = uid
        ds.SOPInstanceUID = generate_uid()
        ds.InstanceNumber = k + 1
        ds.ImagePositionPatient = [float(v) for v in pos]
        ds.ImageOrientationPatient = [float(v) for v in iop]
        ds.PixelSpacing = [0.8, 0.6]
        ds.Rows, ds.Columns = rows, cols
        ds.RescaleSlope, ds.RescaleIntercept = slope, intercept
        ds.SliceThickness = 99.0       # deliberately wrong: the reader must not use it
        ds.SliceLocation = -k * 7.0    # idem
        if trigger_times is not None:
            ds.TriggerTime = float(trigger_times[k])
        arr = pixels[k] if pixels is not None else rng.integers(0, 2000, (rows, cols)).astype(np.int16)
        ds.PixelData = arr.astype(np.int16).tobytes()
        ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 16, 16, 15, 1
        name = names[k] if names else f"img{k:03d}.dcm"
        ds.save_as(os.path.join(folder, name), enforce_file_format=False)
        stack.append(arr)
    return np.array(stack)


def write_multiframe(path, stack, spacing=(2.0, 0.8, 0.6), origin=(0.0, 0.0, 0.0), uid=None):
    """An enhanced multi-frame file (frames along z, per-frame positions in its functional
    groups) holding ``stack`` (frames, rows, columns) as int16; returns the stack."""
    stack = np.asarray(stack).astype(np.int16)
    os.makedirs(os.path.dirname(str(path)) or ".", exist_ok=True)
    ds = pydicom.dcmread(get_testdata_file("CT_small.dcm"))
    n, rows, cols = stack.shape
    ds.SeriesInstanceUID = uid or generate_uid()
    ds.SOPInstanceUID = generate_uid()
    ds.NumberOfFrames = n
    ds.Rows, ds.Columns = rows, cols
    ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 16, 16, 15, 1
    for kw in ("ImagePositionPatient", "ImageOrientationPatient", "PixelSpacing", "RescaleSlope",
               "RescaleIntercept"):
        if kw in ds:
            delattr(ds, kw)

    def item(**fields):
        d = Dataset()
        for k, v in fields.items():
            setattr(d, k, v)
        return d
    shared = item(PlaneOrientationSequence=[item(ImageOrientationPatient=[1.0, 0, 0, 0, 1.0, 0])],
                  PixelMeasuresSequence=[item(PixelSpacing=[spacing[1], spacing[2]], SliceThickness=spacing[0])],
                  PixelValueTransformationSequence=[item(RescaleSlope=1.0, RescaleIntercept=0.0, RescaleType="HU")])
    ds.SharedFunctionalGroupsSequence = [shared]
    ds.PerFrameFunctionalGroupsSequence = [
        item(PlanePositionSequence=[item(ImagePositionPatient=[origin[0], origin[1], origin[2] + k * spacing[0]])])
        for k in range(n)]
    ds.PixelData = stack.tobytes()
    ds.save_as(str(path), enforce_file_format=False)
    return stack
