"""The batch runner (volumina_batch) on a LocalCluster of 2 worker processes, as a user runs
it: its outputs are those of each command run alone (pixels, report, frames), a worker
killed mid-task is replaced and its task retried (every output whole, no temporary left,
no Blender left behind), bad jobs are reported while the others go on, and a rerun skips
everything done. The jobs file is read and checked with the command line's own parser."""
import json
import os
import signal
import subprocess
import sys
import time

import bpy
import numpy as np
import psutil
import pytest
from helpers.cli import cli_env, run_cli
from helpers.images import blender_pixels
from helpers.paths import ROOT

from volumina.core.errors import VoluminaError
from volumina_batch.jobs import RECORDS, read_jobs

BATCH = os.path.join(ROOT, "tools", "batch.py")
PHANTOM = "--sample phantom --phantom-size 40"
# the first two are long (seconds each even alone), so both workers are inside one when one is killed
LONG = [f"render --sample phantom --phantom-size 64 --engine cycles --size 192 --samples 2048 --out long{i}.png"
        for i in (1, 2)]
GOOD = [*LONG,
        f"render {PHANTOM} --engine volumina-gpu --size 64 --out gpu.png",
        f"render {PHANTOM} --engine cycles --size 64 --samples 8 --out cycles.png",
        f"render {PHANTOM} --engine volumina-gpu --size 64 --turntable 4 --out turn",
        f"render {PHANTOM} --engine cycles --size 64 --samples 4 --turntable 3 --out turn.mp4",
        "cardiac-report --phantom --json report.json"]
BAD = ["render --sample phantom --engine volumina-gpu --size 64 --tf missing.json --out bad.png",   # fails on a worker
       "render --engine nope --out nope.png"]                                                          # refused at once
PNGS = ["long1.png", "long2.png", "gpu.png", "cycles.png", *(f"turn/frame_{k:04d}.png" for k in range(1, 5))]


def batch(folder, *args, wait=True):
    cmd = [sys.executable, BATCH, "jobs.json", "--workers", "2", "--summary", "summary.json", *args]
    env = cli_env(folder / "cache")
    if wait:
        return subprocess.run(cmd, cwd=folder, capture_output=True, text=True, timeout=600, env=env)
    return subprocess.Popen(cmd, cwd=folder, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=env)


def blender_processes(root=None):
    procs = root.children(recursive=True) if root else psutil.process_iter()
    out = []
    for p in procs:
        try:
            if "volumina_batch.blender_process" in " ".join(p.cmdline()):
                out.append(p)
        except psutil.Error:
            pass
    return out


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    """The batch run once with one worker killed mid-task, the same commands run alone, and
    the batch run again."""
    folder = tmp_path_factory.mktemp("batch")
    (folder / "jobs.json").write_text(json.dumps(GOOD + BAD))
    proc = batch(folder, wait=False)
    lines = []
    for line in proc.stderr:
        lines.append(line)
        if " on 2 workers" in line:
            break
    time.sleep(2.0)             # both workers are inside their long render
    victims = blender_processes(psutil.Process(proc.pid))
    assert len(victims) == 2, lines
    killed = victims[0].parent()
    killed.send_signal(signal.SIGKILL)
    lines += proc.stderr.readlines()
    code = proc.wait(timeout=600)
    summary = json.loads((folder / "summary.json").read_text())
    leftovers = blender_processes()
    alone = folder / "alone"
    alone.mkdir()
    for command in GOOD:
        done = run_cli(*command.split(), cache=folder / "cache", cwd=alone)
        assert done.returncode == 0, done.stderr
    mtimes = {p: os.path.getmtime(folder / p) for p in PNGS}
    again = batch(folder)
    return dict(folder=folder, code=code, log="".join(lines), summary=summary, alone=alone, leftovers=leftovers,
                again=again, again_summary=json.loads((folder / "summary.json").read_text()), mtimes=mtimes)


