"""The interactive page in a real browser: Debian's headless Chromium loads
the page written by ``cageloop plan --html`` with the network cut off,
reports no JavaScript error, fetches nothing, and renders a scene that is
not blank.

Chromium comes from Debian (``apt-get install -y chromium``; ``.ci/run``
installs it). Where it is absent the test installs it when it runs as root
with apt-get, else it is skipped with a reason. JavaScript errors are seen
without extra packages: a copy of the page gets a small script first in its
head that records ``window.onerror``, unhandled rejections and
``console.error`` calls, and after loading writes them, the resources
fetched and what plotly drew into a ``<pre id="cageloop-probe">`` that
``--dump-dom`` prints.
"""

import html
import json
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from cageloop.cli.main import main

FAST = ["--fixture", "0.05", "--resolution", "30", "--base-points", "100", "--quiet"]

#: Headless, software WebGL (SwiftShader), nothing from the network, a fresh
#: profile per run (added by run_chromium).
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--disable-extensions", "--disable-dev-shm-usage", "--mute-audio",
         "--host-resolver-rules=MAP * ~NOTFOUND", "--window-size=1200,900", "--virtual-time-budget=15000"]

PROBE = """<script>
(function () {
  var errors = [];
  window.addEventListener("error", function (e) {
    errors.push("error: " + (e.message || (e.target && (e.target.src || e.target.href)) || "resource"));
  }, true);
  window.addEventListener("unhandledrejection", function (e) { errors.push("unhandled rejection: " + e.reason); });
  var original = console.error;
  console.error = function () {
    errors.push("console.error: " + Array.prototype.join.call(arguments, " "));
    return original.apply(console, arguments);
  };
  window.addEventListener("load", function () {
    setTimeout(function () {
      var plot = document.getElementById("cageloop-plan");
      var out = document.createElement("pre");
      out.id = "cageloop-probe";
      out.textContent = JSON.stringify({
        errors: errors,
        fetched: performance.getEntriesByType("resource").map(function (r) { return r.name; })
          .filter(function (n) { return !/^(data|blob|file):/.test(n); }),
        plotly: typeof window.Plotly,
        svg: document.querySelectorAll(".main-svg").length,
        canvases: document.querySelectorAll(".gl-container canvas").length,
        traces: plot && plot.data ? plot.data.length : -1,
        legend: document.querySelectorAll(".legend .traces").length,
        webgl_message: /WebGL is not supported/i.test(document.body.innerText)
      });
      document.body.appendChild(out);
    }, 3000);
  });
})();
</script>
"""


def find_chromium():
    """Path of Debian's chromium, installing it (root with apt-get, ten
    minutes at most) when absent; None when it cannot be had."""
    for name in ("chromium", "/usr/bin/chromium"):
        path = shutil.which(name)
        if path:
            return path
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        return None
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    try:
        subprocess.run(["apt-get", "update", "-q"], env=env, capture_output=True, timeout=300, check=True)
        subprocess.run(["apt-get", "install", "-y", "-q", "chromium"], env=env, capture_output=True,
                       timeout=600, check=True)
    except (subprocess.SubprocessError, OSError):
        return None
    return shutil.which("chromium")


@pytest.fixture(scope="module")
def chromium():
    path = find_chromium()
    if path is None:
        pytest.skip("needs Debian's chromium (apt-get install -y chromium): not installed and could not be installed")
    return path


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """The HTML page of a small torus plan."""
    out = tmp_path_factory.mktemp("page") / "torus.html"
    assert main(["plan", "torus", *FAST, "--out", str(out.with_suffix(".json")), "--html", str(out)]) == 0
    return out


def run_chromium(binary: str, *args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    """Chromium with FLAGS and a fresh profile folder, removed afterwards."""
    profile = tempfile.mkdtemp(prefix="cageloop-chromium-")
    try:
        return subprocess.run([binary, *FLAGS, f"--user-data-dir={profile}", *args], capture_output=True,
                              text=True, timeout=timeout, stdin=subprocess.DEVNULL)
    finally:
        shutil.rmtree(profile, ignore_errors=True)


def probe(binary: str, page: Path, extra: str = "") -> dict:
    """Load a probed copy of `page` (with `extra` HTML appended to its
    body) and return what the probe recorded."""
    text = page.read_text(encoding="utf-8")
    assert text.count("<head>") == 1
    text = text.replace("<head>", "<head>" + PROBE, 1).replace("</body>", extra + "</body>", 1)
    probed = page.with_name(f"probed-{page.name}")
    probed.write_text(text, encoding="utf-8")
    proc = run_chromium(binary, "--dump-dom", probed.as_uri())
    found = re.search(r'<pre id="cageloop-probe">(.*?)</pre>', proc.stdout, re.S)
    assert found, f"the probe did not report (chromium exit {proc.returncode}): {proc.stderr[-2000:]}"
    return json.loads(html.unescape(found.group(1)))


def test_page_loads_without_javascript_errors_and_fetches_nothing(chromium, page):
    report = probe(chromium, page)
    assert report["errors"] == []
    assert report["fetched"] == []
    assert report["plotly"] == "object"
    assert report["svg"] >= 1 and report["canvases"] >= 1 and not report["webgl_message"]
    doc = json.loads(page.with_suffix(".json").read_text())
    loops = len(doc["loops"])
    # object, S_r, base points, saddles, the table (the torus is held above one), one per loop, hand and frame per grasp
    grasps = sum(1 for l in doc["loops"] if "grasp" in l)
    table = 1 if doc["scene"]["support"] is not None else 0
    assert table == 1
    assert report["traces"] == 4 + table + loops + 2 * grasps
    assert report["legend"] == report["traces"]


def test_the_probe_sees_a_javascript_error(chromium, page):
    """The harness is not blind: a failing script is reported."""
    report = probe(chromium, page, "<script>cageloopNoSuchFunction();</script>")
    assert any("cageloopNoSuchFunction" in e for e in report["errors"])


def test_screenshot_shows_the_scene(chromium, page, tmp_path):
    from matplotlib.image import imread

    shot = tmp_path / "shot.png"
    proc = run_chromium(chromium, f"--screenshot={shot}", page.as_uri())
    assert shot.is_file(), f"no screenshot (chromium exit {proc.returncode}): {proc.stderr[-2000:]}"
    image = imread(str(shot))[:, :, :3]
    assert image.shape[:2] == (900, 1200)
    assert image.std() > 0.05
    # the 3-D scene (left three quarters, below the title) is drawn, not only the legend
    scene = image[120:850, 20:880]
    drawn = (scene < 0.9).any(axis=2)  # not the white background
    assert drawn.mean() > 0.15, f"only {drawn.mean():.1%} of the scene area is drawn"
    assert len(np.unique((scene * 15).round().reshape(-1, 3), axis=0)) > 50  # shaded, many colours
