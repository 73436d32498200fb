"""Benchmark of ``cageloop.plan`` on the design notes' cases.

Usage::

    python benchmarks/plan.py [--repeats N] [--cases fertility-50 ...] [--markdown]

Each case gets one untimed warm-up run, then ``--repeats`` timed runs
(default 5 at resolution 50, 3 at resolution 100). The table reports medians
(machines are noisy) and the min–max range of the end-to-end time; nothing
is asserted about time limits. Progress goes to stderr, the table to stdout.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
from pathlib import Path

import numpy as np

import cageloop

FERTILITY = Path(__file__).resolve().parents[2] / "shared" / "models" / "fertility.obj"
SCIPY_PORT_SECONDS = 7.5  # straightforward scipy port, Fertility 50³, 2-core machine
PAPER_SECONDS = 1.5  # paper, per 2K-vertex model at the same settings

CASES = {
    "fertility-50": dict(source=FERTILITY, size=0.20, resolution=50),
    "fertility-100": dict(source=FERTILITY, size=0.20, resolution=100),
    "torus-50": dict(source="torus", size=None, resolution=50),
    # the bundled mug: its loops round the handle need more than one hand
    # frame, so its "grasps" stage shows the cost of the turned frames
    "mug-50": dict(source="mug", size=None, resolution=50),
    # plan --margins: five more fits and grids of f, at r + 0.08 ... 0.48 r
    "fertility-50-margins": dict(source=FERTILITY, size=0.20, resolution=50, margins=True),
}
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
    p.add_argument("--cases", nargs="+", choices=list(CASES), default=list(CASES),
                   help="cases to run (default: all)")
    p.add_argument("--markdown", action="store_true", help="print a GitHub markdown table")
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


def run_case(name: str, repeats: int | None) -> dict:
    """Warm up once, then time ``repeats`` runs; return the summary of one case."""
    case = CASES[name]
    n = repeats if repeats is not None else default_repeats(case["resolution"])
    print(f"{name}: warm-up", file=sys.stderr, flush=True)
    run_once(case)
    plans = []
    for i in range(n):
        plans.append(run_once(case))
        print(f"{name}: run {i + 1}/{n} {plans[-1].total_seconds:.2f} s", file=sys.stderr, flush=True)
    return summarise(name, plans)


def summarise(name: str, plans: list) -> dict:
    """Median stage times, end-to-end median and range, and the counts of the last run."""
    totals = [p.total_seconds for p in plans]
    loop_totals = [sum(p.timings.get(s, 0.0) for s in LOOP_STAGES) for p in plans]
    last = plans[-1]
    return {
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
    }


def table_rows(results: list) -> tuple[list, list]:
    """Header and rows of the table: one row per measure, one column per case."""
    header = ["measure"] + [f"{r['case']} (n={r['runs']})" for r in results]
    rows = [[f"{s} (s)"] + [seconds(r["stages"][s]) for r in results] for s in STAGES]
    rows.append(["stages 1–8 (loops), median (s)"] + [f"{r['loops_total']:.3f}" for r in results])
    rows.append(["end to end with grasps, median (s)"] + [f"{r['total']:.3f}" for r in results])
    rows.append(["end to end, min–max (s)"] + [f"{r['range'][0]:.2f}–{r['range'][1]:.2f}" for r in results])
    for key, label in (("voxels", "voxels in G_r"), ("bases_used", "base points used"),
                       ("raw_loops", "raw loops"), ("loops", "final loops")):
        rows.append([label] + [str(r[key]) for r in results])
    return header, rows


def seconds(value: float) -> str:
    """A stage time for the table; '–' for a stage the case does not run."""
    return "–" if np.isnan(value) else f"{value:.3f}"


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


def ratio_phrase(reference: float, measured: float, what: str) -> str:
    """'x.x times faster/slower than <what>' for a measured time against a reference time."""
    if measured <= reference:
        return f"{reference / measured:.1f} times faster than {what} ({reference:g} s)"
    return f"{measured / reference:.1f} times slower than {what} ({reference:g} s)"


def comparison_line(results: list) -> str:
    """The Fertility 50³ median against the scipy port and the paper."""
    r = next((r for r in results if r["case"] == "fertility-50"), None)
    if r is None:
        return "Comparison: fertility-50 not run, no comparison with the reference figures."
    return (f"Fertility 50³ median, loops (stages 1–8) {r['loops_total']:.2f} s: "
            f"{ratio_phrase(SCIPY_PORT_SECONDS, r['loops_total'], 'the scipy port')}; "
            f"{ratio_phrase(PAPER_SECONDS, r['loops_total'], 'the paper')}; "
            f"with ranking and gripper configuration {r['total']:.2f} s.")


def env_flag(name: str) -> str:
    """'NAME=value' or 'NAME not set' for an environment variable."""
    value = os.environ.get(name)
    return f"{name}={value}" if value is not None else f"{name} not set"


def machine_line(load_before: str) -> str:
    """CPU count, Python and numpy versions, BLAS settings and the load before the runs."""
    blas = ", ".join(env_flag(v) for v in ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS"))
    return (f"Machine: {os.cpu_count()} CPUs, Python {platform.python_version()}, "
            f"numpy {np.__version__}, cageloop {cageloop.__version__}, {blas}, "
            f"load average before the runs {load_before}.")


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
    load_before = load_average()
    results = [run_case(name, args.repeats) for name in args.cases]
    header, rows = table_rows(results)
    print(format_markdown(header, rows) if args.markdown else format_plain(header, rows))
    print()
    print(comparison_line(results))
    print(machine_line(load_before))
    return 0


if __name__ == "__main__":
    sys.exit(main())
