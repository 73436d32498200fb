"""``cageloop serve``: an HTTP planning service (FastAPI on uvicorn).

Endpoints (docs/serve.md has the details and a client):

- ``GET /health``: ``{"status": "ok", "version", "workers", "idle", "busy",
  "queued", "limits"}``.
- ``GET /grippers``: the built-in hand profiles.
- ``POST /plan``: a plan JSON (the document ``cageloop plan`` writes, with
  its ``timings``) for a mesh or a cloud sent as a file upload
  (``multipart/form-data``: a field ``file`` whose filename's suffix names
  the format, and one form field per option) or as JSON arrays
  (``{"points": [[x, y, z], ...], "normals": ..., "mesh": {"vertices",
  "faces"}, "shape": "mug", "options": {...}}``).
- ``GET /docs``: the OpenAPI page (``/openapi.json``: the description).

Plans run in a pool of worker processes (:class:`WorkerPool`), started
with ``spawn`` and warmed up by a small plan, so that each request finds
cageloop, its libraries and the Rust core loaded. The planner is Python
and numpy around a Rust core that releases the GIL only inside its own
calls: threads would share one core for most of a plan and keep the event
loop waiting, processes keep the server responsive. Each worker plans one
request at a time. A request over the body size answers 413, over the
grid resolution or point count 422, past the ``workers + queue`` requests
in flight 503 with ``Retry-After``, past the timeout 504 (the worker that
holds it is killed and replaced, so the work stops with it). Every error
is ``{"error": "<one line>"}``: bad input 400 with the planner's message
(:class:`cageloop.CageloopInputError`), an unexpected error 500, and the
server logs one line for it, never a traceback.

Nothing is written to disk but an uploaded file, which the readers take
by path: it goes to a temporary folder (``TMPDIR``) that is deleted when
the request ends, whatever its outcome.

The module imports FastAPI and uvicorn only in :func:`create_app` and
:func:`serve`, so that cageloop works without them (``pip install
cageloop[serve]``); the workers import neither.
"""

import asyncio
import json
import math
import os
import re
import shutil
import signal
import socket
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path, PurePosixPath

from .. import __version__
from ..core.errors import CageloopInputError, is_finite_number, is_whole_number
from .batch import OBJECT_SUFFIXES

#: The modules ``cageloop serve`` needs (``pip install cageloop[serve]``).
SERVE_MODULES = ("fastapi", "uvicorn", "multipart")
INSTALL_HINT = "install cageloop[serve]"
MAX_WORKERS = 64
MAX_QUEUE = 10_000
#: A worker that has not started and planned its warm-up within this many
#: seconds is taken for broken.
WORKER_START_SECONDS = 300.0
#: The warm-up plan of each worker: loads cageloop, numpy, scipy, trimesh
#: and the Rust core, and runs each stage once (0.4 s on the 2-core machine).
WARM_UP = dict(source="sphere", resolution=16, base_points=50, up="none")
#: Form fields hold options, not data: each at most this many bytes.
MAX_FORM_FIELD_BYTES = 64 * 1024
#: Retry-After (seconds) until a plan has been timed.
DEFAULT_RETRY_SECONDS = 5

#: The options of :func:`cageloop.plan` that a request may give, with the
#: type of its form field and its help. ``obstacles`` (files on the
#: server) and ``progress`` (the server's terminal) are not among them;
#: ``frame`` is :meth:`cageloop.Plan.to_json`'s. A ``gripper`` is a
#: built-in profile's name, or (in JSON) a profile as an object; the
#: server reads no profile file.
OPTIONS = {
    "gripper": ("str", "built-in profile name (GET /grippers), or in JSON a profile object (default bh8-282)"),
    "finger_radius": ("float", "override the profile's finger radius r, metres"),
    "finger_length": ("float", "override the profile's finger length h, metres"),
    "size": ("float", "scale the object so its longest extent is this many metres"),
    "resolution": ("int", "voxels along the longest axis (default 50, at most the server's max_resolution)"),
    "base_points": ("int", "base points on S_r (default 500)"),
    "seed": ("int", "random seed (default 0)"),
    "max_loops": ("int", "distinct loops to keep, best first (default 10)"),
    "rbf_centres": ("int", "surface samples used as RBF centres (default 1000)"),
    "gravity": ("str", "gravity direction: [x, y, z] or 'x,y,z' (default 0,0,-1)"),
    "weights": ("str", "ranking weights: {name: value} or 'name=value,...'"),
    "grasping_space": ("str", "'embedding' (default) or 'surface' (the surface-shell baseline)"),
    "margins": ("bool", "also measure how far the object may grow with each loop still there"),
    "min_margin": ("float", "measure the margins and rank loops with less margin (metres) after the others"),
    "table_height": ("height", "the table's height in the input's frame, or 'auto' (clouds)"),
    "scan_clearance": ("float", "for a scan: extra clearance of the loops from the fit, metres"),
    "clearance": ("float", "for any input: extra clearance of the loops from the fit, metres"),
    "up": ("str", "the input's axis that points up: x, y, z, -x, -y, -z, 'auto' (default) or 'none'"),
    "fixture": ("float", "the object is held this many metres above the table"),
    "frame_id": ("str", "the frame name in the stamped poses' headers (default 'world', or 'object_file')"),
    "frame": ("str", "'world' (default) or 'file': the frame the loops and poses are reported in"),
}
#: The keys of a JSON request body.
BODY_KEYS = ("points", "normals", "mesh", "shape", "options")
JSON_TYPES = ("application/json",)
MULTIPART_TYPES = ("multipart/form-data",)


