"""``cageloop batch INPUTS... --out DIR``: plan many objects, on Ray or on a
local process pool.

Each object gets ``DIR/ID.json``, the same document ``cageloop plan``
writes but without ``timings`` (:meth:`cageloop.Plan.to_json` with
``timings=False``), so the same inputs and options give byte-identical
files whatever ran them; the seconds are in ``DIR/summary.csv`` only. The
id is the file's stem and 8 hex digits of a hash of its absolute path
(``mug-1a2b3c4d``), or a bundled shape's name (``torus``). An object that
fails gets ``DIR/failed/ID.json`` (its error) and a ``failed`` row; it
never stops the others, and the next run tries it again. An object whose
plan is already in DIR, made from the same source with the same options,
is skipped and its row rebuilt from that file (``resume``).

Backends: Ray when it is importable (``pip install cageloop[ray]``),
started in this process on all cores, or a running cluster given by
``address``; otherwise a :class:`concurrent.futures.ProcessPoolExecutor`.
Either way each worker process imports cageloop once and plans one object
at a time with ``cores // workers`` Rust threads.
"""

from __future__ import annotations

import csv
import glob
import hashlib
import io
import json
import logging
import os
import re
import signal
import statistics
import sys
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

from ..core.errors import CageloopInputError, is_whole_number
from ..io.files import write_atomically, write_stdout
from ..planner.gripper import GRIPPER_MAP_HELP, Gripper, gripper_help
from ..planner.hands import load_gripper
from .interrupt import forget, on_interrupt, raising_keyboard_interrupt

# The planner (and trimesh, scipy) load when a batch runs, not when the CLI
# builds its parser: `cageloop --help` stays quick.

#: What a folder or a glob contributes: the files ``cageloop plan`` reads.
OBJECT_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".pcd", ".xyz", ".npy")
#: An INPUT with one of these suffixes is a list file: one object a line.
LIST_SUFFIXES = (".txt", ".lst")
BACKENDS = ("auto", "ray", "process")
SUMMARY = "summary.csv"
FAILED = "failed"
COLUMNS = ("id", "source", "status", "loops", "feasible_loops", "best_length_m", "best_stable",
           "best_feasible", "seconds", "message")
MAX_WORKERS = 1024
#: Ray's object store only carries plan documents (well under 1 MB each):
#: a small one keeps a local start cheap on CI machines with little /dev/shm.
OBJECT_STORE_BYTES = 200 * 1024**2
#: Rewrite summary.csv at most this often (seconds) while the batch runs,
#: so that a long batch's progress is on disk without O(n²) writing.
SUMMARY_EVERY = 2.0


