"""``volumina surfaces``: a study's structures (or an iso-value of its values) as surfaces
people print, put on slides and open in a browser: STL, OBJ + MTL, PLY, glTF (.glb), one file
by its extension or a folder of them."""
from __future__ import annotations

import os

from ..core.errors import VoluminaError
from ..core.surfaces import SurfaceOptions
from ..services.ingest import ImportOptions, read_surface_study
from ..services.surfaces import export_surfaces, make_surfaces
from .common import Outcome, add_study_args, whole

HELP = "a study's structures or an iso-value as surfaces: STL (printing), OBJ, PLY, glTF"


def add_arguments(p):
    add_study_args(p)
    what = p.add_mutually_exclusive_group()
    what.add_argument("--structures", metavar="NAMES", help="the structures of --labels to make, by name or number, "
                      "comma-separated (default: all)")
    what.add_argument("--iso", type=float, metavar="VALUE", help="the surface where the values cross VALUE (bone: "
                      "300 for a CT in HU) instead of structures")
    p.add_argument("--smooth", type=whole(0, 200), default=10, help="Taubin smoothing iterations (the enclosed "
                   "volume kept; default 10, 0: none)")
    p.add_argument("--fill-holes", action="store_true", help="fill a structure's enclosed cavities")
    p.add_argument("--largest", action="store_true", help="keep each surface's largest connected part (drops a "
                   "CT's table or head rest)")
    p.add_argument("--max-triangles", type=whole(12, 1 << 30), metavar="N", help="at most N triangles a surface")
    p.add_argument("--out", default="surfaces", help="a .stl (all in one, mm), .obj (+ .mtl), .ply (vertex colors) "
                   "or .glb (metres, a node a structure); or a folder: an STL a structure and all of them as "
                   "surfaces.glb, .obj, .ply (default: surfaces/)")
    p.add_argument("--html", metavar="FILE", help="also a self-contained web page (.html) showing the surfaces "
                   "with orbit controls and their names in their colors (no network needed to view it)")


def read(args):
    """The study's voxels alone (services/ingest.py read_surface_study): nothing is added to
    a scene and no grid written, as surfaces need neither."""
    options = ImportOptions(max_voxels=args.max_voxels, resample_filter=args.filter, series_uid=args.series,
                            keep_table=args.keep_table,
                            raw_shape=tuple(args.raw_shape) if args.raw_shape else None, raw_dtype=args.raw_dtype,
                            spacing=tuple(args.spacing) if args.spacing else None,
                            label_map=os.path.abspath(args.labels) if args.labels else None,
                            label_names=os.path.abspath(args.label_names) if args.label_names else None)
    if args.label_names and not args.labels:
        raise VoluminaError("--label-names goes with --labels (the label map it names)")
    if args.sample or not args.input:
        if args.labels:
            raise VoluminaError("--labels goes with --input (a study file); a sample brings its own")
        volume = read_surface_study(None, options, args.sample or "ct-head", args.phantom_size)
    else:
        volume = read_surface_study(os.path.abspath(args.input), options)
    print(f"volumina: {volume.name} {volume.shape[-3:][::-1]} voxels", flush=True)
    return volume


def run(args) -> Outcome:
    if args.iso is None and not (args.labels or args.sample):
        raise VoluminaError("give the structures' segmentation (--labels) or an iso-value (--iso VALUE)")
    if args.html and not args.html.lower().endswith((".html", ".htm")):
        raise VoluminaError(f"--html writes a web page: give a .html file, not '{os.path.basename(args.html)}'")
    volume = read(args)
    options = SurfaceOptions(smooth=args.smooth, fill_holes=args.fill_holes, largest=args.largest,
                             max_triangles=args.max_triangles)
    names = [n.strip() for n in args.structures.split(",") if n.strip()] if args.structures else None
    surfaces = make_surfaces(volume, names, args.iso, options)
    magnified = float(volume.meta.get("magnified", 1.0))
    paths, notes = export_surfaces(volume.name, magnified, surfaces, os.path.abspath(args.out),
                                   os.path.abspath(args.html) if args.html else None)
    enlarged = magnified ** 3
    for s in surfaces:
        print(f"volumina: {s.name}: {len(s.faces)} triangles, {abs(s.volume_mm3) / 1000 / enlarged:.4g} cm^3",
              flush=True)
    for note in notes:
        print(f"volumina: note: {note}", flush=True)
    for p in paths:
        print(p)
    return Outcome(paths)
