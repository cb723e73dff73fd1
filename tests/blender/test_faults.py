"""Faults a user or a machine brings while Volumina starts or writes: Ctrl-C at any moment of
start-up (before bpy is imported, while the add-on registers, while the study is read), a
cache entry's place taken by something that is not an entry, output paths over the file
system's limits, and a disk that fills during a render. Each ends in exit 130 or one line
with exit 2, and nothing half-written or lost."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers.bad_inputs import SMALL
from helpers.cli import cli_command, cli_env, run_cli

from volumina.core.io.mp4 import mp4_complete
from volumina.core.io.png import write_png

# A render that cannot finish in the test's time, so an interrupt always finds it running.
SLOW = ("render", "--engine", "cycles", "--size", 256, "--samples", 4096, "--sample", "phantom",
        "--phantom-size", 48)


@pytest.mark.parametrize("after", [0.25, 0.6, 1.0, 1.5, 2.5])
def test_ctrl_c_at_any_moment_of_start_up_exits_130_and_writes_nothing(tmp_path, after):
    """Start-up takes about 2 s here (Python, bpy, the add-on's registration, the study):
    the interrupt lands in each part in turn; whenever it lands, one line and exit 130."""
    out, cache = tmp_path / "never.png", tmp_path / "cache"
    proc = subprocess.Popen(cli_command(*SLOW, "--out", out), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=cli_env(cache))
    time.sleep(after)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-2000:]
    assert err.strip().splitlines() == ["volumina: cancelled"], err[-2000:]
    assert not out.exists() and not [n for n in os.listdir(tmp_path) if n.startswith(".")]
    if cache.exists():                  # an entry finished before the interrupt may stay, whole; no part of one
        assert not [n for n in os.listdir(cache) if n.startswith(".")]
        assert all((cache / n / "manifest.json").is_file() for n in os.listdir(cache) if n != "sources")


def _entry_of(tmp_path, args):
    cache = tmp_path / "cache"
    done = run_cli(*args, cache=cache)
    assert done.returncode == 0, done.stderr
    (entry,) = [cache / n for n in os.listdir(cache) if n != "sources"]
    return cache, entry


@pytest.mark.parametrize("squatter", ["file", "broken-symlink", "folder-without-manifest"])
def test_whatever_occupies_a_cache_entry_it_is_rebuilt(tmp_path, squatter):
    args = ("render", *SMALL, "--sample", "phantom", "--phantom-size", 24, "--out", tmp_path / "r.png")
    cache, entry = _entry_of(tmp_path, args)
    files = sorted(os.listdir(entry))
    for name in files:
        os.remove(entry / name)
    os.rmdir(entry)
    if squatter == "file":
        entry.write_bytes(b"not a cache entry")
    elif squatter == "broken-symlink":
        os.symlink(tmp_path / "nowhere", entry)
    else:
        entry.mkdir()
        (entry / "volume.vdb").write_bytes(b"\x00" * 64)
    for _ in range(2):                          # rebuilt once, then found warm
        done = run_cli(*args, cache=cache)
        assert done.returncode == 0, done.stderr
        assert entry.is_dir() and not entry.is_symlink() and sorted(os.listdir(entry)) == files


@pytest.mark.parametrize("limit", ["name", "path"])
def test_an_output_path_over_the_file_systems_limits_is_refused_before_rendering(tmp_path, limit):
    if limit == "name":
        out = tmp_path / ("n" * 300 + ".png")
        expect = "255"
    else:
        out = tmp_path.joinpath(*["d" * 200] * 22, "x.png")
        expect = "4096"
    start = time.time()
    done = run_cli("render", "--engine", "cycles", "--size", 32, "--samples", 1, "--sample", "phantom",
                   "--phantom-size", 24, "--out", out, cache=tmp_path / "cache")
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert expect in lines[0] and ".volumina-" not in lines[0]
    assert str(out)[-40:] in lines[0] and len(lines[0]) < 400          # the user's path, its end kept
    assert not (tmp_path / "cache").exists()                           # refused before reading a voxel
    assert time.time() - start < 60


def _fill_disk_child(limit: int, argv):
    """Run the command line with files limited to ``limit`` bytes (RLIMIT_FSIZE, what a full
    disk or a quota does to a write): SIGXFSZ ignored, so writes fail with EFBIG."""
    import resource
    code = ("import resource, signal, sys, runpy\n"
            "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
            f"resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))\n"
            "sys.argv = sys.argv[1:]\n"
            "runpy.run_path(sys.argv[0], run_name='__main__')\n")
    del resource
    return [sys.executable, "-c", code, *argv[1:]]


@pytest.mark.parametrize("engine", ["cycles", "eevee"])
def test_a_full_disk_never_loses_the_old_image(tmp_path, engine):
    """An image whose write runs out of space leaves the old one untouched and says so."""
    out, cache = tmp_path / "keep.png", tmp_path / "cache"
    args = ("render", "--engine", engine, "--size", 96, "--samples", 2, "--sample", "phantom", "--phantom-size", 24)
    first = run_cli(*args, "--out", out, cache=cache)          # warms the cache too: only the image is written
    assert first.returncode == 0, first.stderr
    old = out.read_bytes()
    os.remove(out)
    small = run_cli(*args, "--size", 32, "--out", out, cache=cache)   # a small image to keep ...
    assert small.returncode == 0, small.stderr
    before = out.read_bytes()
    limit = len(old) // 2                                      # ... and no room for the big one
    assert len(before) < limit
    done = subprocess.run(_fill_disk_child(limit, cli_command(*args, "--out", out)), capture_output=True,
                          text=True, env=cli_env(cache), timeout=600)
    # (Mesa's EGL, with no display here, prints its own lines whenever EEVEE starts: not Volumina's)
    lines = [x for x in done.stderr.strip().splitlines() if not x.startswith("EGL Error")]
    assert done.returncode == 2 and len(lines) == 1, done.stderr[-2000:]
    assert str(out) in lines[0] and ("large" in lines[0] or "full" in lines[0] or "space" in lines[0]), lines
    assert out.read_bytes() == before
    assert not [n for n in os.listdir(tmp_path) if n.startswith(".")]


def _noise_frames(folder, n, size=96, seed=0):
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    for k in range(1, n + 1):
        write_png(str(folder / f"frame_{k:04d}.png"), rng.random((size, size, 3)).astype(np.float32))
    return folder


def test_a_full_disk_during_video_keeps_the_old_video_and_exits_2(tmp_path):
    """FFmpeg reports success over a full disk; the MP4 is checked whole (core/io/mp4.py)
    before it replaces the old one."""
    out = tmp_path / "clip.mp4"
    short = _noise_frames(tmp_path / "short", 3)
    done = run_cli("video", "--frames", short, "--out", out)
    assert done.returncode == 0, done.stderr
    before = out.read_bytes()
    assert mp4_complete(str(out), 3) and not mp4_complete(str(out), 4)
    (tmp_path / "cut.mp4").write_bytes(before[:len(before) * 2 // 3])
    assert not mp4_complete(str(tmp_path / "cut.mp4"))
    long = _noise_frames(tmp_path / "long", 40, seed=1)
    done = subprocess.run(_fill_disk_child(len(before) + 4096, cli_command("video", "--frames", long, "--out", out)),
                          capture_output=True, text=True, env=cli_env(), timeout=600)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1 and lines[0].startswith("volumina: error: "), done.stderr[-2000:]
    assert "clip.mp4" in lines[0] and ("incomplete" in lines[0] or "large" in lines[0] or "space" in lines[0])
    assert out.read_bytes() == before
    assert not [n for n in os.listdir(tmp_path) if n.startswith(".")]
