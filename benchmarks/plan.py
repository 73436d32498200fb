"""Benchmark of ``cageloop.plan`` on the design notes' cases, against the
scipy port of the paper run in the same benchmark run.

Usage::

    python benchmarks/plan.py [--repeats N] [--cases fertility-50 ...] [--markdown] [--no-baseline]

Each case gets one untimed warm-up run, then ``--repeats`` timed runs
(default 5 at resolution 50, 3 at resolution 100 and above) in one warm
process. After each timed plan the straightforward scipy port of the paper
(``../shared/baseline/scipy_port.py``, beside the repository; no
tightening, stability test or grasp stage) plans the same mesh at the same
size, finger radius and resolution in a process of its own, so that both
see the same drift of a shared machine; its in-process total
(``t_total``) is compared with cageloop's in-process total. Bundled shapes
(torus, mug) are written to a temporary OBJ for the port. Without the
port's file, or with ``--no-baseline``, the port is not run and the table
says so. The table reports medians (machines are noisy), the min–max
range of the end-to-end time, the ratios of the medians, and the peak
resident memory of the benchmark's process after each case (cases in the
order given) and of the largest port run; nothing is asserted about time
limits. Progress goes to stderr, the table to stdout.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import statistics
import subprocess
import sys
import tempfile
from datetime import date
from pathlib import Path

import numpy as np

import cageloop

sys.path.insert(0, str(Path(__file__).resolve().parent))
from provenance import commit, library_versions as versions_of  # benchmarks/provenance.py, beside this script  # noqa: E402

SHARED = Path(__file__).resolve().parents[2] / "shared"
FERTILITY = SHARED / "models" / "fertility.obj"
SCIPY_PORT = SHARED / "baseline" / "scipy_port.py"
PAPER_SECONDS = 1.5  # paper, per 2K-vertex model at the same settings
LIBRARIES = ("numpy", "scipy", "trimesh", "threadpoolctl")

CASES = {
    "fertility-50": dict(source=FERTILITY, size=0.20, resolution=50),
    "fertility-100": dict(source=FERTILITY, size=0.20, resolution=100),
    "fertility-128": dict(source=FERTILITY, size=0.20, resolution=128),
    "torus-50": dict(source="torus", size=None, resolution=50),
    # the bundled mug: its loops round the handle need more than one hand
    # frame, so its "grasps" stage shows the cost of the turned frames
    "mug-50": dict(source="mug", size=None, resolution=50),
    # plan --margins: five more fits and grids of f, at r + 0.08 ... 0.48 r
    "fertility-50-margins": dict(source=FERTILITY, size=0.20, resolution=50, margins=True),
}
#: the cases run when --cases is not given (128³ takes long: ask for it)
DEFAULT_CASES = [c for c in CASES if c != "fertility-128"]
COMMON = dict(gripper="bh8-282", base_points=500, seed=0)

STAGES = ["load", "offset surface", "grasping space", "base points", "loops",
          "loops: trace", "loops: tighten and merge", "loops: stability", "loops: rope", "loops: slide", "verify",
          "grasps", "margins"]
# the paper's loop computation (design stages 1-8), which the reference
# figures time; "grasps" (stages 9-10, ranking and gripper configuration)
# comes on top of it
LOOP_STAGES = ["load", "offset surface", "grasping space", "base points", "loops"]


def parse_args(argv=None) -> argparse.Namespace:
    """Command-line options."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=None,
                   help="timed runs per case (default 5 at resolution 50, 3 at 100)")
    p.add_argument("--cases", nargs="+", choices=list(CASES), default=DEFAULT_CASES,
                   help=f"cases to run (default: all but {', '.join(sorted(set(CASES) - set(DEFAULT_CASES)))})")
    p.add_argument("--markdown", action="store_true", help="print a GitHub markdown table")
    p.add_argument("--no-baseline", action="store_true",
                   help="do not run the scipy port (quicker; no ratios)")
    args = p.parse_args(argv)
    if args.repeats is not None and args.repeats < 1:
        p.error("--repeats must be at least 1")
    return args


