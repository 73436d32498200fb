"""cageloop serve, tested as a client sees it: the real server runs as a
subprocess (``python -m cageloop serve --port 0`` on 127.0.0.1) and gets
real HTTP requests from the standard library's client. Every answer is
checked, every error is JSON with one line, the server answers /health
after each, and its log holds no traceback. A bounded load test (40
plans from 8 client threads) prints its latency percentiles and the
server's memory at its start and end.

The tests that start a server skip when FastAPI, uvicorn or
python-multipart is missing (``pip install cageloop[serve]``)."""

import http.client
import importlib.util
import json
import os
import re
import statistics
import subprocess
import sys
import threading
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
MISSING = [name for name in ("fastapi", "uvicorn", "multipart") if importlib.util.find_spec(name) is None]
needs_serve = pytest.mark.skipif(
    bool(MISSING), reason=f"needs {', '.join('python-multipart' if m == 'multipart' else m for m in MISSING)} "
                          "(pip install cageloop[serve])")
#: Seconds a server may take to start its workers (each plans a warm-up).
START_SECONDS = 180
SMALL = {"up": "none", "resolution": 30}  # the torus's loops, free-floating, in about 2 s
TINY = {"resolution": 16, "base_points": 50, "up": "none"}  # the sphere in well under a second
#: The load test: requests, client threads, and how much the server
#: process's memory may grow over them (MiB): a leak of the request bodies
#: or plans (about 0.1 MiB each) over 40 requests stays below it only if
#: it is small.
LOAD_REQUESTS, LOAD_CLIENTS, RSS_GROWTH_MIB = 40, 8, 20
#: A worker's memory levels off after some 20 plans of the torus (about
#: 235 MiB, measured over 60 in a row): one past this bound is leaking.
WORKER_RSS_MIB = 400
TRACEBACK = "Traceback (most recent call last)"


def environment(**extra) -> dict:
    return dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p), **extra)


class Server:
    """``cageloop serve`` in a subprocess, its output in a log file."""

    def __init__(self, folder: Path, *options: str):
        folder.mkdir(parents=True, exist_ok=True)
        self.log_path = folder / "server.log"
        self.tmp = folder / "tmp"  # the server's TMPDIR: uploads only, deleted after each
        self.tmp.mkdir(exist_ok=True)
        self.log = open(self.log_path, "w")
        self.process = subprocess.Popen(
            [sys.executable, "-m", "cageloop", "serve", "--host", "127.0.0.1", "--port", "0", *options],
            stdout=self.log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, cwd=folder,
            env=environment(TMPDIR=str(self.tmp)), start_new_session=True)
        self.port = self._wait_for_port()
        self._wait_for_health()

    def _wait_for_port(self) -> int:
        end = time.monotonic() + START_SECONDS
        while time.monotonic() < end:
            match = re.search(r"listening on http://127\.0\.0\.1:(\d+)", self.log_path.read_text())
            if match:
                return int(match.group(1))
            if self.process.poll() is not None:
                raise AssertionError(f"cageloop serve ended with {self.process.returncode}:\n{self.text()}")
            time.sleep(0.2)
        self.stop()
        raise AssertionError(f"cageloop serve did not start within {START_SECONDS} s:\n{self.text()}")

    def _wait_for_health(self) -> None:
        end = time.monotonic() + 30
        while True:
            try:
                if self.request("GET", "/health", timeout=5)[0] == 200:
                    return
            except OSError:
                if time.monotonic() > end:
                    raise
            time.sleep(0.2)

    def text(self) -> str:
        return self.log_path.read_text()

    def request(self, method: str, path: str, body: bytes | None = None, headers: dict | None = None,
                timeout: float = 300, chunked: bool = False) -> tuple:
        """(status, headers, body bytes) of one request on a connection of its own."""
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=timeout)
        try:
            if chunked:
                pieces = (body[i:i + 65536] for i in range(0, len(body), 65536))
                conn.request(method, path, body=pieces, headers=headers or {}, encode_chunked=True)
            else:
                conn.request(method, path, body=body, headers=headers or {})
            answer = conn.getresponse()
            return answer.status, {k.lower(): v for k, v in answer.getheaders()}, answer.read()
        finally:
            conn.close()

    def get(self, path: str) -> tuple:
        status, headers, body = self.request("GET", path)
        return status, json.loads(body)

    def post_json(self, doc, timeout: float = 300) -> tuple:
        """(status, headers, parsed answer) of POST /plan with a JSON body."""
        body = doc if isinstance(doc, bytes) else json.dumps(doc).encode()
        status, headers, answer = self.request("POST", "/plan", body, {"Content-Type": "application/json"},
                                               timeout=timeout)
        return status, headers, json.loads(answer)

    def post_file(self, name: str, data: bytes, fields: dict | None = None) -> tuple:
        body, kind = multipart(name, data, fields or {})
        status, headers, answer = self.request("POST", "/plan", body, {"Content-Type": kind})
        return status, headers, json.loads(answer)

    def rss_kib(self) -> int:
        """The server process's resident memory (VmRSS), KiB."""
        return vm_rss(self.process.pid)

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(10)
        self.log.close()


