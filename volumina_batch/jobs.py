"""A batch's jobs: Volumina command lines read from a JSON file, checked with the command
line's own parser (so a batch accepts exactly what ``./volumina.sh`` accepts), keyed by what
they depend on, and split into tasks: one per job, or one per frame for a turntable or an
animation, whose frames are then put together by the ``video`` command (an .mp4) or moved
into the job's folder.

A job's key is a hash of its arguments, the folder it is run from, Volumina's version and
the size and modification time of every input file it names: a job whose outputs all exist
with a record of the same key (``.volumina-jobs/`` beside its main output) is done already
and skipped. Frames are rendered into a folder named for the key, so an interrupted batch
keeps the frames it finished and a changed job never reuses another's.
"""
from __future__ import annotations

import hashlib
import json
import os
import shlex
import shutil
import tomllib
from dataclasses import dataclass, field

from volumina.commands import build_parser
from volumina.core.errors import VoluminaError
from volumina.core.io.atomic import write_atomically
from volumina.services.video import frame_name

BATCH_COMMANDS = ("render", "figure", "cardiac-figure", "cardiac-report", "assess", "stability", "video")
RECORDS = ".volumina-jobs"     # beside a job's main output: its key record and its frames while rendering
# arguments that name files a job reads (their size and time go into its key)
INPUT_ARGS = ("input", "labels", "label_names", "tf", "mesh", "sunnybrook", "contours", "frames")


def volumina_version() -> str:
    with open(os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "volumina",
                           "blender_manifest.toml"), "rb") as f:
        return tomllib.load(f)["version"]


@dataclass
class Job:
    """One command line of the batch, checked."""
    index: int                  # from 0, in the order given
    command: str                # as given
    argv: list = field(default_factory=list)
    outputs: list = field(default_factory=list)   # absolute paths it writes, the main one first
    key: str = ""
    frames: int = 0             # 0: one task; N: an animation of N frames; -1: of frames known once one renders
    video: bool = False         # the frames become an .mp4 (else they are moved into the output folder)
    error: str | None = None    # a bad job: why; it is reported and not run

    @property
    def output(self) -> str | None:
        return self.outputs[0] if self.outputs else None

    @property
    def frame_folder(self) -> str:
        """Where this job's frames are rendered before they are put together."""
        return os.path.join(os.path.dirname(self.output), RECORDS,
                            f"{os.path.basename(self.output)}.{self.key[:16]}.frames")

    def frame_argv(self, k: int) -> list:
        """The command line that renders frame ``k`` (from 1) alone into the frame folder
        (the last --out or --animate given wins in argparse)."""
        flag = "--animate" if self.argv[0] == "cardiac-figure" else "--out"
        return [*self.argv, flag, self.frame_folder, "--only-frames", str(k)]

    def frame_done(self, k: int) -> bool:
        return os.path.isfile(os.path.join(self.frame_folder, frame_name(k)))

    def video_argv(self, fps: int) -> list:
        return ["video", "--frames", self.frame_folder, "--fps", str(fps), "--out", self.output]


def read_jobs(path: str, cwd: str | None = None) -> list[Job]:
    """The jobs of the JSON file ``path`` (a list of command-line strings), each checked;
    a job that cannot run carries its error. Raises VoluminaError when the file itself is
    not a list of strings."""
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except OSError as err:
        raise VoluminaError(f"cannot read the jobs file '{path}': {err.strerror}") from err
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise VoluminaError(f"the jobs file '{path}' is not JSON ({err}); it holds a list of command lines, "
                            'e.g. ["render --sample ct-head --out head.png"]') from err
    if not isinstance(doc, list) or not doc:
        raise VoluminaError(f"the jobs file '{path}' must hold a non-empty list of command lines (strings)")
    cwd = os.path.abspath(cwd or os.getcwd())
    jobs = [check_job(i, entry, cwd) for i, entry in enumerate(doc)]
    writers: dict = {}
    for job in jobs:
        for out in job.outputs if job.error is None else []:
            if out in writers:
                job.error = f"it writes '{out}', which job {writers[out] + 1} writes too; give each job its own output"
            writers.setdefault(out, job.index)
    return jobs


