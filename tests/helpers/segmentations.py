"""DICOM-SEG files written by highdicom (an independent writer) on a given source series."""
import highdicom as hd
import numpy as np
import pydicom
from pydicom.sr.codedict import codes


def write_binary_seg(path, source_files, masks, names):
    """A BINARY DICOM-SEG at ``path`` on the images ``source_files`` (in slice order):
    ``masks`` (slices, rows, columns, segments) booleans, one segment per name."""
    src = [pydicom.dcmread(str(f)) for f in source_files]
    seg = hd.seg.Segmentation(
        source_images=src, pixel_array=np.asarray(masks, np.uint8),
        segmentation_type=hd.seg.SegmentationTypeValues.BINARY,
        segment_descriptions=[hd.seg.SegmentDescription(
            segment_number=i + 1, segment_label=name, segmented_property_category=codes.SCT.Organ,
            segmented_property_type=codes.SCT.Organ, algorithm_type=hd.seg.SegmentAlgorithmTypeValues.MANUAL)
            for i, name in enumerate(names)],
        series_instance_uid=hd.UID(), series_number=2, sop_instance_uid=hd.UID(), instance_number=1,
        manufacturer="t", manufacturer_model_name="t", software_versions="1", device_serial_number="1")
    seg.save_as(str(path))
    return path
