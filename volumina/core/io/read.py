"""Reading a study from a path: the formats Volumina reads (one vocabulary, ``FORMATS``: the
import dialog's file filter and the command line's help come from it; a test holds the
README's table to its labels), and the reader for a path, picked from its name, its magic
number or what a folder holds (``read_volume``; ``declared_shape`` reads the size a header
declares, for the import dialog's line before reading)."""
from __future__ import annotations

import os
import stat
from collections import Counter
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError, VolumeReadError, missing_file
from ..lazy import lazy_module
from ..vocabulary import Term, Vocabulary
from .arrays import read_numpy, read_raw
from .dicom import has_dicom_preamble, read_dicom
from .inv3 import read_inv3
from .limits import read_limit
from .metaimage import declared_shape as metaimage_shape
from .metaimage import read_metaimage
from .mrc import MRC_SUFFIXES, read_mrc
from .mrc import declared_shape as mrc_shape
from .neuroimaging import NEURO_SUFFIXES, read_neuroimaging
from .nifti import read_nifti
from .nrrd_io import read_nrrd
from .ome_zarr import declared_shape as zarr_shape
from .ome_zarr import is_zarr, read_ome_zarr
from .quiet import quiet_libraries
from .stacks import image_files, read_image_stack

nibabel = lazy_module("nibabel")
nrrd = lazy_module("nrrd")


@dataclass(frozen=True)
class StudyFormat:
    """A format: the file name endings that mark it, the library that reads it, what its
    files carry, and what Volumina assumes where they do not say."""
    suffixes: tuple
    library: str
    carries: str
    assumes: str


