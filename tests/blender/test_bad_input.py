"""Bad input and faults, through the command line as a user meets them: every case of the
corpora (tests/helpers/bad_inputs.py; bad_values.py: header fields as values, output paths
as typed; bad_inputs_round3.py: the newer readers, segmentations, contours, video frames),
one test each, ends with exit 2 and one line naming what is wrong,
no traceback, in bounded memory; bombs within the read limit are read in bounded memory;
a killed render or ingest leaves nothing half-written that lasts; the cache heals; Ctrl-C
cancels."""
import os
import pathlib
import signal
import subprocess
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from helpers.bad_inputs import SMALL, build, gzip_zeros, inv3_bomb, nifti_header
from helpers.bad_inputs_round3 import build as build_round3
from helpers.bad_values import build as build_values
from helpers.cli import cli_command, cli_env, run_cli, run_cli_peak

from volumina.core.io.atomic import STALE_SECONDS

PEAK_BOUND = 2 << 30          # bytes a decompression bomb may cost at most (Blender alone takes ~0.3 GiB)


CORPORA = {"first": build, "values": build_values, "round3": build_round3}
CASE_SECONDS = 120            # each case ends within this (a hang is a failure, not a wait)


def _case_names() -> list[tuple[str, str]]:
    """(corpus, case name) of every case, from corpora built in a throwaway folder (a second
    or two: their files are small) so that each case is a test of its own."""
    names = []
    with tempfile.TemporaryDirectory() as tmp:
        for corpus, make in CORPORA.items():
            folder = pathlib.Path(tmp) / corpus
            folder.mkdir()
            names += [(corpus, case.name) for case in make(folder)]
    return names


CASES = _case_names()


@pytest.fixture(scope="module")
def corpus_results(request, tmp_path_factory):
    """The corpora built once, and the cases this session selected run two at a time:
    {(corpus, name): (case, completed process, peak resident bytes)}."""
    selected = {tuple(item.callspec.params[k] for k in ("corpus", "name")) for item in request.session.items
                if getattr(item, "originalname", "") == "test_a_bad_input_is_one_clear_line"}
    tmp = tmp_path_factory.mktemp("corpora")
    cases = []
    for corpus, make in CORPORA.items():
        folder = tmp / corpus
        folder.mkdir()
        cases += [(corpus, case) for case in make(folder) if (corpus, case.name) in selected]

    def run(pair):
        corpus, case = pair
        try:
            done, peak = run_cli_peak(*case.args, env={"VOLUMINA_CACHE": str(tmp / "cache"), **case.env},
                                      timeout=CASE_SECONDS)
        except subprocess.TimeoutExpired:
            done, peak = None, 0
        return (corpus, case.name), (case, done, peak)

    with ThreadPoolExecutor(2) as pool:
        return dict(pool.map(run, cases))


@pytest.mark.parametrize("corpus, name", CASES, ids=[f"{c}/{n}" for c, n in CASES])
def test_a_bad_input_is_one_clear_line(corpus_results, corpus, name):
    """Each case of the corpora (tests/helpers/bad_inputs.py, bad_values.py,
    bad_inputs_round3.py): exit 2 and one line holding its phrase (the field and the file),
    or for valid input exit 0 with its note and, where it says so, its output where it was
    asked; within CASE_SECONDS and PEAK_BOUND."""
    case, done, peak = corpus_results[(corpus, name)]
    assert done is not None, f"{name}: still running after {CASE_SECONDS} s"
    lines = done.stderr.strip().splitlines()
    if case.exit:
        assert done.returncode == case.exit and len(lines) == 1 and lines[0].startswith("volumina: error: "), \
            (done.returncode, lines[-3:])
        assert case.expect.lower() in lines[0].lower(), lines[0]
    else:
        assert done.returncode == 0 and "Traceback" not in done.stderr, (done.returncode, lines[-3:])
        assert case.expect in done.stdout, done.stdout[-600:]
        assert case.writes is None or os.path.isfile(case.writes), case.writes
    assert peak <= PEAK_BOUND, f"{peak / 2**20:.0f} MiB"


@pytest.mark.parametrize("kind", ["nifti-float32", "inv3-int16"])
def test_a_bomb_within_the_read_limit_is_read_in_bounded_memory(tmp_path, kind):
    """640^3 voxels (at the default read limit) from a file of a few MB: read, downsampled
    to the budget and rendered, with the peak resident memory under 2 GiB."""
    n = 640
    if kind == "nifti-float32":
        path = tmp_path / "bomb.nii.gz"
        gzip_zeros(path, nifti_header((n, n, n), np.float32), n ** 3 * 4)
    else:
        path = tmp_path / "bomb.inv3"
        inv3_bomb(path, (n, n, n))
    assert path.stat().st_size < 8 << 20
    done, peak = run_cli_peak("render", *SMALL, "--input", path, "--out", tmp_path / "b.png",
                              cache=tmp_path / "cache")
    assert done.returncode == 0, done.stderr
    assert "downsampled from 640 x 640 x 640" in done.stdout
    assert peak < PEAK_BOUND, f"{peak / 2**30:.2f} GiB"


