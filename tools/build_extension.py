"""Build the Volumina extension zip with Blender's own tool (blender_ext.py, inside bpy):
download the pinned wheels the manifest lists, validate the manifest against Blender's tag
list, and build into build/. Prints the zip's path.

Only an allow-list goes in: the files git tracks under volumina/ (as committed or edited,
never untracked ones: a stray render or a scratch script stays out) and the manifest's
wheels, staged in a temporary folder that the build reads.

    python tools/build_extension.py [--output-dir build]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = os.path.join(ROOT, "volumina")     # the extension: its manifest lives here


def blender_scripts() -> str:
    import importlib.util
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        sys.exit("build: the bpy module is not installed; run ./volumina.sh build")
    base = spec.submodule_search_locations[0]
    versions = [d for d in os.listdir(base) if re.fullmatch(r"\d+\.\d+", d)]
    return os.path.join(base, versions[0], "scripts")


def valid_tags_json(scripts: str, out_dir: str) -> str:
    """Blender's tag list (a Python module) as the JSON file the validator takes."""
    ns: dict = {}
    with open(os.path.join(scripts, "modules", "_bpy_internal", "extensions", "tags.py")) as f:
        exec(compile(f.read(), "tags.py", "exec"), ns)  # Blender's own file, not user input
    path = os.path.join(out_dir, "valid_tags.json")
    with open(path, "w") as f:
        json.dump({"add-on": sorted(ns["addons"]), "theme": sorted(ns["themes"])}, f)
    return path


def fetch_wheels() -> None:
    with open(os.path.join(PACKAGE, "blender_manifest.toml"), "rb") as f:
        wheels = tomllib.load(f)["wheels"]
    folder = os.path.join(PACKAGE, "wheels")
    os.makedirs(folder, exist_ok=True)
    missing = [w for w in wheels if not os.path.isfile(os.path.join(PACKAGE, w))]
    if not missing:
        return
    specs = []
    for w in missing:
        name, version = os.path.basename(w).split("-")[:2]
        specs.append(f"{name.replace('_', '-')}=={version}")
    subprocess.run([sys.executable, "-m", "pip", "download", "-q", "--no-deps",
                    "--only-binary=:all:", "-d", folder, *specs], check=True)
    still = [w for w in wheels if not os.path.isfile(os.path.join(PACKAGE, w))]
    if still:
        sys.exit(f"build: pip did not produce {still}")


def tracked_files() -> list[str]:
    """The extension's files git tracks (paths relative to volumina/)."""
    run = subprocess.run(["git", "-C", ROOT, "ls-files", "-z", "--", "volumina"], capture_output=True, check=True)
    names = [n for n in run.stdout.decode().split("\0") if n]
    if not names:
        sys.exit("build: git lists no files under volumina/; build from a clone of the repository")
    return [os.path.relpath(n, "volumina") for n in names if os.path.isfile(os.path.join(ROOT, n))]


def stage(folder: str) -> str:
    """Copy the allow-list (tracked files and the manifest's wheels) into ``folder``."""
    with open(os.path.join(PACKAGE, "blender_manifest.toml"), "rb") as f:
        wheels = [os.path.normpath(w) for w in tomllib.load(f)["wheels"]]
    for rel in tracked_files() + wheels:
        dst = os.path.join(folder, rel)
        os.makedirs(os.path.dirname(dst), exist_ok=True)
        shutil.copy2(os.path.join(PACKAGE, rel), dst)
    return folder


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--output-dir", default=os.path.join(ROOT, "build"))
    args = p.parse_args(argv)
    os.makedirs(args.output_dir, exist_ok=True)
    scripts = blender_scripts()
    tool = os.path.join(scripts, "addons_core", "bl_pkg", "cli", "blender_ext.py")
    tags = valid_tags_json(scripts, args.output_dir)
    fetch_wheels()
    with tempfile.TemporaryDirectory(prefix="volumina-build-") as tmp:
        source = stage(os.path.join(tmp, "volumina"))
        subprocess.run([sys.executable, tool, "validate", "--valid-tags", tags, source], check=True)
        # pure-Python wheels: one zip fits all platforms
        subprocess.run([sys.executable, tool, "build", "--source-dir", source, "--output-dir",
                        args.output_dir, "--valid-tags", tags], check=True)
    zips = sorted(os.path.join(args.output_dir, z) for z in os.listdir(args.output_dir)
                  if z.endswith(".zip"))
    for z in zips:
        print(z)
    return 0


if __name__ == "__main__":
    sys.exit(main())