def check_models(cases: list) -> None:
    """Exit with code 2 and one line if a needed model file is missing."""
    for name in cases:
        source = CASES[name]["source"]
        if isinstance(source, Path) and not source.is_file():
            print(f"benchmarks/plan.py: model not found: {source} (needed by case {name})",
                  file=sys.stderr)
            sys.exit(2)


def default_repeats(resolution: int) -> int:
    """Timed runs per case when --repeats is not given."""
    return 3 if resolution >= 100 else 5


def run_once(case: dict):
    """One call of cageloop.plan for a case."""
    source = case["source"]
    return cageloop.plan(str(source), size=case["size"], resolution=case["resolution"],
                         margins=case.get("margins", False), **COMMON)


def baseline_missing(no_baseline: bool, port: Path = SCIPY_PORT) -> str:
    """Why the scipy port is not run ('' when it is)."""
    if no_baseline:
        return "scipy port not run (--no-baseline): no ratios"
    if not port.is_file():
        return f"scipy port not run: {port} not found (it lies beside the repository, in ../shared): no ratios"
    return ""


def port_mesh(case: dict, folder: Path) -> tuple:
    """(mesh file, size in metres) the port plans for a case: the model file
    at the case's size, or a bundled shape written to an OBJ in `folder` at
    its own size."""
    source = case["source"]
    if isinstance(source, Path):
        return source, case["size"]
    from cageloop.io.shapes import default_object

    mesh = default_object(source)
    path = folder / f"{source}.obj"
    if not path.exists():
        mesh.export(path)
    return path, float(np.ptp(mesh.vertices, axis=0).max())


def port_command(mesh: Path, size: float, finger_radius: float, resolution: int, port: Path = SCIPY_PORT) -> list:
    """The command that runs the port's main() on one case (its other
    settings are its defaults: finger length 0.12 m, 500 base points), then
    prints the process's peak resident memory as :func:`peak_memory_kib`
    reads it, on stderr (nothing where /proc is absent)."""
    code = "\n".join([
        f"import sys; sys.path.insert(0, {str(port.parent)!r}); import scipy_port",
        f"scipy_port.main({str(mesh)!r}, size={size!r}, r={finger_radius!r}, res={resolution!r})",
        "try:",
        "    peak = [l.split()[1] for l in open('/proc/self/status') if l.startswith('VmHWM:')]",
        "    print('peak_kib', *peak, file=sys.stderr)",
        "except OSError:",
        "    pass",
    ])
    return [sys.executable, "-c", code]


def port_seconds(output: str) -> float:
    """The port's in-process total (``t_total``, seconds) from its output,
    whose last line is JSON."""
    lines = [line for line in output.strip().splitlines() if line.strip()]
    if not lines:
        raise ValueError("the scipy port printed nothing")
    return float(json.loads(lines[-1])["t_total"])