FORMATS = Vocabulary("study format", [
    Term("dicom", "DICOM", "A DICOM folder or file (its own series): CT, MR, PET, NM, US, RT Dose, secondary capture, "
         "enhanced multi-frame; uncompressed, RLE, deflate, JPEG (baseline, extended, lossless), JPEG-LS, JPEG 2000, "
         "HTJ2K",
         value=StudyFormat((".dcm", ".ima"), "pydicom, pylibjpeg (libjpeg, openjpeg)",
                           "geometry (positions, orientation, spacing; RT Dose grid offsets, NM detector planes), "
                           "modality, units (HU, Gy), cine phases and frame times, color (RGB, YBR, palette)",
                           "images without a position at the origin as axial slices (a folder's stacked in "
                           "InstanceNumber order); PixelSpacing, else ImagerPixelSpacing, an ultrasound region's "
                           "size or 1 mm; color in its own colors")),
    Term("nifti", "NIfTI", "NIfTI-1/2 (.nii, .nii.gz), 3D or 4D",
         value=StudyFormat((".nii", ".nii.gz"), "nibabel", "geometry (sform, else qform), spatial unit, time step",
                           "modality from a BIDS sidecar or the description; mm when the unit is unknown; NaN voxels "
                           "as background")),
    Term("analyze", "Analyze 7.5", "Analyze (.hdr + .img), read as nibabel reads it",
         value=StudyFormat((".hdr", ".img", ".hdr.gz", ".img.gz"), "nibabel", "spacing, SPM's origin",
                           "no orientation: nibabel's radiological convention (x from right to left)")),
    Term("mgh", "FreeSurfer MGH", "FreeSurfer volumes (.mgz, .mgh), 3D or 4D",
         value=StudyFormat(NEURO_SUFFIXES["mgh"], "nibabel", "geometry (vox2ras), TR",
                           "frames 1 ms apart when no TR is set; per-vertex surface overlays are refused")),
    Term("minc", "MINC", "MINC 1 (netCDF) and MINC 2 (HDF5) volumes (.mnc)",
         value=StudyFormat(NEURO_SUFFIXES["minc"], "nibabel, h5py (MINC 2)",
                           "geometry (world coordinates of each dimension), time step", "1 mm when a step is missing")),
    Term("parrec", "PAR/REC", "Philips PAR/REC (.PAR with its .REC)",
         value=StudyFormat((".par",), "nibabel", "geometry (patient axes, angulation), scaling",
                           "several dynamics, echoes or image types read as frames in the REC's order")),
    Term("afni", "AFNI", "AFNI BRIK/HEAD datasets",
         value=StudyFormat(NEURO_SUFFIXES["afni"], "nibabel", "geometry (orientation codes, origin), TR",
                           "frames 1 ms apart when no TR is set")),
    Term("nrrd", "NRRD", "NRRD (.nrrd, .nhdr with its data file), attached, detached, gzip",
         value=StudyFormat((".nrrd", ".nhdr"), "pynrrd", "geometry (space, directions, origin), modality keys",
                           "LPS when no space is named; a 2D image as one slice 1 mm thick")),
    Term("metaimage", "MetaImage", "ITK MetaImage (.mha, or .mhd with .raw/.zraw or a LIST of slices)",
         value=StudyFormat((".mha", ".mhd"), "Volumina (text header; zlib)",
                           "geometry (Offset, TransformMatrix, ElementSpacing, AnatomicalOrientation)",
                           "an axial stack without a matrix or orientation letters; 1 mm without spacing; a 2D "
                           "image as one slice")),
    Term("mrc", "MRC/CCP4", "Cryo-EM and tomography density maps (.mrc, .map, .rec, .ccp4, gzip too)",
         value=StudyFormat(MRC_SUFFIXES, "mrcfile", "voxel size (Å, per axis), origin, axis order",
                           "x, y, z as an axial stack; an axis of cell 0 takes the others' voxel size (1 Å when "
                           "none has one); presets fit the values above the noise")),
    Term("ome-zarr", "OME-Zarr", "OME-NGFF multiscale images (zarr v2 and v3) and plain zarr arrays",
         value=StudyFormat((".zarr",), "zarr, numcodecs", "scale, translation and units per level",
                           "micrometres when an axis names no unit; the first time point; channels count in "
                           "the budget")),
    Term("tiff", "TIFF", "A multi-page TIFF, OME-TIFF or ImageJ hyperstack (one file)",
         value=StudyFormat((".tif", ".tiff", ".ome.tif", ".ome.tiff"), "tifffile (Pillow for LZW and JPEG pages)",
                           "pixel size (OME PhysicalSize, ImageJ spacing and unit, resolution tags), time step",
                           "slice distance = pixel width, or 1 mm voxels, when no file says; up to 8 channels")),
    Term("image-stack", "Image stack", "A folder of TIFF, PNG, JPEG or BMP slices, in natural order of their names "
         "(or one of its slices)",
         value=StudyFormat((".png", ".jpg", ".jpeg", ".bmp"), "tifffile, Pillow",
                           "pixel size where the files hold it (not 72/96 dpi)",
                           "slice distance = pixel width, or 1 mm voxels; an axial stack")),
    Term("inv3", "InVesalius", "An InVesalius project (.inv3) with its masks",
         value=StudyFormat((".inv3",), "Volumina (tar + plist)", "spacing, modality, masks", "")),
    Term("numpy", "NumPy", "A .npy array (z, y, x) or Volumina's .npz (data, spacing, origin, direction, labels)",
         value=StudyFormat((".npy", ".npz"), "NumPy", ".npz: geometry and label masks",
                           ".npy: 1 mm voxels unless --spacing is given")),
    Term("raw", "Raw", "Raw voxels, given their shape, type and spacing",
         value=StudyFormat((".raw",), "NumPy", "nothing", "what --raw-shape, --raw-dtype and --spacing say")),
])
SUPPORTED_EXTENSIONS = tuple(dict.fromkeys(s for f in FORMATS.values() for s in f.value.suffixes))
# the formats that may take a --spacing (their files give none, or may lack one)
SPACING_FORMATS = ("image-stack", "tiff", "numpy", "raw", "dicom")   # (DICOM: images without positions)


def file_filter() -> str:
    """The import dialog's file filter: every suffix of every format."""
    return ";".join(f"*{s}" for s in SUPPORTED_EXTENSIONS)


def read_volume(path: str, series_uid: str | None = None, raw_shape=None, raw_dtype=None,
                spacing=None, progress=None, max_voxels: int | None = None):
    """Read a study from ``path`` (see _read_volume), the readers' libraries quiet
    (core/io/quiet.py: what they would warn of, the readers check and name)."""
    with quiet_libraries():
        return _read_volume(path, series_uid, raw_shape, raw_dtype, spacing, progress, max_voxels)


