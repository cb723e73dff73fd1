"""OpenVDB output: grid names, voxel size and placement read back; sequences; atomicity;
the content-keyed cache."""
import errno
import os

import numpy as np
import pytest

from volumina.core import vdb
from volumina.core.errors import VoluminaError
from volumina.core.io import ct_head_phantom, write_npz
from volumina.core.io.atomic import write_atomically
from volumina.core.io.png import write_png
from volumina.core.volume import Volume


def oblique_volume():
    rng = np.random.default_rng(3)
    data = rng.integers(-1000, 2000, (6, 7, 9)).astype(np.int16)
    rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Volume(data=data, spacing=(2.5, 0.8, 0.6), origin=(10.0, -20.0, 30.0),
                  direction=rot, modality="CT", unit="HU")


def test_round_trip_names_voxel_size_and_placement(tmp_path, openvdb):
    vol = oblique_volume()
    path = vdb.write_study(vol, str(tmp_path))[0]
    back = vdb.read_grids(path)
    grids = back["grids"]
    assert set(grids) == {"value"}                        # one grid (the renderers derive the rest)
    lo, hi = vol.value_range()
    assert back["metadata"]["volumina_domain_min"] == lo == back["metadata"]["volumina_value_offset"]
    for g in grids.values():
        z0, y0, x0 = g["origin_index"]
        arr = g["array"]
        full = np.full(vol.shape, g["background"], np.float32)
        full[z0:z0 + arr.shape[0], y0:y0 + arr.shape[1], x0:x0 + arr.shape[2]] = arr
        expect = vol.data.astype(np.float32) - lo         # relative to the minimum: background 0,
        expect[expect < (hi - lo) * vdb.BACKGROUND_FRACTION] = 0.0   # within 1/2048 of the range of it too
        assert g["background"] == 0 and np.allclose(full, expect, atol=1e-5)
        assert g["voxel_size"] == pytest.approx((2.5, 0.8, 0.6))
        # Every voxel lands where the volume's own geometry puts it.
        for (z, y, x) in [(0, 0, 0), (5, 6, 8), (2, 3, 4)]:
            w = np.array(g["index_to_world"]((float(z), float(y), float(x))))
            assert np.allclose(w, (vol.index_to_world() @ [z, y, x, 1.0])[:3], atol=1e-4)


def test_label_grids_hold_their_masks_where_they_are(tmp_path, openvdb):
    """Masks are copied from their box of non-zero voxels: a small structure off-centre, a
    mask touching the grid's far corner and an empty one all read back voxel for voxel."""
    vol = oblique_volume()
    small = np.zeros(vol.shape, np.uint8)
    small[2:4, 1:3, 5:7] = 1
    corner = np.zeros(vol.shape, np.uint8)
    corner[-1, -1, -1] = corner[0, 3, 2] = 1
    vol.labels = {"lesion": small, "corner": corner, "none": np.zeros(vol.shape, np.uint8)}
    back = vdb.read_grids(vdb.write_study(vol, str(tmp_path))[0])
    names = vdb.label_grid_names(vol)
    for name, mask in vol.labels.items():
        g = back["grids"].get(names[name])
        full = np.zeros(vol.shape, np.float32)
        if g is not None and g["array"].size:
            z0, y0, x0 = g["origin_index"]
            arr = g["array"]
            full[z0:z0 + arr.shape[0], y0:y0 + arr.shape[1], x0:x0 + arr.shape[2]] = arr
        np.testing.assert_array_equal(full, mask.astype(np.float32), err_msg=name)
        if g is not None:
            w = np.array(g["index_to_world"]((2.0, 1.0, 5.0)))
            assert np.allclose(w, (vol.index_to_world() @ [2, 1, 5, 1.0])[:3], atol=1e-4)


def test_time_series_is_a_numbered_sequence(tmp_path, openvdb):
    frames = np.stack([np.full((4, 5, 6), t, np.float32) for t in range(3)])
    vol = Volume(data=frames, times=[0, 40, 80])
    paths = vdb.write_study(vol, str(tmp_path), stem="cine")
    assert [os.path.basename(p) for p in paths] == ["cine_0001.vdb", "cine_0002.vdb", "cine_0003.vdb"]
    last = vdb.read_grids(paths[2])["grids"]["value"]
    assert np.allclose(last["array"], 2.0)


