"""Build the Volumina extension with Blender's own tool (blender_ext.py, inside bpy): download
the pinned wheels the manifest lists (every platform's), validate the manifest against
Blender's tag list, and build one zip per platform into build/ (``--split-platforms``: each
zip holds the pure-Python wheels and its platform's compiled ones). Prints each zip's path
and size.

Only an allow-list goes in: the files git tracks under volumina/ (as committed or edited,
never untracked ones: a stray render or a scratch script stays out; in a copy without git,
its Python, GLSL and manifest files) and the manifest's wheels, staged in a temporary
folder that the build reads.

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


def wheel_tags(filename: str) -> tuple[str, str, str, str, str]:
    """(name, version, python tag, abi tag, platform tags) of a wheel's file name."""
    parts = os.path.basename(filename)[:-len(".whl")].split("-")
    if len(parts) != 5:
        sys.exit(f"build: '{filename}' is not a wheel file name (name-version-python-abi-platform.whl)")
    return tuple(parts)


def fetch_wheels() -> None:
    """Download every wheel the manifest lists that wheels/ lacks, each for its own platform
    (pip's --platform, --abi and --python-version take a foreign platform's file)."""
    with open(os.path.join(PACKAGE, "blender_manifest.toml"), "rb") as f:
        wheels = tomllib.load(f)["wheels"]
    folder = os.path.join(PACKAGE, "wheels")
    os.makedirs(folder, exist_ok=True)
    missing = [w for w in wheels if not os.path.isfile(os.path.join(PACKAGE, w))]
    groups: dict = {}
    for w in missing:
        name, version, python, abi, platform = wheel_tags(w)
        groups.setdefault((python, abi, platform), []).append(f"{name.replace('_', '-')}=={version}")
    for (python, abi, platform), specs in groups.items():
        target = []
        if platform != "any":
            target = [f"--platform={p}" for p in platform.split(".")]
            target += ["--implementation=cp", f"--abi={abi}", f"--python-version={python[2]}.{python[3:]}"]
        subprocess.run([sys.executable, "-m", "pip", "download", "-q", "--disable-pip-version-check", "--no-deps",
                        "--only-binary=:all:", "-d", folder, *target, *specs], check=True)
    still = [w for w in wheels if not os.path.isfile(os.path.join(PACKAGE, w))]
    if still:
        sys.exit(f"build: pip did not produce {still}")


SOURCE_SUFFIXES = (".py", ".toml", ".glsl", ".js")   # what the extension is made of, outside git (.js: the
#                                                       model pages' inlined viewer, volumina/viewer)


def tracked_files() -> list[str]:
    """The extension's files git tracks (paths relative to volumina/); in a copy without
    git (a release tarball, a copied folder), its source files by suffix instead: Python,
    GLSL and the manifest, never a stray render or a cache."""
    run = subprocess.run(["git", "-C", ROOT, "ls-files", "-z", "--", "volumina"], capture_output=True)
    if run.returncode == 0:
        names = [n for n in run.stdout.decode().split("\0") if n]
        if not names:
            sys.exit("build: git lists no files under volumina/; add them (git add volumina) and build again")
        return [os.path.relpath(n, "volumina") for n in names if os.path.isfile(os.path.join(ROOT, n))]
    found = []
    for folder, dirs, files in os.walk(PACKAGE):
        dirs[:] = sorted(d for d in dirs if d not in ("__pycache__", "wheels") and not d.startswith("."))
        found += [os.path.relpath(os.path.join(folder, f), PACKAGE)
                  for f in sorted(files) if f.endswith(SOURCE_SUFFIXES)]
    return found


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
        subprocess.run([sys.executable, tool, "build", "--split-platforms", "--source-dir", source,
                        "--output-dir", args.output_dir, "--valid-tags", tags], check=True)
    with open(os.path.join(PACKAGE, "blender_manifest.toml"), "rb") as f:
        manifest = tomllib.load(f)
    zips = [os.path.join(args.output_dir, f"{manifest['id']}-{manifest['version']}-{p.replace('-', '_')}.zip")
            for p in manifest["platforms"]]
    for z in zips:
        if not os.path.isfile(z):
            sys.exit(f"build: Blender's builder did not write {z}")
        print(f"build: {os.path.basename(z)} {os.path.getsize(z) / 2**20:.1f} MiB", file=sys.stderr)
        print(z)
    return 0


if __name__ == "__main__":
    sys.exit(main())