def _read_volume(path: str, series_uid: str | None = None, raw_shape=None, raw_dtype=None,
                 spacing=None, progress=None, max_voxels: int | None = None):
    """Read a study from ``path``, a file or folder of any format in FORMATS (a raw file
    needs ``raw_shape``, ``raw_dtype`` and ``spacing``). What a file declares is checked
    against the file and against the read limit of the voxel budget ``max_voxels`` before
    anything is allocated (core/io/limits.py). ``spacing`` (z, y, x mm) is for formats whose
    files may give none; for others it is refused, never ignored."""
    path = os.path.expanduser(path)
    if not os.path.exists(path):
        raise missing_file(path)
    limit = read_limit(max_voxels)
    refuse_non_volume(path)
    fmt = folder_format(path) if os.path.isdir(path) else study_format(path)
    if spacing is not None and fmt not in SPACING_FORMATS:
        raise ParameterError(f"--spacing is for image stacks, NumPy and raw files and DICOM images without "
                             f"positions; '{os.path.basename(path)}' is "
                             f"{FORMATS[fmt].label}, whose file gives its own geometry: leave --spacing out")
    if not os.path.isdir(path) and not stat.S_ISREG(os.stat(path).st_mode):
        raise VolumeReadError(f"'{path}' is not a regular file (a pipe or device?); give a study file")
    if fmt == "dicom":
        return read_dicom(path, series_uid=series_uid, progress=progress, limit=limit, spacing=spacing)
    if fmt in ("nifti", "analyze"):
        return read_nifti(path, limit=limit)
    if fmt in ("mgh", "minc", "parrec", "afni"):
        return read_neuroimaging(path, limit=limit)
    if fmt == "nrrd":
        return read_nrrd(path, limit=limit)
    if fmt == "metaimage":
        return read_metaimage(path, limit=limit)
    if fmt == "mrc":
        return read_mrc(path, limit=limit)
    if fmt == "ome-zarr":
        return read_ome_zarr(path, limit=limit, max_voxels=max_voxels)
    if fmt in ("tiff", "image-stack"):
        return read_image_stack(path, spacing=spacing, limit=limit, progress=progress)
    if fmt == "inv3":
        return read_inv3(path, limit=limit)
    if fmt == "numpy":
        return read_numpy(path, spacing=spacing, limit=limit)
    if raw_shape is not None:
        return read_raw(path, raw_shape, raw_dtype or "int16", spacing or (1.0, 1.0, 1.0), limit=limit)
    raise VolumeReadError(
        f"'{path}': unknown file type; Volumina reads {', '.join(f.label for f in FORMATS.values())} "
        f"({' '.join(SUPPORTED_EXTENSIONS)}), and raw files given their shape, type and spacing")


def study_format(path: str) -> str:
    """The name in FORMATS of the reader ``read_volume`` picks for ``path``: from a folder's
    contents, the file name, or the DICOM magic number; 'raw' for anything else (its shape,
    type and spacing are needed). Never raises: a folder it cannot tell is 'dicom' (the
    reader then says what the folder holds)."""
    if os.path.isdir(path):
        try:
            return folder_format(path)
        except VolumeReadError:
            return "dicom"
    low = path.lower()
    if low.endswith(".rec") and _has_par(path):      # Philips REC beside its PAR; else IMOD's MRC .rec
        return "parrec"
    # longest endings first: '.ome.tif' before '.tif', '.nii.gz' before '.gz'
    endings = sorted(((s, name) for name, t in FORMATS.items() for s in t.value.suffixes),
                     key=lambda p: -len(p[0]))
    for suffix, name in endings:
        if low.endswith(suffix):
            return name
    try:
        if os.path.isfile(path) and has_dicom_preamble(path):
            return "dicom"
    except OSError:           # unreadable here: the reader says why when the import runs
        pass
    return "raw"


def _has_par(path: str) -> bool:
    stem = os.path.splitext(path)[0]
    return any(os.path.isfile(stem + e) for e in (".PAR", ".par", ".Par"))