@dataclass(frozen=True)
class BatchOptions:
    """Options of :func:`run_batch`.

    gripper, size, resolution, base_points, seed, max_loops, up
        Passed to :func:`cageloop.plan` for every object (size in metres).
    gripper_map : str, optional
        The mapping of an MJCF or URDF ``gripper``
        (:func:`cageloop.planner.hands.load_gripper`).
    address : str, optional
        None: plan on this machine (Ray started here when importable, else
        a process pool). ``"auto"``, ``"ray://HOST:PORT"`` or ``"HOST:PORT"``:
        a running Ray cluster, whose workers must see the input files
        at the same paths.
    workers : int, optional
        Worker processes (None: every core here, or every CPU of the cluster).
    resume : bool
        Skip objects whose plan is already in the output folder.
    backend : {"auto", "ray", "process"}
        ``"auto"``: Ray if importable, else the process pool; ``"ray"``
        requires Ray; ``"process"``: the process pool even when Ray is there.
    """

    gripper: str = "bh8-282"
    size: float | None = None
    resolution: int = 50
    base_points: int = 500
    seed: int = 0
    max_loops: int = 10
    address: str | None = None
    workers: int | None = None
    resume: bool = True
    backend: str = "auto"
    up: str = "auto"
    gripper_map: str | None = None

    def plan_options(self) -> PlanOptions:
        """The :class:`cageloop.planner.pipeline.PlanOptions` every plan records."""
        from ..planner.pipeline import PlanOptions

        return PlanOptions(self.resolution, self.base_points, self.seed, self.max_loops, up=self.up)

    def validate(self) -> Gripper:
        """Raise CageloopInputError for a bad option, before any work; return the gripper."""
        self.plan_options().validate()
        from ..io.meshes import check_size

        check_size(self.size)
        if self.workers is not None and not is_whole_number(self.workers, 1, MAX_WORKERS):
            raise CageloopInputError(f"workers must be a whole number from 1 to {MAX_WORKERS}, got {self.workers!r}")
        if self.backend not in BACKENDS:
            raise CageloopInputError(f"backend must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
        if self.address is not None and not str(self.address).strip():
            raise CageloopInputError("address needs a Ray cluster's address ('auto', 'ray://HOST:PORT'), got an empty one")
        if self.address is not None and self.backend == "process":
            raise CageloopInputError("address names a Ray cluster: not with the process backend")
        return load_gripper(self.gripper, self.gripper_map)


@dataclass(frozen=True)
class Job:
    """One object: ``source`` is an absolute path or a bundled shape's name."""

    id: str
    source: str


@dataclass(frozen=True)
class Outcome:
    """What a worker sends back: the plan's JSON text, or the error."""

    text: str | None
    error: str | None
    seconds: float


@dataclass(frozen=True)
class Row:
    """One line of summary.csv (lengths in metres, times in seconds)."""

    id: str
    source: str
    status: str  # ok, failed or skipped
    loops: int | None = None
    feasible_loops: int | None = None
    best_length_m: float | None = None
    best_stable: bool | None = None
    best_feasible: bool | None = None
    seconds: float | None = None
    message: str = ""


# ---------------------------------------------------------------- inputs


def gather(inputs) -> list:
    """The objects INPUTS name, deduplicated and sorted by source: a list of :class:`Job`.

    Each input is a folder (its object files, not its subfolders; a
    recursive glob such as ``'dir/**/*.obj'`` reaches those), a glob, a list
    file (``.txt``/``.lst``: one path, folder, glob or shape name a line,
    relative to the list file, ``#`` starting a comment line), an object
    file, or a bundled shape's name. An input that names nothing is bad input.
    """
    sources = set()
    for given in inputs:
        path = Path(str(given)).expanduser()
        if path.is_file() and path.suffix.lower() in LIST_SUFFIXES:
            sources.update(_read_list(path))
        else:
            sources.update(_expand(str(given), Path.cwd()))
    if not sources:
        raise CageloopInputError("no input given: name object files, folders, globs, list files or bundled shapes")
    return [Job(job_id(s), s) for s in sorted(sources)]


def _expand(given: str, base: Path) -> list:
    """Sources of one input relative to folder `base`: absolute paths or a shape's name."""
    from ..io.shapes import DEFAULT_OBJECTS

    path = base / Path(given).expanduser()
    if path.is_dir():
        found = [str(f) for f in sorted(path.iterdir()) if _is_object_file(f)]
        if not found:
            raise CageloopInputError(f"folder '{given}' holds no object file ({' '.join(OBJECT_SUFFIXES)})")
        return [os.path.abspath(f) for f in found]
    if path.is_file():
        return [os.path.abspath(path)]
    if glob.has_magic(given):
        found = [f for f in glob.glob(str(path), recursive=True) if _is_object_file(Path(f))]
        if not found:
            raise CageloopInputError(f"no object file ({' '.join(OBJECT_SUFFIXES)}) matches '{given}'")
        return [os.path.abspath(f) for f in found]
    if given in DEFAULT_OBJECTS:
        return [given]
    raise CageloopInputError(f"cannot read '{given}': no such file or folder, and not a bundled shape "
                             f"({', '.join(DEFAULT_OBJECTS)})")


def _is_object_file(path: Path) -> bool:
    # dot files are skipped: editors' and macOS's ('._mug.obj') are not objects
    return path.is_file() and path.suffix.lower() in OBJECT_SUFFIXES and not path.name.startswith(".")


def _read_list(path: Path) -> list:
    """Sources of a list file, its entries relative to its folder."""
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise CageloopInputError(f"cannot read list file '{path}': {getattr(exc, 'strerror', None) or exc}") from None
    sources = []
    for number, line in enumerate(lines, 1):
        entry = line.strip()
        if entry and not entry.startswith("#"):
            try:
                sources += _expand(entry, path.parent)
            except CageloopInputError as exc:
                raise CageloopInputError(f"list file '{path}' line {number}: {exc}") from None
    if not sources:
        raise CageloopInputError(f"list file '{path}' names no object")
    return sources


def job_id(source: str) -> str:
    """A file name for `source`: a bundled shape's name, or the file's stem
    (characters other than letters, digits, ``.``, ``_``, ``-`` as ``_``)
    and 8 hex digits of a hash of its absolute path, so that two
    ``mug.obj`` in different folders do not clash."""
    from ..io.shapes import DEFAULT_OBJECTS

    if source in DEFAULT_OBJECTS:
        return source
    stem = re.sub(r"[^A-Za-z0-9._-]", "_", Path(source).stem) or "object"
    return f"{stem}-{hashlib.sha256(source.encode()).hexdigest()[:8]}"


# ---------------------------------------------------------------- resume


def finished_plan(folder: Path, job: Job, options: BatchOptions, hand: Gripper) -> dict | None:
    """The plan document of `job` in `folder` when it parses and records
    the same source and options (else None: plan it again)."""
    try:
        doc = json.loads((folder / f"{job.id}.json").read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    try:
        return doc if _same_plan(doc, job, options, hand) else None
    except (KeyError, TypeError, AttributeError, IndexError, ValueError):  # another document or an older schema
        return None


def _same_plan(doc: dict, job: Job, options: BatchOptions, hand: Gripper) -> bool:
    from ..planner.report import SCHEMA
    from ..planner.ranking import DEFAULT_WEIGHTS, NOISY_CLOUD_WEIGHTS

    expected = options.plan_options().to_dict()
    recorded = dict(doc["options"])
    # a very noisy cloud's plan records the weights it switched to (plan.is_very_noisy)
    if recorded.pop("weights") not in (DEFAULT_WEIGHTS, NOISY_CLOUD_WEIGHTS):
        return False
    expected.pop("weights")
    gripper = doc["gripper"]
    return (doc["schema"] == SCHEMA and doc["input"]["source"] == job.source and recorded == expected
            and (gripper["name"], gripper["finger_radius"], gripper["finger_length"])
            == (hand.name, hand.finger_radius, hand.finger_length)
            and _same_size(doc["object"], options.size))


def _same_size(recorded: dict, size: float | None) -> bool:
    """Whether the plan's object was scaled as `size` asks. The plan records
    the scale, not the size asked for: a size asked for is the longest
    extent of the bounds (to their rounding to 0.1 µm). A cloud whose table
    was cut has smaller bounds and is planned again: never a wrong skip."""
    if size is None:
        return recorded["scale"] == 1.0
    low, high = recorded["bounds"]
    extent = max(b - a for a, b in zip(low, high))
    return abs(extent - size) <= 1e-6 * size + 2e-7


def row_from_plan(job: Job, doc: dict, status: str, seconds: float | None) -> Row:
    """A summary row from a plan document (loops best first)."""
    loops = doc["loops"]
    best = loops[0] if loops else {}
    return Row(job.id, job.source, status, len(loops), sum(bool(l.get("feasible")) for l in loops),
               best.get("length"), best.get("stable"), best.get("feasible"), seconds, doc["message"])


def previous_seconds(path: Path) -> dict:
    """{id: seconds} of an earlier summary.csv, so skipped rows keep their time."""
    try:
        with open(path, newline="") as handle:
            return {r["id"]: float(r["seconds"]) for r in csv.DictReader(handle) if r.get("seconds")}
    except (OSError, UnicodeDecodeError, KeyError, ValueError, csv.Error):
        return {}


# ---------------------------------------------------------------- workers


def init_worker(threads: int, quiet_output: bool) -> None:
    """Once per worker process: `threads` Rust threads (rayon reads
    RAYON_NUM_THREADS when it builds its pool, at the first plan, after
    this), and for a pool process, Ctrl-C left to the parent and its
    output (trimesh's log lines, warnings) kept off the user's terminal."""
    os.environ["RAYON_NUM_THREADS"] = str(threads)
    if quiet_output:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)


def plan_one(source: str, kwargs: dict) -> Outcome:
    """Plan one object; any exception becomes the outcome's one-line error
    (bad input: its message; anything else: its type and message)."""
    from ..planner.pipeline import plan

    start = time.perf_counter()
    try:
        text = plan(source, **kwargs).to_json(timings=False)
    except CageloopInputError as exc:
        return Outcome(None, str(exc), time.perf_counter() - start)
    except Exception as exc:  # a bug or a crash of a library: recorded, the batch goes on
        message = " ".join(f"internal error: {type(exc).__name__}: {exc}".split())
        return Outcome(None, message, time.perf_counter() - start)
    return Outcome(text, None, time.perf_counter() - start)


class Planner:
    """A Ray actor's body: one worker process, cageloop imported once."""

    def __init__(self, threads: int):
        init_worker(threads, quiet_output=False)  # Ray keeps worker output off the driver (log_to_driver)

    def plan(self, source: str, kwargs: dict) -> Outcome:
        return plan_one(source, kwargs)


def cores() -> int:
    """CPU cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def ray_module():
    """Ray, or None when it is not installed."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage report from CI or a user who did not opt in
    try:
        import ray
    except ImportError:
        return None
    return ray


@contextmanager
def ray_backend(ray, jobs: list, kwargs: dict, options: BatchOptions):
    """Yield an iterator of (job, Outcome) in completion order, from Ray
    actors on a local Ray started here or on the cluster at ``address``."""
    local = options.address is None
    workers = min(options.workers or cores(), len(jobs)) if local else None
    if not local:
        check_reachable(options.address)
    try:
        ray.init(address="local" if local else options.address, num_cpus=workers,
                 include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR,
                 object_store_memory=OBJECT_STORE_BYTES if local else None)
    except Exception as exc:  # ConnectionError, ValueError, RuntimeError, ... from a wrong address
        if local:
            raise CageloopInputError(f"cannot start Ray here: {exc} (--backend process plans without it)") from None
        raise CageloopInputError(f"cannot reach a Ray cluster at '{options.address}': {exc}") from None
    on_interrupt(ray.shutdown)  # a local Ray's processes go with the command, also on Ctrl-C
    try:
        if not local:
            workers = cluster_workers(ray, options.workers, len(jobs))
        # with every core busy planning, one Rust thread each; a cluster's node sizes are unknown
        threads = max(1, cores() // workers) if local else 1
        actor = ray.remote(num_cpus=1)(Planner)
        yield _dispatch(ray, lambda: actor.remote(threads), workers, jobs, kwargs)
    finally:
        forget(ray.shutdown)
        ray.shutdown()


#: Seconds to wait for a Ray cluster's port to answer before calling the address wrong.
CONNECT_TIMEOUT = 5.0


def check_reachable(address: str) -> None:
    """Bad input unless ``HOST:PORT`` (or ``ray://HOST:PORT``) accepts a
    connection: Ray itself retries an unreachable GCS for minutes, logging
    warnings. Other addresses (``auto``) are left to Ray."""
    import socket

    match = re.fullmatch(r"(?:ray://)?\[?([^\]/]+?)\]?:(\d+)", address.strip())
    if match is None:
        return
    host, port = match.group(1), int(match.group(2))
    try:
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT).close()
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise CageloopInputError(f"cannot reach a Ray cluster at '{address}': {reason.lower()}") from None


def cluster_workers(ray, asked: int | None, jobs: int) -> int:
    """Actors on a cluster: one per CPU (or `asked`), at most one per job."""
    cpus = int(ray.cluster_resources().get("CPU", 0))
    if cpus < 1:
        raise CageloopInputError("the Ray cluster has no CPU to plan on")
    if asked is not None and asked > cpus:
        raise CageloopInputError(f"workers {asked} is more than the Ray cluster's {cpus} CPUs")
    return min(asked or cpus, jobs)


def _dispatch(ray, new_actor, workers: int, jobs: list, kwargs: dict):
    """Keep `workers` actors (made by `new_actor()`) busy with one job
    each; yield (job, Outcome) as they finish."""
    waiting = list(reversed(jobs))
    running = {}

    def give(actor):
        if waiting:
            job = waiting.pop()
            running[actor.plan.remote(job.source, kwargs)] = (actor, job)

    for _ in range(workers):
        give(new_actor())
    while running:
        [ref], _ = ray.wait(list(running), num_returns=1)
        actor, job = running.pop(ref)
        try:
            outcome = ray.get(ref)
        except Exception as exc:  # the worker process died (a crash, out of memory)
            # Ray's message holds the dead worker's log paths over many lines: one line, cut short
            outcome = Outcome(None, " ".join(f"worker lost: {type(exc).__name__}: {exc}".split())[:500], 0.0)
            # a fresh actor for the next job: only the object that killed it fails
            ray.kill(actor)
            actor = new_actor()
        give(actor)
        yield job, outcome


@contextmanager
def process_backend(jobs: list, kwargs: dict, options: BatchOptions):
    """Yield an iterator of (job, Outcome) in completion order from a local process pool."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    workers = min(options.workers or cores(), len(jobs))
    # spawn, not fork: rayon does not survive a fork (a child of a process that ran its pool
    # inherits the pool without its threads), and a fresh process reads RAYON_NUM_THREADS
    pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=init_worker, initargs=(max(1, cores() // workers), True))
    try:
        with raising_keyboard_interrupt():  # stop_pool ends the workers, then 130
            futures = {pool.submit(plan_one, job.source, kwargs): job for job in jobs}

            def results():
                for future in as_completed(futures):
                    try:
                        yield futures[future], future.result()
                    except Exception as exc:  # BrokenProcessPool: a worker died, and with it the pool
                        yield futures[future], Outcome(None, f"worker lost: {type(exc).__name__}: {exc}", 0.0)

            yield results()
        pool.shutdown()
    except BaseException:
        stop_pool(pool)
        raise


def stop_pool(pool) -> None:
    """Cancel what has not started and end the workers now (Ctrl-C):
    their plans are not wanted, and only this process writes files."""
    terminate = getattr(pool, "terminate_workers", None)  # Python 3.14
    if terminate is not None:
        terminate()
        return
    # before 3.14 only the private list reaches them, and shutdown() clears it: read it first
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()


# ---------------------------------------------------------------- the batch


def run_batch(inputs, out, options: BatchOptions = BatchOptions(), progress: bool = False,
              stream=None) -> list:
    """Plan every object of `inputs` (see :func:`gather`) into folder `out`.

    Returns the summary's rows (:class:`Row`), one per object in the
    order of :func:`gather`. Raises CageloopInputError for bad input or
    options before any plan; a failing object is only a ``failed`` row.
    `progress`: a bar on `stream` (stderr) when it is a terminal, and a
    line there when no Ray is installed.
    """
    stream = stream or sys.stderr
    hand = options.validate()
    ray = ray_for(options)
    jobs = gather(inputs)
    folder = output_folder(out)
    seconds = previous_seconds(folder / SUMMARY)
    rows, todo = {}, []
    for job in jobs:
        doc = finished_plan(folder, job, options, hand) if options.resume else None
        if doc is None:
            todo.append(job)
        else:
            rows[job.id] = row_from_plan(job, doc, "skipped", seconds.get(job.id))
    kwargs = dict(gripper=hand, size=options.size, resolution=options.resolution,
                  base_points=options.base_points, seed=options.seed, max_loops=options.max_loops, up=options.up)
    summary = SummaryWriter(folder / SUMMARY, jobs)
    try:
        if todo:
            with backend(ray, todo, kwargs, options, stream if progress else None) as results:
                _collect(results, folder, rows, summary, len(todo), progress, stream)
    finally:
        summary.write(rows)
    return [rows[job.id] for job in jobs]


def _collect(results, folder: Path, rows: dict, summary, total: int, progress: bool, stream) -> None:
    """Record each outcome as it arrives, with a bar on a terminal."""
    from tqdm import tqdm

    shown = progress and hasattr(stream, "isatty") and stream.isatty()
    with tqdm(total=total, desc="cageloop batch", unit="object", file=stream, disable=not shown,
              leave=False) as bar:
        for job, outcome in results:
            rows[job.id] = record(folder, job, outcome)
            if rows[job.id].status == "failed" and progress:
                tqdm.write(f"cageloop: failed: {job.id}: {outcome.error}", file=stream)
            bar.update(1)
            summary.maybe_write(rows)


def ray_for(options: BatchOptions):
    """Ray for these options, None for the process pool; bad input when
    they need Ray and it is not installed."""
    ray = None if options.backend == "process" else ray_module()
    if ray is None and (options.address is not None or options.backend == "ray"):
        needs = "address" if options.address is not None else "the ray backend"
        raise CageloopInputError(f"{needs} needs Ray, which is not installed: pip install 'cageloop[ray]'")
    return ray


def backend(ray, jobs: list, kwargs: dict, options: BatchOptions, notes):
    """The backend's context manager (see :class:`BatchOptions`) for `ray`
    (None: the process pool); `notes`: the stream for the line that says
    Ray is missing, or None."""
    if ray is not None:
        return ray_backend(ray, jobs, kwargs, options)
    if notes is not None and options.backend == "auto":
        workers = min(options.workers or cores(), len(jobs))
        print(f"cageloop: Ray is not installed: planning on {workers} local processes "
              "(pip install 'cageloop[ray]' for Ray)", file=notes)
    return process_backend(jobs, kwargs, options)


def output_folder(out) -> Path:
    """The output folder `out`, created if missing; bad input if it cannot be."""
    folder = Path(out)
    if not str(out).strip():
        raise CageloopInputError("--out needs a folder name, got an empty one")
    if folder.exists() and not folder.is_dir():
        raise CageloopInputError(f"--out '{out}' is a file: batch writes a folder of plans")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CageloopInputError(f"cannot create folder '{out}': {exc.strerror}") from None
    if not os.access(folder, os.W_OK):
        raise CageloopInputError(f"cannot write in folder '{out}': not writable")
    return folder


def record(folder: Path, job: Job, outcome: Outcome) -> Row:
    """Write a plan (and drop an earlier failure) or the failure; return its row."""
    failure = folder / FAILED / f"{job.id}.json"
    if outcome.text is None:
        failure.parent.mkdir(exist_ok=True)
        write_atomically(failure, json.dumps({"id": job.id, "source": job.source, "error": outcome.error,
                                              "seconds": round(outcome.seconds, 3)}, indent=1) + "\n")
        return Row(job.id, job.source, "failed", seconds=outcome.seconds, message=outcome.error)
    write_atomically(folder / f"{job.id}.json", outcome.text)
    failure.unlink(missing_ok=True)
    return row_from_plan(job, json.loads(outcome.text), "ok", outcome.seconds)


class SummaryWriter:
    """summary.csv: rewritten whole (atomically) at the end, and while the
    batch runs at most every :data:`SUMMARY_EVERY` seconds."""

    def __init__(self, path: Path, jobs: list):
        self.path, self.jobs, self.last = path, jobs, time.monotonic()

    def maybe_write(self, rows: dict) -> None:
        if time.monotonic() - self.last >= SUMMARY_EVERY:
            self.write(rows)

    def write(self, rows: dict) -> None:
        """The rows of the objects done so far, in the jobs' order."""
        text = io.StringIO()
        writer = csv.writer(text, lineterminator="\n")
        writer.writerow(COLUMNS)
        for job in self.jobs:
            if job.id in rows:
                writer.writerow([_cell(k, v) for k, v in asdict(rows[job.id]).items()])
        write_atomically(self.path, text.getvalue())
        self.last = time.monotonic()


def _cell(name: str, value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if name == "seconds":
        return f"{value:.3f}"
    return str(value)  # lengths as the plan wrote them


# ---------------------------------------------------------------- command line


def totals(rows: list) -> dict:
    """Counts of a batch's rows and the median seconds of its plans (None: none timed)."""
    done = [r for r in rows if r.status != "failed"]
    timed = [r.seconds for r in done if r.seconds is not None]
    return {"objects": len(rows), "planned": sum(r.status == "ok" for r in rows),
            "skipped": sum(r.status == "skipped" for r in rows), "failed": len(rows) - len(done),
            "with loops": sum(bool(r.loops) for r in done),
            "with a feasible loop": sum(bool(r.feasible_loops) for r in done),
            "median s": None if not timed else statistics.median(timed)}


FAILURES_SHOWN = 20


def summary_table(rows: list, out) -> str:
    """The totals as a two-line table, then one line per failed object."""
    counts = totals(rows)
    cells = [str(v) if k != "median s" else "-" if v is None else f"{v:.2f}" for k, v in counts.items()]
    widths = [max(len(k), len(c)) for k, c in zip(counts, cells)]
    lines = ["  ".join(k.rjust(w) for k, w in zip(counts, widths)),
             "  ".join(c.rjust(w) for c, w in zip(cells, widths))]
    failed = [r for r in rows if r.status == "failed"]
    lines += [f"failed: {r.id} ({r.source}): {r.message}" for r in failed[:FAILURES_SHOWN]]
    if len(failed) > FAILURES_SHOWN:
        lines.append(f"... and {len(failed) - FAILURES_SHOWN} more failed (see {Path(out) / SUMMARY})")
    return "\n".join(lines) + "\n"


def add_batch_command(sub) -> None:
    """``cageloop batch``."""
    p = sub.add_parser("batch", help="plan many objects into a folder, on Ray or local processes")
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="object files, folders (their object files, not subfolders), globs ('dir/**/*.obj'), "
                        "list files (.txt/.lst: one a line, relative to the list) or bundled shapes")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="folder for ID.json plans, failed/ID.json and summary.csv (created if missing)")
    p.add_argument("--gripper", default="bh8-282", metavar="PROFILE", help=gripper_help())
    p.add_argument("--gripper-map", metavar="FILE", help=GRIPPER_MAP_HELP)
    p.add_argument("--size", type=float, metavar="M", help="scale every object so its longest extent is M metres")
    p.add_argument("--resolution", type=int, default=50, metavar="N", help="voxels along the longest axis (default 50)")
    p.add_argument("--base-points", type=int, default=500, metavar="N", help="base points on S_r (default 500)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="random seed (default 0)")
    p.add_argument("--max-loops", type=int, default=10, metavar="N", help="distinct loops to keep (default 10)")
    p.add_argument("--up", default="auto", metavar="AXIS",
                   help="which way is up for every object, as for 'cageloop plan' (default auto)")
    p.add_argument("--address", metavar="ADDR",
                   help="a running Ray cluster: 'auto' or ray://HOST:PORT (default: plan on this machine)")
    p.add_argument("--workers", type=int, metavar="N", help="worker processes (default: one per core or cluster CPU)")
    p.add_argument("--backend", default="auto", choices=BACKENDS,
                   help="auto: Ray if installed, else local processes (default); ray; process: local processes")
    p.add_argument("--no-resume", dest="resume", action="store_false",
                   help="plan every object again, even those whose plan is in DIR")
    p.add_argument("--quiet", action="store_true", help="no progress or notes on stderr")
    p.set_defaults(run=run_batch_command)


def run_batch_command(args) -> int:
    """Run the batch and print its totals on stdout; 0 even when objects failed."""
    options = BatchOptions(args.gripper, args.size, args.resolution, args.base_points, args.seed,
                           args.max_loops, args.address, args.workers, args.resume, args.backend, args.up,
                           args.gripper_map)
    rows = run_batch(args.inputs, args.out, options, progress=not args.quiet)
    write_stdout(summary_table(rows, args.out))
    return 0