def test_failed_write_leaves_nothing(tmp_path, openvdb):
    vol = oblique_volume()

    def explode(slab, out):
        raise RuntimeError("disk full")
    with pytest.raises(RuntimeError):
        vdb.write_grids(str(tmp_path / "x.vdb"), {"value": (vol.data, explode, 0.0)},
                        vdb.vdb_matrix(vol))
    assert os.listdir(tmp_path) == []


def test_cache_reuses_identical_content_and_separates_changes(tmp_path, openvdb):
    vol = ct_head_phantom(16)
    first = vdb.cached_study(vol, str(tmp_path))
    again = vdb.cached_study(ct_head_phantom(16), str(tmp_path))
    assert not first["cached"] and again["cached"] and again["files"] == first["files"]
    moved = ct_head_phantom(16)
    moved.origin = moved.origin + 1.0
    other = vdb.cached_study(moved, str(tmp_path))
    assert not other["cached"] and other["key"] != first["key"]
    assert sorted(os.listdir(tmp_path)) == sorted([first["key"], other["key"]])


def test_a_full_disk_is_one_error_naming_the_cache_and_leaves_nothing(tmp_path, openvdb, monkeypatch):
    real = vdb.write_study

    def fill_the_disk(volume, folder, **kw):
        real(volume, folder, **kw)                       # half-way: the files are there ...
        raise OSError(errno.ENOSPC, "No space left on device")   # ... when the disk fills

    monkeypatch.setattr(vdb, "write_study", fill_the_disk)
    cache = tmp_path / "cache"
    with pytest.raises(VoluminaError, match="disk is full.*VOLUMINA_CACHE"):
        vdb.cached_study(ct_head_phantom(16), str(cache))
    assert os.listdir(cache) == []


def test_cache_entries_are_verified_before_use(tmp_path, openvdb):
    cache = str(tmp_path)
    vol = ct_head_phantom(16)
    first = vdb.cached_study(vol, cache)
    path = first["files"][0]
    good = open(path, "rb").read()
    values = vdb.read_grids(path)["grids"]["value"]["array"]
    for damage in (good[: len(good) // 2], b"\0" * len(good)):    # truncated; overwritten in place
        with open(path, "wb") as f:
            f.write(damage)
        again = vdb.cached_study(vol, cache)
        assert not again["cached"] and os.path.getsize(path) == len(good)   # (each write has its own UUID)
        assert np.array_equal(vdb.read_grids(path)["grids"]["value"]["array"], values)
    assert vdb.cached_study(vol, cache)["cached"]


def test_a_cache_entry_that_cannot_be_removed_is_one_line_naming_it(tmp_path, openvdb, monkeypatch):
    """Something in an entry's place that cannot be removed (another user's, a read-only
    mount: root removes anything here, so the removal is made to fail)."""
    vol = ct_head_phantom(16)
    entry = vdb.cached_study(vol, str(tmp_path))["files"][0].rsplit(os.sep, 1)[0]
    vdb.discard_entry(entry)
    os.makedirs(entry)                                   # a folder without a manifest
    open(os.path.join(entry, "stray"), "w").close()

    def refuse(path, *args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied", path)
    monkeypatch.setattr(vdb.shutil, "rmtree", refuse)
    with pytest.raises(VoluminaError) as err:
        vdb.cached_study(vol, str(tmp_path))
    assert entry in str(err.value) and "VOLUMINA_CACHE" in str(err.value) and "Permission denied" in str(err.value)


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_written_files_get_the_users_umask_permissions(tmp_path, openvdb, umask):
    """.vdb, PNG, JSON and NPZ, all through write_atomically (mkstemp alone would make 0600)."""
    previous = os.umask(umask)
    try:
        vol = ct_head_phantom(8)
        files = [vdb.write_study(vol, str(tmp_path))[0], write_png(str(tmp_path / "a.png"), np.zeros((4, 4, 3))),
                 write_atomically(str(tmp_path / "a.json"), lambda p: open(p, "w").write("{}"))]
        write_npz(vol, str(tmp_path / "a.npz"))
        files.append(str(tmp_path / "a.npz"))
    finally:
        os.umask(previous)
    for f in files:
        assert os.stat(f).st_mode & 0o777 == 0o666 & ~umask, f