def test_every_good_job_is_done_and_bad_ones_are_reported(ran):
    jobs = ran["summary"]["jobs"]
    assert [j["command"] for j in jobs] == GOOD + BAD
    assert [j["status"] for j in jobs] == ["done"] * len(GOOD) + ["failed"] * len(BAD), ran["log"]
    assert ran["code"] == 1                 # not every job succeeded
    assert "missing.json" in jobs[len(GOOD)]["error"] and jobs[len(GOOD)]["worker"]
    assert "invalid choice: 'nope'" in jobs[-1]["error"] and jobs[-1]["attempts"] == 0
    for j in jobs[:len(GOOD)]:
        assert j["seconds"] > 0 and j["worker"] and j["error"] is None
        assert os.path.isabs(j["output"])
    assert all(f"failed: {c}" in ran["log"] for c in BAD)


def test_a_killed_worker_has_its_task_retried_and_leaves_nothing_behind(ran):
    jobs = ran["summary"]["jobs"]
    assert max(j["attempts"] for j in jobs[:2]) == 2, ran["log"]      # the killed worker's long render
    assert all(1 <= j["attempts"] <= 2 for j in jobs[:len(GOOD)])    # (one queued on it counts a try too)
    assert "trying again" in ran["log"]
    assert not ran["leftovers"], "a Blender process outlived its worker"
    folder = ran["folder"]
    names = [n for n in os.listdir(folder) if n.startswith(".volumina-") and n != RECORDS]
    assert not names, f"temporaries left: {names}"
    assert not [n for n in os.listdir(folder / RECORDS) if n.endswith(".frames")]


def test_outputs_are_those_of_each_command_alone(ran):
    folder, alone = ran["folder"], ran["alone"]
    for name in PNGS:
        a, b = blender_pixels(bpy, folder / name), blender_pixels(bpy, alone / name)
        assert a.shape == b.shape and np.array_equal(a, b), name
    assert sorted(os.listdir(folder / "turn")) == sorted(os.listdir(alone / "turn"))
    assert json.loads((folder / "report.json").read_text()) == json.loads((alone / "report.json").read_text())
    for root in (folder, alone):
        clip = bpy.data.movieclips.load(str(root / "turn.mp4"))
        try:
            assert clip.frame_duration == 3 and tuple(clip.size) == (64, 64)
        finally:
            bpy.data.movieclips.remove(clip)


def test_a_rerun_skips_every_job_done(ran):
    again = ran["again_summary"]["jobs"]
    assert [j["status"] for j in again] == ["skipped"] * len(GOOD) + ["failed"] * len(BAD), ran["again"].stderr
    assert ran["again"].returncode == 1
    assert all(os.path.getmtime(ran["folder"] / p) == t for p, t in ran["mtimes"].items())


def test_jobs_are_checked_by_the_command_lines_parser(tmp_path):
    path = tmp_path / "jobs.json"
    path.write_text("render --out x.png")
    with pytest.raises(VoluminaError, match="not JSON"):
        read_jobs(str(path), str(tmp_path))
    path.write_text(json.dumps(["render --out a.png", ["render"], "demo", "cardiac-report --phantom",
                                "render --out a.png --size 32", "render --turntable 5 --out t.mp4",
                                "cardiac-figure --phantom --animate beat", "render --out 'b c.png"]))
    jobs = read_jobs(str(path), str(tmp_path))
    assert jobs[0].error is None and jobs[0].outputs == [str(tmp_path / "a.png")]
    assert "one string" in jobs[1].error
    assert "not a batch command" in jobs[2].error
    assert "--json" in jobs[3].error
    assert "job 1 writes too" in jobs[4].error
    assert (jobs[5].frames, jobs[5].video) == (5, True)
    assert "--only-frames" in jobs[5].frame_argv(3) and jobs[5].frame_argv(3)[-3].endswith(".frames")
    assert (jobs[6].frames, jobs[6].video) == (-1, False)
    assert "cannot split" in jobs[7].error


def test_a_job_key_follows_its_inputs(tmp_path):
    study = tmp_path / "s.npy"
    np.save(study, np.zeros((4, 4, 4), np.int16))
    (tmp_path / "jobs.json").write_text(json.dumps([f"render --input {study.name} --out a.png"]))
    first = read_jobs(str(tmp_path / "jobs.json"), str(tmp_path))[0].key
    assert read_jobs(str(tmp_path / "jobs.json"), str(tmp_path))[0].key == first
    np.save(study, np.ones((4, 4, 4), np.int16))
    os.utime(study, ns=(time.time_ns() + 10**9,) * 2)
    assert read_jobs(str(tmp_path / "jobs.json"), str(tmp_path))[0].key != first