def peak_memory_kib() -> int | None:
    """This process's peak resident memory in KiB (VmHWM of
    /proc/self/status, Linux), or None. Not getrusage: a child started by
    a large process reports that process's peak as its own."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return None


def run_port(command: list) -> tuple:
    """Run the port once: (its in-process total in seconds, its peak
    resident memory in KiB or None)."""
    done = subprocess.run(command, capture_output=True, text=True, timeout=3600,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})
    if done.returncode != 0:
        raise RuntimeError(f"the scipy port failed ({done.returncode}): {done.stderr.strip()[-500:]}")
    peak = [line.split()[1] for line in done.stderr.splitlines() if line.startswith("peak_kib ")]
    return port_seconds(done.stdout), (int(peak[-1]) if peak and peak[-1].isdigit() else None)


def run_case(name: str, repeats: int | None, baseline: bool, folder: Path) -> dict:
    """Warm up once, then time ``repeats`` runs, each followed by a run of
    the scipy port when `baseline`; return the summary of one case."""
    case = CASES[name]
    n = repeats if repeats is not None else default_repeats(case["resolution"])
    command = None
    if baseline:
        mesh, size = port_mesh(case, folder)
        command = port_command(mesh, size, cageloop.load_gripper(COMMON["gripper"]).finger_radius,
                               case["resolution"])
    print(f"{name}: warm-up", file=sys.stderr, flush=True)
    run_once(case)
    plans, port, port_memory = [], [], []
    for i in range(n):
        plans.append(run_once(case))
        line = f"{name}: run {i + 1}/{n} {plans[-1].total_seconds:.2f} s"
        if command:
            seconds, memory = run_port(command)
            port.append(seconds)
            port_memory.append(memory)
            line += f", scipy port {seconds:.2f} s"
        print(line, file=sys.stderr, flush=True)
    summary = summarise(name, plans, port)
    summary["memory"] = peak_memory_kib()
    summary["port_memory"] = max((m for m in port_memory if m is not None), default=None)
    return summary


def summarise(name: str, plans: list, port: list = ()) -> dict:
    """Median stage times, end-to-end median and range, the port's median
    and the ratios, and the counts of the last run."""
    totals = [p.total_seconds for p in plans]
    loop_totals = [sum(p.timings.get(s, 0.0) for s in LOOP_STAGES) for p in plans]
    last = plans[-1]
    out = {
        "case": name,
        "runs": len(plans),
        "stages": {s: statistics.median(p.timings.get(s, float("nan")) for p in plans) for s in STAGES},
        "total": statistics.median(totals),
        "loops_total": statistics.median(loop_totals),
        "range": (min(totals), max(totals)),
        "voxels": last.space.voxel_count,
        "bases_used": last.counts.get("bases_used"),
        "raw_loops": last.counts.get("raw_loops"),
        "loops": len(last.loops),
        "port": statistics.median(port) if port else float("nan"),
        "port_range": (min(port), max(port)) if port else None,
    }
    out["ratio"] = out["port"] / out["total"]
    out["loops_ratio"] = out["port"] / out["loops_total"]
    return out


def table_rows(results: list) -> tuple[list, list]:
    """Header and rows of the table: one row per measure, one column per case."""
    header = ["measure"] + [f"{r['case']} (n={r['runs']})" for r in results]
    rows = [[f"{s} (s)"] + [seconds(r["stages"][s]) for r in results] for s in STAGES]
    rows.append(["stages 1–8 (loops), median (s)"] + [f"{r['loops_total']:.3f}" for r in results])
    rows.append(["end to end with grasps, median (s)"] + [f"{r['total']:.3f}" for r in results])
    rows.append(["end to end, min–max (s)"] + [f"{r['range'][0]:.2f}–{r['range'][1]:.2f}" for r in results])
    rows.append(["scipy port, median (s)"] + [seconds(r["port"]) for r in results])
    rows.append(["scipy port, min–max (s)"] + [f"{r['port_range'][0]:.2f}–{r['port_range'][1]:.2f}"
                                                if r["port_range"] else "–" for r in results])
    rows.append(["port ÷ cageloop end to end"] + [times(r["ratio"]) for r in results])
    rows.append(["port ÷ cageloop stages 1–8"] + [times(r["loops_ratio"]) for r in results])
    rows.append(["peak memory, cageloop process so far (MiB)"] + [mebibytes(r.get("memory")) for r in results])
    rows.append(["peak memory, scipy port (MiB)"] + [mebibytes(r.get("port_memory")) for r in results])
    for key, label in (("voxels", "voxels in G_r"), ("bases_used", "base points used"),
                       ("raw_loops", "raw loops"), ("loops", "final loops")):
        rows.append([label] + [str(r[key]) for r in results])
    return header, rows


def seconds(value: float) -> str:
    """A stage time for the table; '–' for a stage the case does not run."""
    return "–" if np.isnan(value) else f"{value:.3f}"


def mebibytes(kib) -> str:
    """Memory for the table, MiB; '–' when not measured."""
    return "–" if kib is None else f"{kib / 1024:.0f}"


def times(value: float) -> str:
    """A ratio for the table ('4.2×'); '–' without the port."""
    return "–" if np.isnan(value) else f"{value:.1f}×"


def format_markdown(header: list, rows: list) -> str:
    """A GitHub markdown table, numbers right-aligned."""
    lines = ["| " + " | ".join(header) + " |",
             "|" + "|".join([":---"] + ["---:"] * (len(header) - 1)) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def format_plain(header: list, rows: list) -> str:
    """An aligned plain-text table, first column left, numbers right."""
    widths = [max(len(r[i]) for r in [header] + rows) for i in range(len(header))]
    def line(cells):
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths)))
    return "\n".join([line(header), "  ".join("-" * w for w in widths)] + [line(r) for r in rows])


def comparison_lines(results: list, missing: str) -> list:
    """Per case the port's median against cageloop's, and Fertility 50³
    against the paper."""
    out = []
    for r in results:
        if missing:
            break
        out.append(f"{r['case']}: the scipy port takes {r['port']:.2f} s (median of {r['runs']}), cageloop "
                   f"{r['total']:.2f} s end to end ({faster(r['ratio'])}) and {r['loops_total']:.2f} s for "
                   f"the loops, stages 1–8 ({faster(r['loops_ratio'])}).")
    if missing:
        out.append(f"Comparison: {missing}.")
    fertility = next((r for r in results if r["case"] == "fertility-50"), None)
    if fertility is not None:
        how = "faster" if fertility["loops_total"] <= PAPER_SECONDS else "slower"
        ratio = max(PAPER_SECONDS / fertility["loops_total"], fertility["loops_total"] / PAPER_SECONDS)
        out.append(f"Fertility 50³, loops (stages 1–8) {fertility['loops_total']:.2f} s: {ratio:.1f} times {how} "
                   f"than the paper ({PAPER_SECONDS:g} s per model).")
    return out


def faster(ratio: float) -> str:
    """'4.2× faster' for a ratio port ÷ cageloop of 4.2, '1.3× slower' for 0.77."""
    return f"{ratio:.1f}× faster" if ratio >= 1 else f"{1 / ratio:.1f}× slower"


def library_versions() -> str:
    """'cageloop 0.1.0, numpy 2.4.6, ...' and Python's version."""
    return f"cageloop {cageloop.__version__}, {versions_of(LIBRARIES)}, Python {platform.python_version()}"


