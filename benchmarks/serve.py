"""Benchmark of ``cageloop serve``: requests per second and latency for the bundled mug.

Usage::

    python benchmarks/serve.py [--requests N] [--clients C] [--workers W] [--upload] [--resolution R]

Starts ``python -m cageloop serve --port 0`` on 127.0.0.1 with W worker
processes (default 2) and a queue that holds every client, sends one
untimed request per worker to warm the workers, then N requests (default
20) of the bundled mug at the planner's default resolution from C client
threads (default 2): the JSON body ``{"shape": "mug"}``, or with
``--upload`` the mug as an OBJ file (multipart). A latency is a request's
time from its send to the end of its answer, queueing included. Every
answer must be a plan, else the benchmark stops (exit 1); nothing is
asserted about time. The table (markdown) goes to stdout, progress to
stderr.
"""

import argparse
import http.client
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from datetime import date
from pathlib import Path

from provenance import commit, library_versions as versions_of  # benchmarks/provenance.py, beside this script

ROOT = Path(__file__).resolve().parents[1]
START_SECONDS = 300
LIBRARIES = ("numpy", "fastapi", "starlette", "uvicorn", "python-multipart")


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--requests", type=int, default=20, help="timed requests (default 20)")
    p.add_argument("--clients", type=int, default=2, help="concurrent client threads (default 2)")
    p.add_argument("--workers", type=int, default=2, help="the server's worker processes (default 2)")
    p.add_argument("--resolution", type=int, default=None, help="grid resolution (default: the planner's, 50)")
    p.add_argument("--upload", action="store_true", help="send the mug as an OBJ file instead of its name")
    args = p.parse_args(argv)
    for name in ("requests", "clients", "workers"):
        if getattr(args, name) < 1:
            p.error(f"--{name} must be at least 1")
    return args


class Server:
    """``cageloop serve`` in a subprocess, its log in a temporary file."""

    def __init__(self, workers: int, queue: int, folder: Path):
        self.log_path = folder / "server.log"
        self.log = open(self.log_path, "w")
        paths = [str(ROOT / "python"), os.environ.get("PYTHONPATH", "")]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in paths if p))
        self.process = subprocess.Popen(
            [sys.executable, "-m", "cageloop", "serve", "--host", "127.0.0.1", "--port", "0",
             "--workers", str(workers), "--queue", str(queue), "--timeout", "600"],
            stdout=self.log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env, cwd=folder)
        end = time.monotonic() + START_SECONDS
        while True:
            match = re.search(r"listening on http://127\.0\.0\.1:(\d+)", self.log_path.read_text())
            if match:
                self.port = int(match.group(1))
                return
            if self.process.poll() is not None or time.monotonic() > end:
                self.stop()
                sys.exit(f"benchmarks/serve.py: the server did not start:\n{self.log_path.read_text()}")
            time.sleep(0.2)

    def post(self, body: bytes, kind: str) -> tuple:
        """(status, answer, seconds) of POST /plan."""
        start = time.perf_counter()
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=900)
        try:
            conn.request("POST", "/plan", body=body, headers={"Content-Type": kind})
            answer = conn.getresponse()
            status, text = answer.status, answer.read()
        finally:
            conn.close()
        return status, text, time.perf_counter() - start

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(30)
            except subprocess.TimeoutExpired:
                self.process.kill()
        self.log.close()


def request_body(upload: bool, resolution: int | None, folder: Path) -> tuple:
    """(body, Content-Type) of a plan request for the bundled mug."""
    options = {} if resolution is None else {"resolution": resolution}
    if not upload:
        return json.dumps({"shape": "mug", "options": options}).encode(), "application/json"
    sys.path.insert(0, str(ROOT / "python"))
    from cageloop.io.shapes import default_object

    path = folder / "mug.obj"
    default_object("mug").export(path)
    boundary = uuid.uuid4().hex
    parts = [f'--{boundary}\r\nContent-Disposition: form-data; name="{k}"\r\n\r\n{v}\r\n'.encode()
             for k, v in options.items()]
    parts.append(f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="mug.obj"\r\n\r\n'.encode()
                 + path.read_bytes() + b"\r\n")
    parts.append(f"--{boundary}--\r\n".encode())
    return b"".join(parts), f"multipart/form-data; boundary={boundary}"


def percentile(values: list, fraction: float) -> float:
    """The nearest-rank percentile of `values`."""
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, round(fraction * len(ordered) + 0.5) - 1))]


def library_versions() -> str:
    sys.path.insert(0, str(ROOT / "python"))
    import cageloop

    return f"cageloop {cageloop.__version__}, {versions_of(LIBRARIES)}"


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        load_before = f"{os.getloadavg()[0]:.2f}"
    except OSError:
        load_before = "unknown"
    with tempfile.TemporaryDirectory(prefix="cageloop-bench-") as folder:
        folder = Path(folder)
        body, kind = request_body(args.upload, args.resolution, folder)
        print(f"starting the server ({args.workers} workers)", file=sys.stderr, flush=True)
        server = Server(args.workers, max(8, args.clients), folder)
        try:
            def one(i: int) -> float:
                status, text, seconds = server.post(body, kind)
                if status != 200 or not json.loads(text).get("loops"):
                    raise RuntimeError(f"request {i}: status {status}: {text[:300]!r}")
                print(f"request {i + 1}/{args.requests}: {seconds:.2f} s", file=sys.stderr, flush=True)
                return seconds

            with ThreadPoolExecutor(args.workers) as warm:  # one plan on each worker, untimed
                list(warm.map(lambda _: server.post(body, kind), range(args.workers)))
            start = time.perf_counter()
            with ThreadPoolExecutor(args.clients) as clients:
                latencies = list(clients.map(one, range(args.requests)))
            wall = time.perf_counter() - start
        except RuntimeError as exc:
            print(f"benchmarks/serve.py: {exc}", file=sys.stderr)
            return 1
        finally:
            server.stop()
    what = "the mug as an OBJ upload" if args.upload else 'the mug by name (`{"shape": "mug"}`)'
    resolution = args.resolution or 50
    print("| measure | value |")
    print("|:---|---:|")
    for label, value in (("requests", args.requests), ("concurrent clients", args.clients),
                         ("server workers", args.workers), ("wall time (s)", f"{wall:.1f}"),
                         ("requests per second", f"{args.requests / wall:.3f}"),
                         ("latency p50 (s)", f"{statistics.median(latencies):.2f}"),
                         ("latency p99 (s)", f"{percentile(latencies, 0.99):.2f}"),
                         ("latency min–max (s)", f"{min(latencies):.2f}–{max(latencies):.2f}")):
        print(f"| {label} | {value} |")
    print()
    print(f"Body: {what}, resolution {resolution}, the other options the planner's defaults.")
    print(f"Recorded at {commit()} on {date.today().isoformat()}: {library_versions()}, "
          f"Python {platform.python_version()}; {os.cpu_count()} CPUs, load average before the runs {load_before}.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