@dataclass(frozen=True)
class ServeOptions:
    """The settings of ``cageloop serve`` (each a command-line option).

    host, port
        Where to listen; port 0: any free port (the log names it).
    workers
        Worker processes, each planning one request at a time.
    queue
        Requests admitted beyond those the workers hold; past ``workers +
        queue`` in flight a request answers 503.
    max_request_bytes
        Largest request body; larger answers 413.
    max_resolution, max_points
        Largest grid resolution, and most points of a cloud (JSON or
        uploaded) or vertices of a JSON mesh; more answers 422.
    timeout_s
        Seconds from a request's admission to its answer (upload, queue
        and plan); past it 504.
    """

    host: str = "127.0.0.1"
    port: int = 8000
    workers: int = 2
    queue: int = 8
    max_request_bytes: int = 50 * 1024**2
    max_resolution: int = 120
    max_points: int = 2_000_000
    timeout_s: float = 120.0

    def validate(self) -> None:
        """Raise CageloopInputError for a setting out of its range."""
        if not isinstance(self.host, str) or not self.host.strip():
            raise CageloopInputError(f"host must be an address or a host name, got {self.host!r}")
        for name, low, high in (("port", 0, 65535), ("workers", 1, MAX_WORKERS), ("queue", 0, MAX_QUEUE),
                                ("max_request_bytes", 1024, 2**40), ("max_resolution", 8, 1000),
                                ("max_points", 1, 10**9)):
            value = getattr(self, name)
            if not is_whole_number(value, low, high):
                raise CageloopInputError(f"{name.replace('_', '-')} must be a whole number from {low} to {high}, "
                                         f"got {value!r}")
        if not (is_finite_number(self.timeout_s) and 0 < self.timeout_s <= 86400):
            raise CageloopInputError(f"timeout must be seconds above 0 and at most 86400, got {self.timeout_s!r}")

    @property
    def limits(self) -> dict:
        """What /health reports of the limits."""
        return {k: v for k, v in asdict(self).items() if k not in ("host", "port", "workers")}


# ------------------------------------------------------------ the command


def add_serve_command(sub) -> None:
    """``cageloop serve``."""
    p = sub.add_parser("serve", help="serve plans over HTTP (POST /plan; needs cageloop[serve])")
    d = ServeOptions()
    p.add_argument("--host", default=d.host,
                   help=f"address to listen on (default {d.host}, this machine only; 0.0.0.0: every network "
                        "interface, with no authentication)")
    p.add_argument("--port", type=int, default=d.port, help=f"port (default {d.port}; 0: any free port)")
    p.add_argument("--workers", type=int, default=d.workers, metavar="N",
                   help=f"worker processes, each planning one request at a time (default {d.workers})")
    p.add_argument("--queue", type=int, default=d.queue, metavar="N",
                   help=f"requests that may wait for a worker; beyond them a request answers 503 (default {d.queue})")
    p.add_argument("--max-request-mb", type=float, default=d.max_request_bytes // 1024**2, metavar="MB",
                   help="largest request body, MiB; larger answers 413 (default 50)")
    p.add_argument("--max-resolution", type=int, default=d.max_resolution, metavar="N",
                   help=f"largest grid resolution a request may ask for; above it 422 (default {d.max_resolution})")
    p.add_argument("--max-points", type=int, default=d.max_points, metavar="N",
                   help=f"most points of a cloud or vertices of a JSON mesh; above it 422 (default {d.max_points})")
    p.add_argument("--timeout", type=float, default=int(d.timeout_s), metavar="S",
                   help="seconds from a request's arrival to its answer; past it 504 and its worker is "
                        f"replaced (default {d.timeout_s:g})")
    p.set_defaults(run=run_serve)


def options_from_args(args) -> ServeOptions:
    """The :class:`ServeOptions` of the command line (validated)."""
    mb = args.max_request_mb
    if not (is_finite_number(mb) and mb > 0):
        raise CageloopInputError(f"max-request-mb must be a positive number of MiB, got {mb!r}")
    options = ServeOptions(host=args.host, port=args.port, workers=args.workers, queue=args.queue,
                           max_request_bytes=int(mb * 1024**2), max_resolution=args.max_resolution,
                           max_points=args.max_points, timeout_s=args.timeout)
    options.validate()
    return options


def run_serve(args) -> int:
    options = options_from_args(args)
    check_serve_modules()
    serve(options)
    return 0


def check_serve_modules() -> None:
    """Raise CageloopInputError (one line) when FastAPI, uvicorn or
    python-multipart is missing."""
    import importlib

    missing = []
    for name in SERVE_MODULES:
        try:
            importlib.import_module(name)
        except ImportError:
            missing.append("python-multipart" if name == "multipart" else name)
    if missing:
        raise CageloopInputError(f"cageloop serve needs {', '.join(missing)}, not installed: {INSTALL_HINT}")