def _start(*args, cache):
    return subprocess.Popen(cli_command(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=cli_env(cache))


def _wait_for(predicate, proc, timeout=120):
    end = time.time() + timeout
    while time.time() < end and proc.poll() is None:
        if predicate():
            return True
        time.sleep(0.02)
    return False


def _hidden(folder):
    return [n for n in os.listdir(folder) if n.startswith(".")] if os.path.isdir(folder) else []


def test_a_killed_ingest_leaves_no_entry_and_its_remains_are_cleaned(tmp_path):
    cache = tmp_path / "cache"
    args = ("render", *SMALL, "--sample", "phantom", "--phantom-size", 256, "--out", tmp_path / "i.png")
    proc = _start(*args, cache=cache)
    assert _wait_for(lambda: _hidden(cache), proc), "the ingest never started writing its entry"
    proc.kill()
    proc.wait()
    partial = _hidden(cache)
    assert partial and not [n for n in os.listdir(cache) if not n.startswith(".")]   # no entry claims it
    old = time.time() - STALE_SECONDS - 60
    for name in partial:                       # a day later ...
        os.utime(cache / name, (old, old))
    done = run_cli(*args, cache=cache)
    assert done.returncode == 0, done.stderr
    assert not _hidden(cache) and len(os.listdir(cache)) == 1


def test_a_broken_cache_entry_is_rebuilt(tmp_path):
    cache = tmp_path / "cache"
    args = ("render", *SMALL, "--sample", "phantom", "--phantom-size", 24, "--out", tmp_path / "r.png")
    assert run_cli(*args, cache=cache).returncode == 0
    (entry,) = [cache / n for n in os.listdir(cache)]
    (vdb,) = [entry / n for n in os.listdir(entry) if n.endswith(".vdb")]
    size = vdb.stat().st_size
    for damage in ("truncate", "flip", "empty-manifest"):
        if damage == "truncate":
            vdb.write_bytes(vdb.read_bytes()[: size // 2])
        elif damage == "flip":                  # same size, so only reading it finds the damage
            data = bytearray(vdb.read_bytes())
            data[size // 3: size // 3 + 256] = bytes(256)
            data[:8] = b"\x00" * 8
            vdb.write_bytes(bytes(data))
        else:
            (entry / "manifest.json").write_text("")
        done = run_cli(*args, cache=cache)
        assert done.returncode == 0, f"{damage}: {done.stderr}"
        assert vdb.stat().st_size == size and (entry / "manifest.json").stat().st_size > 0, damage


def test_a_render_killed_while_writing_keeps_the_old_image(tmp_path):
    """Blender opens its target with O_TRUNC: Volumina renders beside it and renames, so a
    kill at any moment leaves the old image whole (and the next run removes the remains)."""
    out = tmp_path / "keep.png"
    first = run_cli("render", "--engine", "cycles", "--size", 32, "--samples", 1, "--sample", "phantom",
                    "--phantom-size", 24, "--out", out, cache=tmp_path / "cache")
    assert first.returncode == 0, first.stderr
    before = out.read_bytes()
    proc = _start("render", "--engine", "cycles", "--size", 256, "--samples", 4096, "--sample", "phantom",
                  "--phantom-size", 24, "--out", out, cache=tmp_path / "cache")
    assert _wait_for(lambda: len(_hidden(tmp_path)) > 0, proc)   # its temporary: Blender renders into it
    time.sleep(0.5)
    proc.kill()
    proc.wait()
    assert out.read_bytes() == before
    remains = _hidden(tmp_path)
    old = time.time() - STALE_SECONDS - 60
    for name in remains:
        os.utime(tmp_path / name, (old, old))
    again = run_cli("render", *SMALL, "--sample", "phantom", "--phantom-size", 24, "--out", out,
                    cache=tmp_path / "cache")
    assert again.returncode == 0 and not _hidden(tmp_path)


def test_ctrl_c_cancels_and_cleans_up(tmp_path):
    cache = tmp_path / "cache"
    proc = _start("render", *SMALL, "--sample", "phantom", "--phantom-size", 256, "--out", tmp_path / "c.png",
                  cache=cache)
    assert _wait_for(lambda: _hidden(cache), proc), "the ingest never started"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "volumina: cancelled" and "Traceback" not in err
    assert not os.path.exists(cache) or not os.listdir(cache)
    assert not (tmp_path / "c.png").exists()


def test_ctrl_c_stops_a_cycles_render_and_writes_nothing(tmp_path):
    """Cycles gets the interrupt in its Python callback and stops early; Blender would save
    the unfinished image as if all went well: Volumina exits 130 and keeps none of it."""
    out = tmp_path / "never.png"
    proc = _start("render", "--engine", "cycles", "--size", 256, "--samples", 4096, "--sample", "phantom",
                  "--phantom-size", 24, "--out", out, cache=tmp_path / "cache")
    assert _wait_for(lambda: _hidden(tmp_path), proc), "the render never started"
    time.sleep(1.0)
    start = time.time()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert time.time() - start < 30                 # (4096 samples would take minutes)
    assert "volumina: cancelled" in err and "Traceback" not in err
    assert not out.exists() and not _hidden(tmp_path)
