"""Packaging: the manifest passes Blender's validator, the build bundles the wheels, and the
zip installs, imports a study and disables twice in a fresh Blender."""
import os
import subprocess
import sys
import zipfile

import pytest
from helpers.paths import ROOT

from volumina.core.io import ct_head_phantom, write_nifti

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
    assert len(zips) == 1
    return zips[0]


def test_zip_holds_the_extension_and_its_wheels(built_zip):
    names = zipfile.ZipFile(built_zip).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert "core/vdb.py" in names and "operators/import_study.py" in names
    wheels = {n.split("/")[-1].split("-")[0] for n in names if n.endswith(".whl")}
    assert wheels >= {"colour_science", "trimesh", "pydicom", "nibabel", "pynrrd"}
    assert not any(n.startswith(("tests/", ".venv/", "bench/", "tools/", "wheels/README")) for n in names)
    assert not any(n.endswith((".pyc", ".sh", "README.md", "pyproject.toml")) for n in names)
    assert os.path.basename(STRAY) not in {os.path.basename(n) for n in names}     # only tracked files


def test_installs_imports_and_disables_twice(built_zip, tmp_path):
    study = tmp_path / "head.nii.gz"
    write_nifti(ct_head_phantom(24), str(study))
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(tmp_path / "user")}
    env.pop("VOLUMINA_CACHE", None)  # the installed extension must use its user directory
    run = subprocess.run([sys.executable, os.path.join(ROOT, "tests", "helpers", "install_check.py"),
                          built_zip, str(study)], capture_output=True, text=True, timeout=600,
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