def env_flag(name: str) -> str:
    """'NAME=value' or 'NAME not set' for an environment variable."""
    value = os.environ.get(name)
    return f"{name}={value}" if value is not None else f"{name} not set"


def machine_line(load_before: str, load_after: str) -> str:
    """CPU count, BLAS and Rust thread settings and the load before and after the runs."""
    flags = ", ".join(env_flag(v) for v in ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS", "RAYON_NUM_THREADS"))
    return (f"Machine: {os.cpu_count()} CPUs, {flags}, load average {load_before} before the runs and "
            f"{load_after} after.")


def load_average() -> str:
    """The 1-minute load average (a hint of a noisy machine), or 'unknown'."""
    try:
        return f"{os.getloadavg()[0]:.2f}"
    except (AttributeError, OSError):
        return "unknown"


def main(argv=None) -> int:
    """Run the selected cases and print the table, comparison and machine."""
    args = parse_args(argv)
    check_models(args.cases)
    missing = baseline_missing(args.no_baseline)
    if missing:
        print(f"benchmarks/plan.py: {missing}", file=sys.stderr)
    load_before = load_average()
    with tempfile.TemporaryDirectory() as folder:
        results = [run_case(name, args.repeats, not missing, Path(folder)) for name in args.cases]
    header, rows = table_rows(results)
    print(format_markdown(header, rows) if args.markdown else format_plain(header, rows))
    print()
    for line in comparison_lines(results, missing):
        print(line)
    print(machine_line(load_before, load_average()))
    command = " ".join(["python", "benchmarks/plan.py", *map(shlex.quote, sys.argv[1:] if argv is None else argv)])
    print(f"Recorded at {commit()} on {date.today().isoformat()}: {library_versions()}; `{command}`.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