def listening_socket(host: str, port: int) -> socket.socket:
    """A socket bound to (host, port), so that the port is known (port 0)
    when the log names it; CageloopInputError when it cannot bind."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise CageloopInputError(f"cannot listen on {host}: {exc.strerror}") from None
    family, kind, proto, _, address = infos[0]
    sock = socket.socket(family, kind, proto)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(address)
    except OSError as exc:
        sock.close()
        raise CageloopInputError(f"cannot listen on {host}:{port}: {(exc.strerror or str(exc)).lower()}") from None
    sock.set_inheritable(True)
    return sock


def serve(options: ServeOptions) -> None:
    """Run the service until SIGINT or SIGTERM: bind, start and warm up
    the workers, then serve."""
    import logging

    import uvicorn

    sock = listening_socket(options.host, options.port)
    host, port = sock.getsockname()[:2]
    log = logging.getLogger("uvicorn.error")
    pool = WorkerPool(options, log)
    app = create_app(options, url=f"http://{f'[{host}]' if ':' in host else host}:{port}", pool=pool,
                     loopback=is_loopback(host))
    config = uvicorn.Config(app, log_level="info", timeout_graceful_shutdown=10,
                            # a connection flood is refused (plain 503) ahead of the pool
                            limit_concurrency=max(64, 4 * (options.workers + options.queue)))
    log.info("cageloop serve: starting %d worker process(es)", options.workers)
    try:
        pool.start()
        uvicorn.Server(config).run(sockets=[sock])
    finally:
        pool.stop_all()
        sock.close()


def is_loopback(host: str) -> bool:
    import ipaddress

    try:
        return ipaddress.ip_address(host.split("%", 1)[0]).is_loopback
    except ValueError:
        return False


# ------------------------------------------------------------ the workers


def worker_main(conn, threads: int) -> None:
    """A worker process: load cageloop, plan the warm-up, then answer one
    request at a time (:func:`handle_job`) until its pipe closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the server's: it stops the workers
    os.environ["RAYON_NUM_THREADS"] = str(threads)
    devnull = os.open(os.devnull, os.O_WRONLY)  # libraries' log lines and warnings stay off the server's log
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    try:
        from ..planner.pipeline import plan

        warm = dict(WARM_UP)
        plan(warm.pop("source"), **warm)
    except Exception as exc:
        conn.send(("failed", one_line(exc)))
        return
    conn.send(("ready", os.getpid()))
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):  # the server closed the pipe or is gone
            return
        if job is None:
            return
        conn.send(handle_job(job))


def one_line(exc: BaseException) -> str:
    """``Type: message`` on one line."""
    return " ".join(f"{type(exc).__name__}: {exc}".split())