def vm_rss(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError(f"no VmRSS for process {pid}")


def children(pid: int) -> list:
    """The worker processes of the server: its children (those of any of
    its threads) but multiprocessing's resource tracker."""
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            pids = [int(c) for c in (task / "children").read_text().split()]
        except FileNotFoundError:  # a thread that ended
            continue
        for child in pids:
            try:
                command = Path(f"/proc/{child}/cmdline").read_bytes()
            except FileNotFoundError:
                continue
            if b"resource_tracker" not in command:
                out.append(child)
    return sorted(out)


def wait_until_gone(pid: int) -> None:
    """Until process `pid` has ended: a zombie whose threads have all
    exited (until then the kernel does not report it to its parent)."""
    end = time.monotonic() + 10
    while time.monotonic() < end:
        try:
            tasks = list(Path(f"/proc/{pid}/task").iterdir())
            if len(tasks) == 1 and (tasks[0] / "stat").read_text().rsplit(")", 1)[1].split()[0] == "Z":
                return
        except FileNotFoundError:
            return
        time.sleep(0.01)
    raise AssertionError(f"process {pid} did not end")


def multipart(name: str, data: bytes, fields: dict) -> tuple:
    """(body, Content-Type) of a multipart/form-data upload: a file in the
    field ``file`` and one text field per option."""
    boundary = uuid.uuid4().hex
    parts = []
    for key, value in fields.items():
        parts.append(f'--{boundary}\r\nContent-Disposition: form-data; name="{key}"\r\n\r\n{value}\r\n'.encode())
    parts.append(f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="{name}"\r\n'
                 f'Content-Type: application/octet-stream\r\n\r\n'.encode() + data + b"\r\n")
    parts.append(f"--{boundary}--\r\n".encode())
    return b"".join(parts), f"multipart/form-data; boundary={boundary}"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """The default server: 2 workers, a queue of 8."""
    s = Server(tmp_path_factory.mktemp("serve"))
    yield s
    s.stop()


@pytest.fixture(scope="module")
def limited(tmp_path_factory):
    """One worker, no queue, 1 MiB bodies, 1000 points, a 5 s timeout."""
    s = Server(tmp_path_factory.mktemp("serve-limited"), "--workers", "1", "--queue", "0",
               "--max-request-mb", "1", "--max-points", "1000", "--timeout", "5")
    yield s
    s.stop()


def check_plan(doc: dict, loops: bool = True) -> None:
    """A plan document whose loops carry real grasps."""
    assert doc["schema"] == "cageloop.plan/3", doc.get("error")
    assert "total" in doc["timings"]
    if loops:
        assert doc["loops"], doc["message"]
    for loop in doc["loops"]:
        assert len(loop["points"]) >= 3 and loop["length"] > 0
        grasp = loop["grasp"]
        pose = grasp["pose_stamped"]
        assert pose["header"]["frame_id"] == doc["frame_id"]
        assert set(pose["pose"]["position"]) == {"x", "y", "z"}
        q = pose["pose"]["orientation"]
        assert abs(q["x"] ** 2 + q["y"] ** 2 + q["z"] ** 2 + q["w"] ** 2 - 1) < 1e-6
        joints = grasp["joint_state"]["wrapped"]
        assert len(joints["name"]) == len(joints["position"]) > 0


def check_error(status: int, answer: dict, expected: int, *words: str) -> None:
    assert status == expected, answer
    assert set(answer) == {"error"}, answer
    message = answer["error"]
    assert message and "\n" not in message and TRACEBACK not in message
    for word in words:
        assert word in message, message


def check_serving(s: Server) -> None:
    """/health answers and the log holds no traceback."""
    status, health = s.get("/health")
    assert status == 200 and health["status"] == "ok"
    assert TRACEBACK not in s.text()


# ---------------------------------------------------------------- the default server


@needs_serve
def test_health(server):
    status, health = server.get("/health")
    assert status == 200
    import cageloop

    assert health["status"] == "ok" and health["version"] == cageloop.__version__
    assert health["workers"] == 2 and health["queued"] == 0 and health["busy"] == 0
    assert health["limits"] == {"queue": 8, "max_request_bytes": 50 * 1024**2, "max_resolution": 120,
                                "max_points": 2_000_000, "timeout_s": 120.0}
    assert len(children(server.process.pid)) == 2


@needs_serve
def test_grippers(server):
    from cageloop.planner.gripper import builtin_names
    from cageloop.planner.hands import load_gripper

    status, answer = server.get("/grippers")
    assert status == 200
    assert [g["name"] for g in answer["grippers"]] == builtin_names()
    for g in answer["grippers"]:
        hand = load_gripper(g["name"])
        assert (g["finger_radius"], g["finger_length"]) == (hand.finger_radius, hand.finger_length)
        assert g["fingers"] == [f.name for f in hand.finger_layout] and len(g["joints"]) > 0


@needs_serve
def test_the_openapi_page_and_description(server):
    status, headers, page = server.request("GET", "/docs")
    assert status == 200 and b"swagger" in page.lower()
    status, spec = server.get("/openapi.json")
    assert status == 200
    body = spec["paths"]["/plan"]["post"]["requestBody"]["content"]
    assert set(body) == {"application/json", "multipart/form-data"}
    assert "file" in body["multipart/form-data"]["schema"]["properties"]
    assert {"/health", "/grippers"} <= set(spec["paths"])


@needs_serve
def test_a_plan_of_the_bundled_torus_is_the_plan_cageloop_makes(server):
    import cageloop

    status, headers, doc = server.post_json({"shape": "torus", "options": SMALL})
    assert status == 200 and headers["content-type"] == "application/json"
    check_plan(doc)
    assert doc["input"] == {"source": "torus", "kind": "mesh"}
    local = json.loads(cageloop.plan("torus", **SMALL).to_json(timings=False))
    served = {k: v for k, v in doc.items() if k != "timings"}
    assert served == local


@needs_serve
def test_a_plan_of_the_mug_uploaded_as_an_obj_file(server, tmp_path):
    from cageloop.io.shapes import default_object

    path = tmp_path / "mug.obj"
    default_object("mug").export(path)
    status, _, doc = server.post_file("mug.obj", path.read_bytes(),
                                      {"resolution": "30", "frame_id": "base_link", "seed": "1"})
    assert status == 200, doc
    check_plan(doc)
    assert doc["input"] == {"source": "mug.obj", "kind": "mesh"}
    assert doc["frame_id"] == "base_link" and doc["options"]["resolution"] == 30 and doc["options"]["seed"] == 1
    assert list(server.tmp.iterdir()) == []  # the upload's temporary folder is gone


@needs_serve
def test_a_plan_of_a_scanned_cloud_uploaded_as_a_ply_file(server, tmp_path):
    from cageloop.io.clouds import write_cloud
    from cageloop.io.shapes import default_object
    from cageloop.sim.scan import scan_mesh

    path = tmp_path / "mug-scan.ply"
    write_cloud(path, scan_mesh(default_object("mug"), views=2, stride=2, table=0.0).to_cloud())
    status, _, doc = server.post_file(path.name, path.read_bytes(), {"resolution": "30"})
    assert status == 200, doc
    check_plan(doc)
    assert doc["input"] == {"source": "mug-scan.ply", "kind": "cloud"}


@needs_serve
def test_the_python_client_of_docs_serve_md_runs(server, tmp_path):
    """The page's client, pointed at the test's server, plans the bundled
    mug and the mug's two-camera scan (written as the page says) and
    prints each best grasp's PoseStamped and JointState contents."""
    page = (ROOT / "docs" / "serve.md").read_text(encoding="utf-8")
    code = re.search(r"^```python\n(.*?)^```", page, re.S | re.M).group(1)
    assert "http://127.0.0.1:8000" in code and len(code.strip().splitlines()) <= 20
    code = code.replace("http://127.0.0.1:8000", f"http://127.0.0.1:{server.port}")
    scan = subprocess.run([sys.executable, "-m", "cageloop", "scan", "mug", "--table", "0", "--out", "mug-scan.xyz",
                           "--quiet"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert scan.returncode == 0, scan.stderr
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert len(lines) == 2
    for line in lines:
        assert "'frame_id': 'base_link'" in line and "'position'" in line and "'name'" in line


@needs_serve
def test_a_plan_of_a_point_cloud_sent_as_json_arrays(server):
    import trimesh
    from cageloop.io.shapes import default_object

    sphere = default_object("sphere")
    points, faces = trimesh.sample.sample_surface(sphere, 3000, seed=0)
    normals = sphere.face_normals[faces]
    status, _, doc = server.post_json({"points": points.tolist(), "normals": normals.tolist(),
                                       "options": {"resolution": 30}})
    assert status == 200, doc
    check_plan(doc)
    assert doc["input"]["kind"] == "cloud" and doc["object"]["cloud"]["points"] == 3000


def nan_points() -> bytes:
    rows = [[0.0, 0.0, 0.0], [float("nan"), 0.0, 0.1], [0.1, 0.0, 0.0]]
    return json.dumps({"points": rows}).encode()  # NaN as JavaScript writes it


BAD_JSON = [
    ("malformed JSON", b'{"points": [[0, 0', 400, ["invalid JSON"]),
    ("not an object", b"[1, 2, 3]", 400, ["JSON object"]),
    ("unknown option", {"shape": "torus", "options": {"resolutoin": 30}}, 400, ["'resolutoin'"]),
    ("unknown key", {"shape": "torus", "colour": "red"}, 400, ["'colour'"]),
    ("resolution above the limit", {"shape": "torus", "options": {"resolution": 121}}, 422, ["121", "120"]),
    ("NaN in points", nan_points(), 400, ["NaN"]),
    ("infinity in points", b'{"points": [[0, 0, 1e999], [0, 1, 0], [1, 0, 0]]}', 400, ["not finite"]),
    ("empty points", {"points": []}, 400, ["empty"]),
    ("ragged points", {"points": [[0, 0, 0], [1, 1]]}, 400, ["rows of 3"]),
    ("two sources", {"shape": "torus", "points": [[0, 0, 0]]}, 400, ["exactly one"]),
    ("unknown shape", {"shape": "/etc/passwd"}, 400, ["bundled shapes"]),
    ("a profile file on the server", {"shape": "torus", "options": {"gripper": "/etc/hand.toml"}}, 400,
     ["built-in profiles"]),
    ("faces out of range", {"mesh": {"vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "faces": [[0, 1, 3]]}},
     400, ["index"]),
    ("the planner's own check", {"shape": "torus", "options": {"seed": -1}}, 400, ["seed must be"]),
    ("a bad frame", {"shape": "torus", "options": {"frame": "camera"}}, 400, ["frame"]),
]


@needs_serve
@pytest.mark.parametrize("what, body, expected, words", BAD_JSON, ids=[b[0] for b in BAD_JSON])
def test_a_bad_json_request_answers_a_json_error(server, what, body, expected, words):
    status, _, answer = server.post_json(body)
    check_error(status, answer, expected, *words)
    check_serving(server)


@needs_serve
@pytest.mark.parametrize("name, fields, expected, words", [
    ("notes.txt", {}, 400, ["'.txt'", ".obj"]),
    ("mug.obj", {"resolutoin": "30"}, 400, ["'resolutoin'"]),
    ("mug.obj", {"resolution": "fine"}, 400, ["resolution", "whole number"]),
    ("mug.obj", {"resolution": "500"}, 422, ["500"]),
    ("cloud.xyz", {}, 400, ["cloud.xyz"]),  # a mesh's text is not an XYZ cloud; no temporary path in the message
    ("empty.obj", {}, 400, ["empty.obj"]),
], ids=["wrong suffix", "unknown option", "bad value", "resolution above the limit", "unreadable file",
        "empty file"])
def test_a_bad_upload_answers_a_json_error(server, name, fields, expected, words):
    data = b"" if name.startswith("empty") else b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3 4 5\n"
    status, _, answer = server.post_file(name, data, fields)
    check_error(status, answer, expected, *words)
    assert str(server.tmp) not in answer["error"]
    assert list(server.tmp.iterdir()) == []
    check_serving(server)


@needs_serve
def test_other_bad_requests_answer_json_errors(server):
    status, _, body = server.request("POST", "/plan", b"x", {"Content-Type": "text/plain"})
    check_error(status, json.loads(body), 415, "application/json")
    status, _, body = server.request("GET", "/nowhere")
    check_error(status, json.loads(body), 404)
    status, _, body = server.request("GET", "/plan")
    check_error(status, json.loads(body), 405)
    body, kind = b"--x\r\nbroken", "multipart/form-data; boundary=x"
    status, _, answer = server.request("POST", "/plan", body, {"Content-Type": kind})
    check_error(status, json.loads(answer), 400)
    check_serving(server)


@needs_serve
def test_a_bounded_load_of_small_plans(server):
    """40 plans of the torus at resolution 30 from 8 client threads: every
    answer a plan, none an error; the latencies are printed, and the
    server process's memory after them is within RSS_GROWTH_MIB of its start,
    and each worker's below WORKER_RSS_MIB."""
    body = {"shape": "torus", "options": SMALL}
    for _ in range(2):  # the first requests allocate what the server keeps (buffers, caches)
        assert server.post_json(body)[0] == 200
    before = server.rss_kib()
    workers_before = {pid: vm_rss(pid) for pid in children(server.process.pid)}

    def one(_):
        start = time.perf_counter()
        status, _, doc = server.post_json(body)
        return status, doc, time.perf_counter() - start

    start = time.perf_counter()
    with ThreadPoolExecutor(LOAD_CLIENTS) as clients:
        results = list(clients.map(one, range(LOAD_REQUESTS)))
    wall = time.perf_counter() - start
    for status, doc, _ in results:
        assert status == 200, doc
        check_plan(doc)
    after = server.rss_kib()
    workers_after = {pid: vm_rss(pid) for pid in children(server.process.pid)}
    latencies = sorted(seconds for _, _, seconds in results)
    p50 = statistics.median(latencies)
    p99 = latencies[min(len(latencies) - 1, round(0.99 * (len(latencies) - 1)))]
    print(f"\nload: {LOAD_REQUESTS} plans (torus, resolution 30) from {LOAD_CLIENTS} clients in {wall:.1f} s "
          f"({LOAD_REQUESTS / wall:.2f} requests/s): latency p50 {p50:.2f} s, p99 {p99:.2f} s; server RSS "
          f"{before / 1024:.1f} -> {after / 1024:.1f} MiB; workers' RSS "
          + ", ".join(f"{workers_before[p] / 1024:.0f} -> {workers_after.get(p, 0) / 1024:.0f} MiB"
                      for p in workers_before))
    assert set(workers_after) == set(workers_before)  # no worker died or was replaced
    assert (after - before) / 1024 <= RSS_GROWTH_MIB
    assert max(workers_after.values()) / 1024 <= WORKER_RSS_MIB
    check_serving(server)


@needs_serve
def test_workers_killed_while_idle_are_replaced(server):
    """The kernel's OOM killer, or an operator, ends the workers: the next
    request waits for their replacements and is served."""
    killed = children(server.process.pid)
    assert len(killed) == 2
    for pid in killed:
        os.kill(pid, 9)
        wait_until_gone(pid)
    status, _, doc = server.post_json({"shape": "sphere", "options": TINY})
    assert status == 200, doc
    end = time.monotonic() + START_SECONDS
    while server.get("/health")[1]["idle"] != 2:
        assert time.monotonic() < end, "the killed workers were not replaced"
        time.sleep(0.2)
    assert not set(children(server.process.pid)) & set(killed)
    assert "an idle worker had stopped" in server.text()
    check_serving(server)


# ---------------------------------------------------------------- the limited server


@needs_serve
def test_a_body_over_the_size_limit_answers_413(limited):
    big = b'{"points": [' + b"[0.0, 0.0, 0.0], " * 70_000 + b"[0, 0, 0]]}"  # 1.2 MB, the limit 1 MiB
    assert len(big) > 1024**2
    for chunked in (False, True):  # the Content-Length checked, or the bytes counted as they come
        status, _, body = limited.request("POST", "/plan", big, {"Content-Type": "application/json"},
                                          chunked=chunked)
        check_error(status, json.loads(body), 413, "1048576")
        check_serving(limited)
    data = b"v 0 0 0\n" * 150_000
    status, _, answer = limited.post_file("big.obj", data)
    check_error(status, answer, 413)
    check_serving(limited)


@needs_serve
def test_more_points_than_the_limit_answer_422(limited, tmp_path):
    points = np.random.default_rng(0).normal(size=(1001, 3))
    status, _, answer = limited.post_json({"points": points.tolist()})
    check_error(status, answer, 422, "1001", "1000")
    mesh = {"vertices": points.tolist(), "faces": [[0, 1, 2]]}
    status, _, answer = limited.post_json({"mesh": mesh})
    check_error(status, answer, 422, "1001", "1000")
    np.save(tmp_path / "cloud.npy", points)
    status, _, answer = limited.post_file("cloud.npy", (tmp_path / "cloud.npy").read_bytes())
    check_error(status, answer, 422, "'cloud.npy'", "1001 points", "1000")
    assert list(limited.tmp.iterdir()) == []
    check_serving(limited)


@needs_serve
def test_a_full_queue_answers_503_and_a_plan_past_the_timeout_504(limited):
    """One worker, no queue, 5 s: a slow plan (the free-floating sphere at
    resolution 115, about 8 s) holds the worker, a second request meanwhile answers
    503 with Retry-After, and the slow one answers 504 at 5 s; its worker
    is killed and replaced, and the next plan is served."""
    slow = {"shape": "sphere", "options": {"resolution": 115, "up": "none"}}
    first = {}

    def send():
        first["start"] = time.perf_counter()
        first["answer"] = limited.post_json(slow)
        first["seconds"] = time.perf_counter() - first["start"]

    thread = threading.Thread(target=send)
    worker = children(limited.process.pid)
    thread.start()
    end = time.monotonic() + 10
    while limited.get("/health")[1]["busy"] != 1:
        assert time.monotonic() < end, "the slow plan did not reach the worker"
        time.sleep(0.05)
    status, headers, answer = limited.post_json(slow)
    check_error(status, answer, 503, "busy")
    assert int(headers["retry-after"]) >= 1
    thread.join(60)
    status, _, answer = first["answer"]
    check_error(status, answer, 504, "timeout of 5 s")
    assert first["seconds"] < 8
    end = time.monotonic() + START_SECONDS
    while limited.get("/health")[1]["idle"] != 1:  # the replacement warms up
        assert time.monotonic() < end, "no worker replaced the stopped one"
        time.sleep(0.2)
    assert children(limited.process.pid) != worker
    status, _, doc = limited.post_json({"shape": "sphere", "options": TINY})
    assert status == 200, doc
    check_plan(doc, loops=False)
    assert "its worker was stopped" in limited.text()
    check_serving(limited)


@needs_serve
def test_a_worker_that_dies_while_planning_answers_500_and_is_replaced(limited):
    first = {}
    thread = threading.Thread(target=lambda: first.update(answer=limited.post_json(
        {"shape": "sphere", "options": {"resolution": 115, "up": "none"}})))
    thread.start()
    end = time.monotonic() + 10
    while limited.get("/health")[1]["busy"] != 1:
        assert time.monotonic() < end, "the plan did not reach the worker"
        time.sleep(0.05)
    (worker,) = children(limited.process.pid)
    os.kill(worker, 9)
    thread.join(30)
    status, _, answer = first["answer"]
    check_error(status, answer, 500, "exit code -9", "replaced")
    end = time.monotonic() + START_SECONDS
    while limited.get("/health")[1]["idle"] != 1:
        assert time.monotonic() < end, "no worker replaced the dead one"
        time.sleep(0.2)
    status, _, doc = limited.post_json({"shape": "sphere", "options": TINY})
    assert status == 200, doc
    check_serving(limited)