def check_job(index: int, entry, cwd: str) -> Job:
    job = Job(index, entry if isinstance(entry, str) else json.dumps(entry))
    try:
        if not isinstance(entry, str):
            raise VoluminaError("a job is a command line as typed after ./volumina.sh, in one string")
        try:
            job.argv = shlex.split(entry)
        except ValueError as err:
            raise VoluminaError(f"cannot split the command line: {err}") from err
        if not job.argv or job.argv[0] not in BATCH_COMMANDS:
            raise VoluminaError(f"'{job.argv[0] if job.argv else ''}' is not a batch command; a job is one of "
                                f"{', '.join(BATCH_COMMANDS)}")
        if "--debug" in job.argv:
            job.argv.remove("--debug")
        args = build_parser().parse_args(job.argv)
        job.outputs = [os.path.normpath(os.path.join(cwd, p)) for p in _outputs(args)]
        job.frames, job.video = _animation(args, job.output)
        job.key = job_key(job.argv, cwd, [getattr(args, a, None) for a in INPUT_ARGS])
    except VoluminaError as err:
        job.error = str(err)
    except SystemExit:          # --help
        job.error = "--help is not a job"
    return job


def _outputs(args) -> list:
    c = args.command
    if c == "cardiac-report":
        if not args.json:
            raise VoluminaError("cardiac-report in a batch needs --json FILE (its table would go nowhere)")
        return [args.json]
    if c == "cardiac-figure":
        return [p for p in (args.animate or args.out, args.report, args.export_mesh) if p]
    if c in ("assess", "stability"):
        return [p for p in (args.out, args.json) if p]
    return [args.out]


def _animation(args, output: str) -> tuple[int, bool]:
    """(frames, video) of a job split into frames, (0, False) for one task."""
    if args.command == "render" and args.turntable and not args.only_frames:
        return args.turntable, output.lower().endswith(".mp4")
    if args.command == "cardiac-figure" and args.animate and not args.only_frames:
        return -1, output.lower().endswith(".mp4")
    return 0, False


def job_key(argv, cwd: str, inputs) -> str:
    h = hashlib.sha256(json.dumps({"argv": list(argv), "cwd": cwd, "volumina": volumina_version()}).encode())
    for path in inputs:
        if path:
            h.update(_identity(os.path.join(cwd, path)).encode())
    return h.hexdigest()


def _identity(path: str) -> str:
    """A file's (or a folder's files') sizes and modification times."""
    if os.path.isdir(path):
        parts = []
        for folder, dirs, files in os.walk(path):
            dirs.sort()
            for f in sorted(files):
                parts.append(_identity(os.path.join(folder, f)))
        return "\n".join(parts)
    try:
        st = os.stat(path)
    except OSError:
        return f"{path} missing"
    return f"{path} {st.st_size} {st.st_mtime_ns}"


def _record_path(output: str) -> str:
    return os.path.join(os.path.dirname(output), RECORDS, os.path.basename(output) + ".json")


def done_before(job: Job) -> bool:
    """Whether every output of ``job`` exists, written by a job with its key."""
    try:
        with open(_record_path(job.output)) as f:
            record = json.load(f)
    except (OSError, ValueError):
        return False
    return record.get("key") == job.key and all(os.path.exists(p) for p in job.outputs)


def record_done(job: Job) -> None:
    """Say that ``job``'s outputs are complete (after they are all in place)."""
    path = _record_path(job.output)
    doc = {"key": job.key, "command": job.command, "outputs": job.outputs}

    def write(tmp):
        with open(tmp, "w") as f:
            json.dump(doc, f, indent=1)
    write_atomically(path, write, ".json")


def move_frames(job: Job) -> None:
    """A folder job's frames from its frame folder into its output folder (each move whole),
    then the frame folder goes."""
    os.makedirs(job.output, exist_ok=True)
    for name in sorted(os.listdir(job.frame_folder)):
        if name.startswith("frame_") and name.endswith(".png"):
            os.replace(os.path.join(job.frame_folder, name), os.path.join(job.output, name))
    remove_frames(job)


def remove_frames(job: Job) -> None:
    shutil.rmtree(job.frame_folder, ignore_errors=True)
