"""Packaging: the manifest passes Blender's validator, the build writes one zip per platform
with the pure-Python wheels and that platform's compiled ones, and this platform's zip
installs, imports a study (a JPEG-compressed DICOM series: its decoders are compiled wheels)
and disables twice in a fresh Blender."""
import os
import platform
import subprocess
import sys
import tomllib
import zipfile

import pytest
from helpers.compressed_dicom import write_series_compressed
from helpers.paths import ROOT

from volumina.core.io import ct_head_phantom

STRAY = os.path.join(ROOT, "volumina", "stray_render_for_the_build_test.png")


@pytest.fixture(scope="module")
def built_zip(tmp_path_factory):
    """The zip, built while an untracked file sits inside the package (it must stay out)."""
    out = tmp_path_factory.mktemp("build")
    with open(STRAY, "wb") as f:
        f.write(b"not part of the extension")
    try:
        run = subprocess.run([sys.executable, os.path.join(ROOT, "tools", "build_extension.py"),
                              "--output-dir", str(out)], capture_output=True, text=True, timeout=600)
    finally:
        os.remove(STRAY)
    assert run.returncode == 0, run.stdout + run.stderr
    zips = [line for line in run.stdout.splitlines() if line.endswith(".zip") and os.path.isfile(line)]
    return {z.rsplit("-", 1)[1][:-len(".zip")].replace("_", "-"): z for z in zips}


def _manifest():
    with open(os.path.join(ROOT, "volumina", "blender_manifest.toml"), "rb") as f:
        return tomllib.load(f)


PLATFORM_TAGS = {"linux-x64": "manylinux", "macos-arm64": "macosx_", "macos-x64": "macosx_", "windows-x64": "win_amd64"}


def test_one_zip_per_platform_with_its_own_wheels(built_zip):
    manifest = _manifest()
    assert sorted(built_zip) == sorted(manifest["platforms"]) == sorted(PLATFORM_TAGS)
    compiled = {"pylibjpeg_libjpeg", "pylibjpeg_openjpeg", "pillow", "numcodecs", "google_crc32c", "pyyaml", "h5py"}
    for plat, path in built_zip.items():
        names = zipfile.ZipFile(path).namelist()
        assert "blender_manifest.toml" in names and "__init__.py" in names
        assert "core/vdb.py" in names and "operators/import_study.py" in names
        wheels = [n.split("/")[-1] for n in names if n.endswith(".whl")]
        packages = {w.split("-")[0] for w in wheels}
        assert packages >= {"colour_science", "trimesh", "pydicom", "nibabel", "pynrrd", "pylibjpeg", "tifffile",
                            "mrcfile", "zarr"} | compiled, (plat, packages)
        for w in wheels:                 # each compiled wheel is this platform's and CPython 3.13's
            tags = w[:-len(".whl")].split("-")
            if tags[-1] != "any":
                assert tags[2] == "cp313" and PLATFORM_TAGS[plat] in tags[-1], (plat, w)
                assert ("arm64" in tags[-1]) == plat.endswith("arm64"), (plat, w)
        assert len([w for w in wheels if w.split("-")[0] in compiled]) == len(compiled), (plat, wheels)
        generated = zipfile.ZipFile(path).read("blender_manifest.toml").decode()
        assert f'platforms = ["{plat}"]' in generated
        assert not any(n.startswith(("tests/", ".venv/", "bench/", "tools/", "wheels/README")) for n in names)
        assert not any(n.endswith((".pyc", ".sh", "README.md", "pyproject.toml")) for n in names)
        assert os.path.basename(STRAY) not in {os.path.basename(n) for n in names}     # only tracked files


def _this_platform() -> str:
    machine = {"x86_64": "x64", "amd64": "x64", "arm64": "arm64", "aarch64": "arm64"}[platform.machine().lower()]
    return {"linux": "linux", "darwin": "macos", "win32": "windows"}[sys.platform] + "-" + machine


def test_installs_imports_and_disables_twice(built_zip, tmp_path):
    study = tmp_path / "jpeg-lossless"
    write_series_compressed(ct_head_phantom(24), study)
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(tmp_path / "user")}
    env.pop("VOLUMINA_CACHE", None)  # the installed extension must use its user directory
    run = subprocess.run([sys.executable, os.path.join(ROOT, "tests", "helpers", "install_check.py"),
                          built_zip[_this_platform()], str(study)], capture_output=True, text=True, timeout=600,
                         env=env, cwd=str(tmp_path))
    out = run.stdout + run.stderr
    assert run.returncode == 0, out
    checks = [line for line in run.stdout.splitlines() if line.startswith("CHECK")]
    assert [c.split()[1] for c in checks] == ["import", "disabled", "import", "disabled"], out
    assert str(tmp_path / "user") in checks[0]
    assert "Traceback" not in out


def _pins(name):
    with open(os.path.join(ROOT, name)) as f:
        return [line.strip() for line in f if line.strip() and not line.startswith("#")]


def test_the_versions_tested_are_the_versions_claimed():
    """The manifest's blender_version_min is the bpy of the oldest environment the test suite
    runs in (./volumina.sh test --all-versions, .ci/run), whose other pins are
    requirements.txt's; this run's Blender is one of the two."""
    import tomllib

    import bpy
    with open(os.path.join(ROOT, "volumina", "blender_manifest.toml"), "rb") as f:
        minimum = tomllib.load(f)["blender_version_min"]
    oldest, newest = _pins(f"requirements-blender-{minimum}.txt"), _pins("requirements.txt")
    assert oldest[0] == f"bpy=={minimum}" and newest[0].startswith("bpy==")
    assert oldest[1:] == newest[1:]
    assert tuple(map(int, minimum.split("."))) <= tuple(bpy.app.version)
    assert ".".join(map(str, bpy.app.version)) in (minimum, newest[0][len("bpy=="):])
    with open(os.path.join(ROOT, ".ci", "run")) as f:
        assert "./volumina.sh test --all-versions" in f.read()


def test_a_copy_without_git_builds_from_its_source_files(tmp_path, monkeypatch):
    """Outside a git clone the allow-list is the package's source files: the same files git
    tracks, and a stray render beside them stays out."""
    import shutil
    sys.path.insert(0, os.path.join(ROOT, "tools"))
    import build_extension
    tracked = sorted(build_extension.tracked_files())
    copy = tmp_path / "volumina-copy"
    shutil.copytree(ROOT, copy, ignore=shutil.ignore_patterns(".git", ".venv*", "wheels", "__pycache__", "build"))
    (copy / "volumina" / "stray.png").write_bytes(b"not part of the extension")
    monkeypatch.setattr(build_extension, "ROOT", str(copy))
    monkeypatch.setattr(build_extension, "PACKAGE", str(copy / "volumina"))
    assert sorted(build_extension.tracked_files()) == tracked