class RequestProblem(Exception):
    """A request the worker answers with ``status`` and ``message`` (not
    a planner's CageloopInputError: a limit, a malformed body)."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status
        self.message = " ".join(str(message).split())


def handle_job(job: dict) -> tuple:
    """(status, body text, seconds) for one request: the plan JSON (200)
    or ``{"error": ...}``.

    `job`: ``kind`` ``"json"`` (``body``: the request's bytes) or
    ``"upload"`` (``path`` of the uploaded file in ``folder``, ``name`` as
    the client called it, ``fields``: the form's option fields as text);
    ``max_resolution`` and ``max_points``.
    """
    start = time.perf_counter()
    folder = job.get("folder")

    def local(text: str) -> str:  # the upload's temporary folder is no business of the client's
        return text.replace(folder + os.sep, "") if folder else text

    try:
        if job["kind"] == "json":
            source, options = json_request(job["body"], job["max_points"])
        else:
            source, options = upload_request(job, job["max_points"])
        check_limits(options, job["max_resolution"])
        text = plan_text(source, options)
        return 200, local(text), time.perf_counter() - start
    except RequestProblem as exc:
        return exc.status, error_text(local(exc.message)), time.perf_counter() - start
    except CageloopInputError as exc:
        return 400, error_text(local(str(exc))), time.perf_counter() - start
    except MemoryError:
        return 422, error_text("out of memory: lower resolution or base_points"), time.perf_counter() - start
    except Exception as exc:  # a bug: one line, the server goes on
        return 500, error_text(local(f"internal error: {one_line(exc)}")), time.perf_counter() - start


def error_text(message: str) -> str:
    """The body of an error answer (as FastAPI's JSONResponse writes it)."""
    return json.dumps({"error": message}, ensure_ascii=False, separators=(",", ":"))


def plan_text(source, options: dict) -> str:
    """The plan JSON of `source` with `options` (``frame`` for to_json)."""
    from ..planner.pipeline import plan

    options = dict(options)
    frame = options.pop("frame", "world")
    if frame not in ("world", "file"):
        raise CageloopInputError(f"frame must be 'world' or 'file', got {frame!r}")
    return plan(source, **options).to_json(timings=True, frame=frame)


def reject_constant(name: str):
    raise RequestProblem(400, f"invalid JSON: {name} is not a number (every value must be finite)")


def json_request(body: bytes, max_points: int) -> tuple:
    """(source for :func:`cageloop.plan`, options) of a JSON request body."""
    try:
        doc = json.loads(body, parse_constant=reject_constant)
    except RecursionError:
        raise RequestProblem(400, "invalid JSON: nested too deeply") from None
    except (UnicodeDecodeError, ValueError) as exc:
        raise RequestProblem(400, f"invalid JSON: {exc}") from None
    if not isinstance(doc, dict):
        raise RequestProblem(400, f"the body must be a JSON object with one of points, mesh or shape, "
                                  f"got {type(doc).__name__}")
    unknown = [k for k in doc if k not in BODY_KEYS]
    if unknown:
        raise RequestProblem(400, f"unknown key(s) {', '.join(map(repr, unknown))}: expected {', '.join(BODY_KEYS)}")
    given = [k for k in ("points", "mesh", "shape") if doc.get(k) is not None]
    if len(given) != 1:
        raise RequestProblem(400, "give exactly one of points, mesh or shape"
                                  + (f", not {' and '.join(given)}" if given else ""))
    if doc.get("normals") is not None and given != ["points"]:
        raise RequestProblem(400, "normals go with points")
    options = doc.get("options") or {}
    if not isinstance(options, dict):
        raise RequestProblem(400, f"options must be a JSON object, got {type(options).__name__}")
    check_option_names(options)
    check_gripper(options.get("gripper"), json_mode=True)
    kind = given[0]
    if kind == "shape":
        return bundled_shape(doc["shape"]), options
    if kind == "points":
        points = number_array(doc["points"], "points", 3, max_points)
        if doc.get("normals") is None:
            return points, options
        import numpy as np

        normals = number_array(doc["normals"], "normals", 3, max_points)
        if len(normals) != len(points):
            raise RequestProblem(400, f"normals must be one per point: {len(normals)} normals for {len(points)} points")
        return np.hstack([points, normals]), options
    return json_mesh(doc["mesh"], max_points), options


def bundled_shape(name) -> str:
    from ..io.shapes import DEFAULT_OBJECTS

    if not isinstance(name, str) or name not in DEFAULT_OBJECTS:
        raise RequestProblem(400, f"unknown shape {name!r}: the bundled shapes are {', '.join(DEFAULT_OBJECTS)}")
    return name


def number_array(value, name: str, width: int, max_rows: int, integer: bool = False):
    """`value` (JSON lists) as an (n, width) array: 400 when it is not one,
    empty or not finite, 422 beyond `max_rows` rows."""
    import numpy as np

    if not isinstance(value, list):
        raise RequestProblem(400, f"{name} must be a list of [x, y, z] triples, got {type(value).__name__}")
    if not value:
        raise RequestProblem(400, f"{name} is empty")
    if len(value) > max_rows:
        raise RequestProblem(422, f"{name}: {len(value)} rows, above this server's limit of {max_rows}")
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise RequestProblem(400, f"{name} must be a list of rows of {width} numbers") from None
    if array.ndim != 2 or array.shape[1] != width:
        raise RequestProblem(400, f"{name} must be a list of rows of {width} numbers, got shape "
                                  f"{tuple(array.shape)}")
    if not np.isfinite(array).all():
        bad = int((~np.isfinite(array)).any(axis=1).sum())
        raise RequestProblem(400, f"{name} holds {bad} row(s) with a value that is not finite")
    if integer:
        if (array != np.round(array)).any():
            raise RequestProblem(400, f"{name} must hold whole numbers (vertex indices)")
        return array.astype(np.int64)
    return array


def json_mesh(mesh, max_points: int):
    """A trimesh.Trimesh of ``{"vertices": [[x, y, z], ...], "faces": [[i, j, k], ...]}``."""
    if not isinstance(mesh, dict) or set(mesh) != {"vertices", "faces"}:
        got = sorted(mesh) if isinstance(mesh, dict) else type(mesh).__name__
        raise RequestProblem(400, f"mesh must be an object with vertices and faces, got {got}")
    vertices = number_array(mesh["vertices"], "mesh.vertices", 3, max_points)
    faces = number_array(mesh["faces"], "mesh.faces", 3, 2 * max_points, integer=True)
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise RequestProblem(400, f"mesh.faces must index the {len(vertices)} vertices from 0 to {len(vertices) - 1}")
    import trimesh

    return trimesh.Trimesh(vertices, faces, process=False)


def check_option_names(options: dict) -> None:
    unknown = [k for k in options if k not in OPTIONS]
    if unknown:
        raise RequestProblem(400, f"unknown option(s) {', '.join(map(repr, unknown))}: the options are "
                                  f"{', '.join(OPTIONS)}")


def check_gripper(gripper, json_mode: bool) -> None:
    """A built-in name or (JSON) a profile object: the server reads no profile file."""
    from ..planner.gripper import builtin_names

    if gripper is None or (json_mode and isinstance(gripper, dict)) or gripper in builtin_names():
        return
    other = " or a profile as a JSON object" if json_mode else " (a profile object goes in a JSON request)"
    raise RequestProblem(400, f"unknown gripper {gripper!r}: this server plans for its built-in profiles "
                              f"({', '.join(builtin_names())}){other}")


def check_limits(options: dict, max_resolution: int) -> None:
    resolution = options.get("resolution")
    if is_whole_number(resolution, 0, 2**63) and resolution > max_resolution:
        raise RequestProblem(422, f"resolution {resolution} is above this server's limit of {max_resolution}")


def form_value(name: str, text: str):
    """A form field's text as the option's value."""
    kind = OPTIONS[name][0]
    text = text.strip()
    try:
        if kind == "int":
            return int(text)
        if kind == "float":
            return float(text)
        if kind == "height":
            return "auto" if text.lower() == "auto" else float(text)
    except ValueError:
        what = {"int": "a whole number", "float": "a number", "height": "a number or 'auto'"}[kind]
        raise RequestProblem(400, f"option {name}: expected {what}, got {text!r}") from None
    if kind == "bool":
        if text.lower() in ("true", "1", "yes", "on"):
            return True
        if text.lower() in ("false", "0", "no", "off", ""):
            return False
        raise RequestProblem(400, f"option {name}: expected true or false, got {text!r}")
    return text


def upload_request(job: dict, max_points: int) -> tuple:
    """(source, options) of an uploaded file and its form fields."""
    fields = job["fields"]
    check_option_names(fields)
    options = {name: form_value(name, text) for name, text in fields.items()}
    check_gripper(options.get("gripper"), json_mode=False)
    from ..io.clouds import is_cloud_file

    path = job["path"]
    if not is_cloud_file(path):
        return path, options
    from ..io.clouds import read_cloud

    cloud = read_cloud(path)
    if len(cloud.points) > max_points:
        raise RequestProblem(422, f"'{job['name']}' holds {len(cloud.points)} points, above this server's limit "
                                  f"of {max_points}")
    return cloud, options


# ------------------------------------------------------------ the pool


class PoolFull(Exception):
    """Every worker busy and the queue full."""


class PlanTimeout(Exception):
    """The request's time ran out (``planning``: on a worker, else waiting for one)."""

    def __init__(self, planning: bool):
        super().__init__()
        self.planning = planning


class WorkerLost(Exception):
    """The worker process ended while it planned."""


class Worker:
    """One worker process and the pipe to it."""

    def __init__(self, context, threads: int):
        parent, child = context.Pipe()
        self.process = context.Process(target=worker_main, args=(child, threads), daemon=True,
                                       name="cageloop-serve-worker")
        self.process.start()
        child.close()
        self.conn = parent

    def wait_ready(self, seconds: float) -> None:
        """Block until the warm-up plan is done; RuntimeError when it fails."""
        try:
            if not self.conn.poll(seconds):
                raise RuntimeError(f"no answer within {seconds:g} s")
            what, detail = self.conn.recv()
        except (EOFError, OSError):
            self.process.join(5)
            raise RuntimeError(f"it stopped (exit code {self.process.exitcode})") from None
        if what != "ready":
            raise RuntimeError(detail)

    def call(self, job: dict) -> tuple:
        """Send a job and block for its answer (in a thread of the server)."""
        try:
            self.conn.send(job)
            return self.conn.recv()
        except (EOFError, OSError):
            raise WorkerLost() from None

    def stop(self) -> None:
        """End the process at once, whatever it is doing."""
        if self.process.is_alive():
            self.process.kill()
        self.process.join(5)
        self.conn.close()


class WorkerPool:
    """``workers`` processes, each planning one request at a time, and an
    admission count that refuses a request (:class:`PoolFull`) when
    ``workers + queue`` are in flight. Lives in the server's event loop."""

    def __init__(self, options: ServeOptions, log):
        import multiprocessing

        self.options = options
        self.log = log
        self.context = multiprocessing.get_context("spawn")  # a fresh interpreter: the server has threads
        self.threads = max(1, (os.cpu_count() or 1) // options.workers)
        self.calls = ThreadPoolExecutor(max_workers=2 * options.workers + 2, thread_name_prefix="cageloop-serve")
        self.idle: asyncio.Queue | None = None
        self.workers: set = set()
        self.in_flight = 0
        self.busy = 0
        self.seconds = None  # a running mean of the plans' seconds, for Retry-After
        self.closing = False
        self.tasks: set = set()  # the replacements under way

    def start(self) -> None:
        """Start the workers (blocking, all at once) and wait for their
        warm-up; RuntimeError, every worker stopped, when one fails."""
        with ThreadPoolExecutor(max_workers=self.options.workers) as starting:
            started = list(starting.map(lambda _: self._start_one(), range(self.options.workers)))
        failed = [s for s in started if isinstance(s, Exception)]
        self.workers = {s for s in started if isinstance(s, Worker)}
        if failed:
            self.stop_all()
            raise RuntimeError(f"a worker process did not start: {failed[0]}")

    def _start_one(self):
        """A started, warmed-up Worker, or the exception that stopped it."""
        worker = Worker(self.context, self.threads)
        try:
            worker.wait_ready(WORKER_START_SECONDS)
        except Exception as exc:
            worker.stop()
            return exc
        return worker

    def attach(self) -> None:
        """Hand the started workers to the event loop that serves."""
        self.idle = asyncio.Queue()
        for worker in self.workers:
            self.idle.put_nowait(worker)

    async def _started(self) -> Worker:
        worker = await asyncio.get_running_loop().run_in_executor(self.calls, self._start_one)
        if isinstance(worker, Exception):
            raise worker
        return worker

    def replace_later(self, worker: Worker) -> None:
        """Stop `worker` and start another in its place, in the background."""
        task = asyncio.ensure_future(self.replace(worker))
        self.tasks.add(task)
        task.add_done_callback(self.tasks.discard)

    async def replace(self, worker: Worker) -> None:
        """Stop `worker` and start another in its place; while one does
        not start, try again (1 s, 2 s, ... up to a minute apart)."""
        self.workers.discard(worker)
        if self.closing:
            worker.stop()
            return
        loop = asyncio.get_running_loop()
        delay = 1.0
        try:
            await loop.run_in_executor(self.calls, worker.stop)
            while not self.closing:
                try:
                    fresh = await self._started()
                except Exception as exc:
                    self.log.error("cageloop serve: a replacement worker did not start (%s); trying again in %g s",
                                   " ".join(str(exc).split()), delay)
                    await asyncio.sleep(delay)
                    delay = min(60.0, 2 * delay)
                    continue
                if self.closing:
                    fresh.stop()
                    return
                self.workers.add(fresh)
                self.idle.put_nowait(fresh)
                return
        except Exception as exc:  # the pool closing under it
            if not self.closing:
                self.log.error("cageloop serve: replacing a worker failed: %s", one_line(exc))

    def admit(self) -> None:
        """Count a request in; PoolFull when ``workers + queue`` are in flight."""
        if self.closing or self.in_flight >= self.options.workers + self.options.queue:
            raise PoolFull()
        self.in_flight += 1

    def release(self) -> None:
        self.in_flight -= 1

    @property
    def queued(self) -> int:
        return self.in_flight - self.busy

    def retry_after(self) -> int:
        """Seconds until a worker is likely free: a plan's mean time."""
        if self.seconds is None:
            return DEFAULT_RETRY_SECONDS
        return int(min(max(1, math.ceil(self.seconds)), max(1, math.ceil(self.options.timeout_s))))

    async def run(self, job: dict, deadline: float) -> tuple:
        """(status, text) of `job` on the next free worker, by `deadline`
        (event loop time): PlanTimeout past it, its worker replaced."""
        loop = asyncio.get_running_loop()
        while True:
            try:
                worker = await asyncio.wait_for(self.idle.get(), max(0.0, deadline - loop.time()))
            except asyncio.TimeoutError:
                raise PlanTimeout(planning=False) from None
            if worker.process.is_alive():
                break
            self.log.warning("cageloop serve: an idle worker had stopped (exit code %s): replacing it",
                             worker.process.exitcode)
            self.replace_later(worker)  # and the request waits for the next free one
        self.busy += 1
        call = loop.run_in_executor(self.calls, worker.call, job)
        try:
            status, text, seconds = await asyncio.wait_for(asyncio.shield(call), max(0.0, deadline - loop.time()))
        except (asyncio.TimeoutError, asyncio.CancelledError) as exc:  # past the deadline, or the server stopping
            self.replace_later(worker)  # kills the process: its work stops, its answer is dropped
            call.add_done_callback(lambda f: f.cancelled() or f.exception())  # ends with WorkerLost, unread
            if isinstance(exc, asyncio.CancelledError):
                raise
            raise PlanTimeout(planning=True) from None
        except WorkerLost:
            worker.process.join(1)
            exitcode = worker.process.exitcode
            self.replace_later(worker)
            raise WorkerLost(f"the worker stopped (exit code {exitcode}) and was replaced") from None
        except Exception:  # the worker's state is unknown: a fresh one takes its place
            self.replace_later(worker)
            raise
        finally:
            self.busy -= 1
        self.idle.put_nowait(worker)
        self.seconds = seconds if self.seconds is None else 0.8 * self.seconds + 0.2 * seconds
        return status, text

    async def close(self) -> None:
        self.closing = True
        await asyncio.get_running_loop().run_in_executor(self.calls, self.stop_all)
        self.calls.shutdown(wait=False, cancel_futures=True)

    def stop_all(self) -> None:
        """Stop every worker (blocking); no-op when none is left."""
        self.closing = True
        workers, self.workers = list(self.workers), set()
        for worker in workers:
            worker.stop()


# ------------------------------------------------------------ the app


class ServeError(Exception):
    """An HTTP error answered as ``{"error": message}``."""

    def __init__(self, status: int, message: str, headers: dict | None = None):
        super().__init__(message)
        self.status = status
        self.message = " ".join(str(message).split())
        self.headers = headers or {}


def safe_filename(filename) -> str:
    """The upload's file name without folders, in letters, digits, '.', '-'
    and '_', its suffix in lower case; ServeError 400 for a missing name or
    a suffix no reader takes."""
    if not filename:
        raise ServeError(400, f"the file field needs a filename whose suffix names its format "
                              f"({', '.join(OBJECT_SUFFIXES)})")
    name = PurePosixPath(str(filename).replace("\\", "/")).name
    stem, suffix = os.path.splitext(name)
    suffix = suffix.lower()
    if suffix not in OBJECT_SUFFIXES:
        raise ServeError(400, f"cannot read '{name}': unsupported file type '{suffix or name}' "
                              f"(expected {', '.join(OBJECT_SUFFIXES)})")
    stem = re.sub(r"[^A-Za-z0-9._-]", "_", stem)[:64].lstrip(".") or "upload"
    return stem + suffix


def media_type(header: str | None) -> str:
    return (header or "").split(";", 1)[0].strip().lower()


async def read_body(request, limit: int) -> bytes:
    """The request's body, counted as it arrives: ServeError 413 past `limit`
    bytes (:func:`check_content_length` checks the client's Content-Length first)."""
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise ServeError(413, f"the request body is larger than this server's limit of {limit} bytes")
        chunks.append(chunk)
    return b"".join(chunks)


def check_content_length(request, limit: int) -> None:
    value = request.headers.get("content-length")
    if value is None:
        return
    if not value.strip().isdigit():
        raise ServeError(400, f"invalid Content-Length {value!r}")
    if int(value) > limit:
        raise ServeError(413, f"the request body ({int(value)} bytes) is larger than this server's limit of "
                              f"{limit} bytes")


async def upload_job(scope, body: bytes, folder: str) -> dict:
    """The job of a multipart body: its file written to `folder`, its
    other fields as options' text."""
    from starlette.datastructures import UploadFile
    from starlette.exceptions import HTTPException
    from starlette.formparsers import MultiPartException
    from starlette.requests import Request

    sent = False

    async def replay():
        nonlocal sent
        if sent:
            return {"type": "http.disconnect"}
        sent = True
        return {"type": "http.request", "body": body, "more_body": False}

    replayed = Request(scope, replay)
    try:
        form = await replayed.form(max_files=1, max_fields=len(OPTIONS), max_part_size=MAX_FORM_FIELD_BYTES)
    except (HTTPException, MultiPartException) as exc:
        raise ServeError(400, f"invalid multipart body: {getattr(exc, 'detail', None) or exc}") from None
    except Exception as exc:  # the parser's own errors on a damaged body
        raise ServeError(400, f"invalid multipart body: {one_line(exc)}") from None
    try:
        uploads = [v for _, v in form.multi_items() if isinstance(v, UploadFile)]
        fields = {}
        for key, value in form.multi_items():
            if isinstance(value, UploadFile):
                if key != "file":
                    raise ServeError(400, f"the upload goes in the field 'file', got a file in {key!r}")
                continue
            if key == "file":
                raise ServeError(400, "the field 'file' must be a file upload (with a filename)")
            if key in fields:
                raise ServeError(400, f"option {key} given twice")
            fields[key] = value
        if not uploads:
            raise ServeError(400, "a multipart request needs a file upload in the field 'file'")
        name = safe_filename(uploads[0].filename)
        data = await uploads[0].read()
    finally:
        await form.close()
    path = os.path.join(folder, name)
    await asyncio.get_running_loop().run_in_executor(None, Path(path).write_bytes, data)
    return {"kind": "upload", "path": path, "name": name, "fields": fields, "folder": folder}


def plan_openapi() -> dict:
    """The OpenAPI description of POST /plan's two bodies and its errors."""
    from ..io.shapes import DEFAULT_OBJECTS

    triple = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}
    json_types = {"int": {"type": "integer"}, "float": {"type": "number"}, "bool": {"type": "boolean"},
                  "height": {"anyOf": [{"type": "number"}, {"type": "string", "enum": ["auto"]}]},
                  "str": {"type": "string"}}
    json_types_of = {"gripper": {"anyOf": [{"type": "string"}, {"type": "object"}]},
                     "gravity": {"anyOf": [triple, {"type": "string"}]},
                     "weights": {"anyOf": [{"type": "object"}, {"type": "string"}]}}
    options = {k: {**json_types_of.get(k, json_types[kind]), "description": text}
               for k, (kind, text) in OPTIONS.items()}
    body = {
        "type": "object", "additionalProperties": False,
        "description": "exactly one of points, mesh or shape",
        "properties": {
            "points": {"type": "array", "items": triple, "description": "a point cloud, metres (N x 3)"},
            "normals": {"type": "array", "items": triple, "description": "one normal a point (optional)"},
            "mesh": {"type": "object", "required": ["vertices", "faces"], "properties": {
                "vertices": {"type": "array", "items": triple},
                "faces": {"type": "array", "items": {"type": "array", "items": {"type": "integer"},
                                                     "minItems": 3, "maxItems": 3}}}},
            "shape": {"type": "string", "enum": list(DEFAULT_OBJECTS), "description": "a bundled shape"},
            "options": {"type": "object", "additionalProperties": False, "properties": options},
        },
        "example": {"shape": "torus", "options": {"up": "none", "resolution": 40}},
    }
    form = {"type": "object", "required": ["file"], "properties": {
        "file": {"type": "string", "format": "binary",
                 "description": f"a mesh or cloud file; its suffix names its format ({', '.join(OBJECT_SUFFIXES)})"},
        **{k: {"type": "string", "description": text} for k, (_, text) in OPTIONS.items()}}}
    error = {"application/json": {"schema": {"type": "object", "properties": {"error": {"type": "string"}}}}}
    return {
        "requestBody": {"required": True, "content": {"application/json": {"schema": body},
                                                      "multipart/form-data": {"schema": form}}},
        "responses": {
            "200": {"description": "the plan JSON (schema cageloop.plan/3, docs/plan.schema.json)",
                    "content": {"application/json": {"schema": {"type": "object"}}}},
            "400": {"description": "bad input: a malformed body, an unknown or bad option, an unreadable file",
                    "content": error},
            "413": {"description": "the body is larger than the server's max_request_bytes", "content": error},
            "415": {"description": "neither application/json nor multipart/form-data", "content": error},
            "422": {"description": "resolution or points above the server's limits", "content": error},
            "500": {"description": "an internal error (one line)", "content": error},
            "503": {"description": "every worker busy and the queue full: try again after Retry-After seconds",
                    "content": error},
            "504": {"description": "no answer within the server's timeout", "content": error},
        },
    }


class OneLineErrors:
    """ASGI middleware: an exception that escapes the app answers 500
    ``{"error": ...}`` and logs one line, no traceback."""

    def __init__(self, app, log):
        self.app = app
        self.log = log

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        started = False

        async def tracked(message):
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, receive, tracked)
        except Exception as exc:
            message = f"internal error: {one_line(exc)}"
            self.log.error("cageloop serve: %s %s: %s", scope.get("method"), scope.get("path"), message)
            if not started:
                body = error_text(message).encode()
                await send({"type": "http.response.start", "status": 500,
                            "headers": [(b"content-type", b"application/json"),
                                        (b"content-length", str(len(body)).encode())]})
                await send({"type": "http.response.body", "body": body})


def create_app(options: ServeOptions, url: str = "", pool: WorkerPool | None = None, loopback: bool = True):
    """The ASGI application of ``cageloop serve`` with `options`: FastAPI,
    wrapped in :class:`OneLineErrors`. Its lifespan serves with `pool`'s
    workers (started here when `pool` has none) and stops them."""
    import logging
    from contextlib import asynccontextmanager

    from fastapi import FastAPI, Request
    from fastapi.exceptions import RequestValidationError
    from fastapi.responses import JSONResponse, Response
    from starlette.exceptions import HTTPException as StarletteHTTPException

    log = logging.getLogger("uvicorn.error")
    pool = pool or WorkerPool(options, log)

    @asynccontextmanager
    async def lifespan(app):
        if not pool.workers:
            await asyncio.get_running_loop().run_in_executor(None, pool.start)
        pool.attach()
        log.info("cageloop serve: listening on %s with %d worker(s), queue %d (OpenAPI page: %s/docs)",
                 url, options.workers, options.queue, url)
        if not loopback:
            log.warning("cageloop serve: %s is reachable from other machines, and the service has no "
                        "authentication: keep it on a trusted network", url)
        try:
            yield
        finally:
            await pool.close()

    app = FastAPI(title="cageloop", version=__version__, lifespan=lifespan,
                  description="Caging loops and cage grasps for a multi-finger hand: POST a mesh or a point "
                              "cloud to /plan, get the plan JSON (docs/formats.md).")
    app.state.pool = pool

    def error(status: int, message: str, headers: dict | None = None):
        return JSONResponse({"error": " ".join(str(message).split())}, status_code=status, headers=headers)

    @app.exception_handler(ServeError)
    async def serve_error(request, exc: ServeError):
        return error(exc.status, exc.message, exc.headers)

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request, exc):
        return error(exc.status_code, exc.detail, getattr(exc, "headers", None))

    @app.exception_handler(Exception)
    async def internal_error(request, exc):  # OneLineErrors logs it
        return error(500, f"internal error: {one_line(exc)}")

    @app.exception_handler(RequestValidationError)
    async def validation_error(request, exc):
        first = (exc.errors() or [{}])[0]
        where = ".".join(str(p) for p in first.get("loc", ()))
        return error(422, f"invalid request: {where}: {first.get('msg', 'invalid')}")

    @app.get("/health", summary="whether the server answers, and how busy it is")
    async def health():
        return {"status": "ok", "version": __version__, "workers": options.workers,
                "idle": pool.idle.qsize() if pool.idle is not None else 0, "busy": pool.busy,
                "queued": pool.queued, "limits": options.limits}

    @app.get("/grippers", summary="the built-in hand profiles")
    async def grippers():
        from ..planner.gripper import builtin_names
        from ..planner.hands import load_gripper

        out = []
        for name in builtin_names():
            hand = load_gripper(name)
            out.append({"name": hand.name, "finger_radius": hand.finger_radius, "finger_length": hand.finger_length,
                        "fingers": [f.name for f in hand.finger_layout],
                        "joints": [j.name for j in hand.joints], "tcp_offset": list(hand.tcp_offset)})
        return {"grippers": out}

    @app.post("/plan", summary="plan caging loops and grasps for a mesh or a point cloud",
              openapi_extra=plan_openapi())
    async def plan_endpoint(request: Request):
        loop = asyncio.get_running_loop()
        deadline = loop.time() + options.timeout_s
        check_content_length(request, options.max_request_bytes)
        kind = media_type(request.headers.get("content-type"))
        if kind not in JSON_TYPES + MULTIPART_TYPES:
            raise ServeError(415, f"send application/json or multipart/form-data, got {kind or 'no Content-Type'!r}")
        try:
            pool.admit()
        except PoolFull:
            seconds = pool.retry_after()
            raise ServeError(503, f"every worker is busy and the queue of {options.queue} is full: try again "
                                  f"in {seconds} s", {"Retry-After": str(seconds)}) from None
        folder = None
        try:
            try:
                body = await asyncio.wait_for(read_body(request, options.max_request_bytes),
                                              max(0.0, deadline - loop.time()))
            except asyncio.TimeoutError:
                raise ServeError(408, f"the request body did not arrive within {options.timeout_s:g} s") from None
            limits = {"max_resolution": options.max_resolution, "max_points": options.max_points}
            if kind in JSON_TYPES:
                job = {"kind": "json", "body": body, **limits}
            else:
                folder = tempfile.mkdtemp(prefix="cageloop-serve-")
                job = {**await upload_job(request.scope, body, folder), **limits}
            del body
            try:
                status, text = await pool.run(job, deadline)
            except PlanTimeout as exc:
                if exc.planning:
                    log.warning("cageloop serve: a plan ran past the timeout of %g s: its worker was stopped "
                                "and is being replaced", options.timeout_s)
                what = "the plan took" if exc.planning else "no worker became free in"
                raise ServeError(504, f"{what} longer than this server's timeout of {options.timeout_s:g} s"
                                 + ("; its worker was stopped" if exc.planning else "")) from None
            except WorkerLost as exc:
                log.error("cageloop serve: %s", exc)
                raise ServeError(500, f"internal error: {exc}") from None
        finally:
            pool.release()
            if folder is not None:
                shutil.rmtree(folder, ignore_errors=True)
        if status >= 500:
            log.error("cageloop serve: POST /plan: %s", json.loads(text)["error"])
        return Response(text, status_code=status, media_type="application/json")

    return OneLineErrors(app, log)
