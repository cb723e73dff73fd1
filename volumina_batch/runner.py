"""``./volumina.sh batch JOBS [--workers N | --scheduler ADDRESS] [--retries K] [--summary OUT.json]``:
Volumina command lines run on a dask.distributed cluster (a LocalCluster of N worker
processes, or the scheduler at ADDRESS and its workers), one task per job or per frame.

What each task does is one Volumina command line in a worker's Blender (worker.py), so a
batch's outputs are the ones each command gives alone. Around that, the runner: skips jobs
done before with the same key (jobs.py), retries a task whose worker or Blender died up to
K times (a command that fails on its own is reported, not retried), puts split animations
together, shows progress, writes the summary and exits 0 only when every job succeeded
(1 when a job failed, 2 when the batch itself is wrong).

Paths in the jobs are relative to the folder the batch is run from; on several machines
that folder and the outputs must be the same on all of them (a shared file system).
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field

import dask
from distributed import Client, LocalCluster, as_completed

from volumina.core.errors import VoluminaError, as_user_error
from volumina.core.io.atomic import check_path_limits, remove_stale_writes, shown_path, write_atomically

from .jobs import Job, done_before, move_frames, read_jobs, record_done, remove_frames
from .worker import BlenderProcess, run_command


@dataclass
class Task:
    job: Job
    argv: list
    frame: int = 0              # the frame it renders (from 1); 0 for a whole job or a video
    attempt: int = 1

    @property
    def name(self) -> str:
        what = f"frame-{self.frame}" if self.frame else ("video" if self.argv[0] == "video" else "run")
        return f"volumina-job{self.job.index + 1}-{what}-try{self.attempt}"


@dataclass
class JobState:
    job: Job
    status: str = "pending"     # pending, running, done, skipped, failed
    seconds: float = 0.0
    workers: list = field(default_factory=list)
    attempts: int = 0
    error: str | None = None
    frames_left: set = field(default_factory=set)
    fps: int = 0

    def summary(self) -> dict:
        return {"command": self.job.command, "output": self.job.output, "status": self.status,
                "seconds": round(self.seconds, 3), "worker": ", ".join(self.workers) or None,
                "attempts": self.attempts, "error": self.error}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as the command line's own
        raise VoluminaError(f"{self.prog}: {message} (see --help)")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="volumina batch", description="Run Volumina command lines on a dask cluster")
    p.add_argument("jobs", metavar="JOBS", help="JSON file: a list of command lines, each as typed after "
                   "./volumina.sh (render, figure, cardiac-figure, cardiac-report, assess, stability, video)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N", help="worker processes on this machine (default: one "
                       "per CPU core)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="a running dask scheduler (tcp://host:8786) "
                       "whose workers have Volumina set up")
    p.add_argument("--retries", type=int, default=2, metavar="K", help="tries after the first for a task whose "
                   "worker or Blender died (default 2)")
    p.add_argument("--summary", metavar="OUT.json", help="write one entry per job: command, output, status, "
                   "seconds, worker, attempts, error")
    return p


class Progress:
    """A bar over tasks on a terminal; one line per finished task otherwise."""

    def __init__(self, stream=sys.stderr):
        self.stream, self.tty = stream, stream.isatty()
        self.total = self.finished = self.failed = 0

    def line(self, text: str) -> None:
        if self.tty:
            self.stream.write("\r\033[K")
        self.stream.write(f"volumina: {text}\n")
        self.draw()

    def draw(self) -> None:
        if self.tty and self.total:
            n = 30 * self.finished // self.total
            failed = f", {self.failed} failed" if self.failed else ""
            self.stream.write(f"\rvolumina: [{'#' * n}{'.' * (30 - n)}] {self.finished}/{self.total} tasks{failed}")
        self.stream.flush()

    def done(self, text: str) -> None:
        self.finished += 1
        if self.tty:
            self.draw()
        else:
            self.line(f"[{self.finished}/{self.total}] {text}")

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


class Batch:
    def __init__(self, client, jobs: list[Job], retries: int, cwd: str, progress: Progress):
        self.client, self.retries, self.cwd, self.progress = client, retries, cwd, progress
        self.states = [JobState(j) for j in jobs]
        self.queue = as_completed()
        self.futures: dict = {}

    def submit(self, task: Task) -> None:
        state = self.states[task.job.index]
        state.status, state.attempts = "running", max(state.attempts, task.attempt)
        future = self.client.submit(run_command, task.argv, self.cwd, key=task.name, pure=False)
        self.futures[future] = task
        self.queue.add(future)
        if task.attempt == 1:
            self.progress.total += 1
            self.progress.draw()

    def start(self) -> None:
        for state in self.states:
            job = state.job
            if job.error is not None:
                self.fail(state, job.error)
            elif done_before(job):
                state.status = "skipped"
                self.progress.line(f"job {job.index + 1} done before, skipped: {job.command}")
            elif job.frames == 0:
                self.submit(Task(job, job.argv))
            elif job.frames > 0:
                self.submit_frames(state, range(1, job.frames + 1))
            else:                           # frames known once the first renders
                self.submit_frames(state, [1])

    def submit_frames(self, state: JobState, frames) -> None:
        frames = list(frames)
        state.frames_left.update(frames)
        # the frame folder's parent (the batch's records beside the output): the renders make
        # only the frame folder itself, as every command makes no folder but its own output's
        os.makedirs(os.path.dirname(state.job.frame_folder), exist_ok=True)
        for k in frames:
            if state.job.frame_done(k):     # rendered by an interrupted run of the same job
                state.frames_left.discard(k)
            else:
                self.submit(Task(state.job, state.job.frame_argv(k), k))
        if not state.frames_left and state.status != "failed":
            self.assemble(state)

    def run(self) -> list[JobState]:
        self.start()
        for future in self.queue:
            task = self.futures.pop(future)
            state = self.states[task.job.index]
            try:
                reply = future.result()
            except Exception as err:        # the worker or its Blender died, or the cluster lost it
                if task.attempt <= self.retries:
                    self.progress.line(f"job {task.job.index + 1}: {_short(err)}; trying again")
                    self.submit(Task(task.job, task.argv, task.frame, task.attempt + 1))
                    continue
                reply = {"code": 1, "error": f"gave up after {task.attempt} tries: {_short(err)}"}
            self.finished(state, task, reply)
        return self.states

    def finished(self, state: JobState, task: Task, reply: dict) -> None:
        state.seconds += reply.get("seconds", 0.0)
        if reply.get("worker") and reply["worker"] not in state.workers:
            state.workers.append(reply["worker"])
        if state.status == "failed":
            self.progress.done(f"job {state.job.index + 1} ({task.name}): its job failed already")
            return
        if reply.get("code") != 0:
            self.progress.failed += 1
            self.progress.done(f"job {state.job.index + 1} failed")
            self.fail(state, reply.get("error") or f"exit status {reply.get('code')}")
            return
        self.progress.done(f"job {state.job.index + 1} {task.name.split('-', 2)[2].rsplit('-try', 1)[0]} "
                           f"({reply.get('seconds', 0):.1f} s on {reply.get('worker')})")
        job = state.job
        if task.frame:
            state.fps = reply.get("fps") or state.fps
            state.frames_left.discard(task.frame)
            if job.frames < 0 and task.frame == 1:      # now the animation's length is known
                job.frames = int(reply.get("frames") or 1)
                self.submit_frames(state, range(2, job.frames + 1))
            elif not state.frames_left:
                self.assemble(state)
            return
        if task.argv[0] == "video" and job.frames:
            remove_frames(job)
        record_done(job)
        state.status = "done"

    def assemble(self, state: JobState) -> None:
        """All frames of an animation are in: into the video, or moved into the folder."""
        job = state.job
        if job.video:
            self.submit(Task(job, job.video_argv(state.fps or 24)))
            return
        move_frames(job)
        record_done(job)
        state.status = "done"

    def fail(self, state: JobState, error: str) -> None:
        state.status, state.error = "failed", error
        self.progress.line(f"job {state.job.index + 1} failed: {state.job.command}: {error}")


def _short(err: BaseException) -> str:
    text = " ".join(str(err).split()) or type(err).__name__
    return text if len(text) <= 300 else text[:297] + "..."


def cluster(args):
    """A client of the scheduler asked for, or of a LocalCluster on this machine."""
    # A dead worker's task comes back to the runner at once (it retries and counts tries),
    # and a worker takes one task at a time (its Blender runs one command at a time).
    dask.config.set({"distributed.scheduler.allowed-failures": 0,
                     "distributed.scheduler.worker-saturation": 1.0})
    if args.scheduler:
        return Client(args.scheduler, timeout="30s"), None
    n = args.workers or os.cpu_count() or 1
    os.environ["DASK_LOGGING__DISTRIBUTED"] = "error"   # (the worker processes read it as they start)
    local = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                         memory_limit=0, silence_logs=logging.ERROR)
    return Client(local), local


def check_summary_place(path: str) -> str:
    """The summary's path, its folder made and tried with a temporary file (one line when the
    place cannot be written: /proc, a read-only folder, a name over the file system's limit)."""
    path = check_path_limits(os.path.abspath(path))
    folder = os.path.dirname(path)
    try:
        os.makedirs(folder, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass                 # (a file made and removed: the place takes writes)
    except OSError as err:
        raise VoluminaError(f"cannot write the summary '{shown_path(path)}': {err.strerror or err}; choose a place "
                            "you may write to") from err
    return path


def run_batch(argv) -> int:
    args = build_parser().parse_args(argv)
    if args.retries < 0:
        raise VoluminaError("--retries takes a whole number from 0")
    if args.workers is not None and args.workers < 1:
        raise VoluminaError("--workers takes a whole number from 1")
    if args.summary and not args.summary.lower().endswith(".json"):
        raise VoluminaError("--summary writes a .json file")
    if args.summary:
        check_summary_place(args.summary)        # before any job runs: a batch's results are never lost
    cwd = os.getcwd()
    jobs = read_jobs(args.jobs, cwd)
    t = time.time()
    client, local = cluster(args)
    progress = Progress()
    try:
        client.register_plugin(BlenderProcess())
        workers = len(client.scheduler_info()["workers"])
        progress.line(f"batch of {len(jobs)} jobs on {workers} workers")
        states = Batch(client, jobs, args.retries, cwd, progress).run()
    finally:
        progress.close()
        client.close()
        if local is not None:
            local.close()
    for folder in {os.path.dirname(p) for s in states for p in s.job.outputs}:
        remove_stale_writes(folder)             # a killed worker's temporaries (its retry wrote the file)
    counts = {k: sum(s.status == k for s in states) for k in ("done", "skipped", "failed")}
    print(f"volumina: batch of {len(jobs)} jobs in {time.time() - t:.1f} s: {counts['done']} done, "
          f"{counts['skipped']} skipped, {counts['failed']} failed", file=sys.stderr, flush=True)
    if args.summary:
        doc = {"jobs": [s.summary() for s in states]}

        def write(tmp):
            with open(tmp, "w") as f:
                json.dump(doc, f, indent=1)
        write_atomically(os.path.abspath(args.summary), write, ".json")
    return 1 if counts["failed"] else 0


def main(argv=None) -> int:
    try:
        return run_batch(sys.argv[1:] if argv is None else argv)
    except SystemExit as done:  # --help
        return int(done.code or 0)
    except (VoluminaError, OSError) as err:
        print(f"volumina: error: {as_user_error(err)}", file=sys.stderr, flush=True)
        return 2
    except KeyboardInterrupt:
        print("volumina: batch cancelled", file=sys.stderr, flush=True)
        return 130