# files people bring that hold no volume: refused in one line saying what they are
NOT_VOLUMES = {
    ".gii": "a GIFTI file (surface meshes and per-vertex data)",
    ".trk": "a TrackVis file (streamlines)", ".tck": "an MRtrix file (streamlines)",
    ".dconn.nii": "a CIFTI-2 file (grayordinate data)", ".dtseries.nii": "a CIFTI-2 file (grayordinate data)",
    ".dscalar.nii": "a CIFTI-2 file (grayordinate data)", ".dlabel.nii": "a CIFTI-2 file (grayordinate data)",
    ".pconn.nii": "a CIFTI-2 file (parcel data)", ".ptseries.nii": "a CIFTI-2 file (parcel data)",
    ".pscalar.nii": "a CIFTI-2 file (parcel data)", ".dpconn.nii": "a CIFTI-2 file (grayordinate data)",
}


def refuse_non_volume(path: str) -> None:
    """One line for a file that holds surfaces, streamlines or grayordinates, not voxels."""
    low = path.lower()
    for ending, what in NOT_VOLUMES.items():
        if low.endswith(ending) or low.endswith(ending + ".gz"):
            raise VolumeReadError(f"'{path}' is {what}, not a volume; Volumina reads volumes (voxels): give the "
                                  "volume it was made from")


def folder_format(folder: str) -> str:
    """What a folder holds: a zarr store, image slices, or (the default) DICOM. A folder of
    NIfTI files is a segmentation (a TotalSegmentator mask folder), not a study: one line
    says so; an empty or foreign folder's error names what it found."""
    if is_zarr(folder) or folder.lower().rstrip("/\\").endswith(".zarr"):
        return "ome-zarr"
    try:
        names = [n for n in os.listdir(folder) if not n.startswith(".")]
    except OSError as err:
        raise VolumeReadError(f"cannot list the folder '{folder}': {err.strerror}") from err
    files = [n for n in names if os.path.isfile(os.path.join(folder, n))]
    dicom = [n for n in files[:2000] if n.lower().endswith((".dcm", ".ima"))
             or has_dicom_preamble(os.path.join(folder, n))]
    if not dicom and image_files(folder):
        return "image-stack"
    if not dicom:
        nifti = [n for n in files if n.lower().endswith((".nii", ".nii.gz"))]
        subfolders = [n for n in names if os.path.isdir(os.path.join(folder, n))]
        if nifti and not subfolders:
            raise VolumeReadError(f"'{folder}' holds {len(nifti)} NIfTI files and no DICOM images: a folder of "
                                  "segmentation masks (TotalSegmentator's) is given with --labels; a study is "
                                  "one of the files")
        if not subfolders:
            raise VolumeReadError(f"no DICOM images or image slices in '{folder}' (it holds "
                                  f"{describe_folder(files) or 'nothing'}); Volumina reads a folder of DICOM images "
                                  "or of TIFF, PNG, JPEG or BMP slices, or an OME-Zarr store")
    return "dicom"


def describe_folder(files) -> str:
    """'3 .txt, 2 .json files' for an error naming what a folder holds."""
    counts = Counter(os.path.splitext(n)[1].lower() or "(no extension)" for n in files)
    return ", ".join(f"{c} {ext}" for ext, c in counts.most_common(6)) + (" files" if counts else "")


def declared_shape(path: str, max_voxels: int | None = None) -> tuple | None:
    """The array shape, (z, y, x) or (t, z, y, x), a file declares in its header (nothing
    else is read); None for formats measured as they are read, or an unreadable header."""
    try:
        fmt = study_format(path)
        if fmt in ("nifti", "analyze"):        # (the header only: nibabel reads the data lazily)
            dims = tuple(int(d) for d in nibabel.load(path).header.get_data_shape())
        elif fmt in ("mgh", "minc", "parrec", "afni"):
            dims = tuple(int(d) for d in nibabel.load(path).shape)
        elif fmt == "nrrd":
            dims = tuple(int(d) for d in nrrd.read_header(path)["sizes"])
        elif fmt == "numpy" and path.lower().endswith(".npy"):
            return tuple(int(d) for d in np.load(path, mmap_mode="r").shape)
        elif fmt == "metaimage":
            return metaimage_shape(path)
        elif fmt == "mrc":
            return mrc_shape(path)
        elif fmt == "ome-zarr":
            return zarr_shape(path, max_voxels)
        else:
            return None
    except Exception:          # (any header a reader refuses: the import says why)
        return None
    spatial, extra = dims[:3], dims[3:]          # files store x fastest: arrays are (z, y, x)
    frames = 1
    for d in extra:
        frames *= d
    return (frames, *spatial[::-1]) if frames > 1 else tuple(spatial[::-1])


