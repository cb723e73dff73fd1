"""``volumina surfaces``: a study's structures (or an iso-value of its values) as surfaces
people print, put on slides and open in a browser: STL, OBJ + MTL, PLY, glTF (.glb), one file
by its extension or a folder of them."""
from __future__ import annotations

import os

import bpy

from ..core.errors import VoluminaError
from ..core.surfaces import SurfaceOptions
from ..services.surfaces import export_surfaces, study_surfaces
from .common import Outcome, add_study_args, load, whole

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


def run(args) -> Outcome:
    if args.iso is None and not (args.labels or args.sample):
        raise VoluminaError("give the structures' segmentation (--labels) or an iso-value (--iso VALUE)")
    if args.html and not args.html.lower().endswith((".html", ".htm")):
        raise VoluminaError(f"--html writes a web page: give a .html file, not '{os.path.basename(args.html)}'")
    study = load(args, None)
    options = SurfaceOptions(smooth=args.smooth, fill_holes=args.fill_holes, largest=args.largest,
                             max_triangles=args.max_triangles)
    names = [n.strip() for n in args.structures.split(",") if n.strip()] if args.structures else None
    surfaces = study_surfaces(bpy.context, study, names, args.iso, options)
    paths, notes = export_surfaces(study, surfaces, os.path.abspath(args.out),
                                   os.path.abspath(args.html) if args.html else None)
    enlarged = float(study.settings.length_scale or 1.0) ** 3
    for s in surfaces:
        print(f"volumina: {s.name}: {len(s.faces)} triangles, {abs(s.volume_mm3) / 1000 / enlarged:.4g} cm^3",
              flush=True)
    for note in notes:
        print(f"volumina: note: {note}", flush=True)
    for p in paths:
        print(p)
    return Outcome(paths)
