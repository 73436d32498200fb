"""Grasp success under disturbance: perception error, friction, shaking.

Usage::

    python benchmarks/disturbance.py [--objects own dataset] [--methods cageloop surface topdown antipodal]
                                     [--trials 50] [--jobs 2] [--seed 0] [--out docs/results] [--quick]

Every method plans once per object in its rest frame (as Table I's
benchmark does, :mod:`cageloop.sim.trials`), then runs ``--trials`` seeded trials
under each protocol of :data:`PROTOCOLS`: the moderate protocol
(perception level 2, μ = 0.5, shaking on), one disturbance at a time moved
through its levels from it, and the hardest (level 3, μ = 0.2, shaking).
The levels are :mod:`cageloop.sim.protocol`'s, fixed before any measurement.
Each cell is the success rate over all trials of all objects, with its
95% Wilson interval. Objects: the project's own (Table I's, from
``benchmarks/grasp_success.py``) and the dataset benchmark's generated
objects (``benchmarks/dataset.py``: the first of each family, genus 0–2, in
its seeded random orientation) at 0.08 m and 0.15 m; objects that lie flat
on the table are presented on Table I's fixture for every method, so all
methods face the same scene. Writes ``disturbance.md``, ``disturbance.json``
and one PNG curve per disturbance into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from cageloop.planner.gripper import HandModel

from cageloop.planner.hands import load_gripper
from cageloop.sim import trials as sim
from cageloop.sim.protocol import SimProtocol, wilson_interval

sys.path.insert(0, str(Path(__file__).resolve().parent))
import dataset  # noqa: E402  (benchmarks/dataset.py, beside this script)
import grasp_success  # noqa: E402
from noise import library_versions  # noqa: E402
from provenance import commit  # noqa: E402

BASE = SimProtocol()
MODERATE = BASE.with_levels(perception=2, friction=1, shake=True)
HARDEST = BASE.with_levels(perception=3, friction=2, shake=True)
#: (sweep, level label, protocol): each sweep moves one disturbance from the moderate protocol
PROTOCOLS = ([("perception", f"level {k}", MODERATE.with_levels(perception=k)) for k in range(4)]
             + [("friction", f"mu {mu}", MODERATE.with_levels(friction=k)) for k, mu in enumerate((1.0, 0.5, 0.2))]
             + [("shaking", "off", MODERATE.with_levels(shake=False)), ("shaking", "on", MODERATE),
                ("hardest", "P3, mu 0.2, shaking", HARDEST)])
SIZES = (0.08, 0.15)
FAILURES = ("no grasp", "no feasible grasp", "collision on approach", "no closure", "dropped during lift",
            "slipped in the hand", "unstable simulation")
SMALL = 0.08
HAND = "bh8-282"


@dataclass
class Subject:
    """One object of the benchmark: where it comes from and what it is."""

    name: str
    source: object
    size: float | None
    mass: float | None
    probes: list
    genus: int | None
    stand: tuple | None = None


def own_subjects() -> list:
    """Table I's objects (those whose files are present)."""
    out = []
    genus = {"mug": 1, "kettle": 2, "thermos": 1, "big-lamp": 1, "small-lamp": 1, "big-pliers": 2,
             "small-pliers": 2, "fertility": 4, "kitten": 1, "yoga": 3, "tweezers": 1}
    for name, (source, size, mass, probes, stand) in grasp_success.OBJECTS.items():
        if isinstance(source, Path) and not source.is_file():
            print(f"{name}: skipped, {source} is absent", file=sys.stderr)
            continue
        source = source() if callable(source) else source
        out.append(Subject(name, source, size, mass, probes(grasp_success.scale_of(source, size)), genus.get(name),
                           stand))
    return out


def dataset_subjects(seed: int = 0, sizes=SIZES, per_family: int = 1) -> list:
    """The first `per_family` generated objects of each procedural family,
    turned by their seeded rotation, at each size."""
    out = []
    seen = {}
    for item in dataset.generate(seed, [f for f in dataset.FAMILIES if f != "ext"]):
        seen[item.family] = seen.get(item.family, 0) + 1
        if seen[item.family] > per_family:
            continue
        mesh = dataset.rotated_mesh(item, seed)
        for size in sizes:
            out.append(Subject(f"{item.name}@{size:g}", mesh, size, None, [], item.genus))
    return out


def prepare(subject: Subject):
    """The SimObject, on the fixture when it lies flat on the table."""
    obj = sim.prepare_object(subject.source, subject.size, mass=subject.mass, probes=subject.probes,
                             name=subject.name, stand=subject.stand)
    if subject.stand is None and not sim.stands(obj):
        subject.stand = grasp_success.STAND
        obj = sim.prepare_object(subject.source, subject.size, mass=subject.mass, probes=subject.probes,
                                 name=subject.name, stand=subject.stand)
    return obj


def measure(subjects, methods, trials, seed, jobs, timestep=None) -> list:
    """One record per (object, method): the grasp chosen and the successes
    and failures under every protocol (its physics step replaced by
    `timestep` seconds when given)."""
    hand = load_gripper(HAND)
    model = HandModel(hand)
    records = []
    for subject in subjects:
        t0 = time.perf_counter()
        obj = prepare(subject)
        print(f"{subject.name}: prepared in {time.perf_counter() - t0:.0f} s, mass {obj.body.mass:.3f} kg"
              + (", on the fixture" if subject.stand else ""), file=sys.stderr, flush=True)
        for method in methods:
            t1 = time.perf_counter()
            try:
                cands = sim.plan_candidates(obj, hand, method, seed)
            except Exception as exc:  # noqa: BLE001 (a planner failure is this cell's result)
                cands, planned = [], f"planning failed: {exc}"
            else:
                planned = ""
            cand, reason = sim.pick_grasp(model, obj, cands, method, none_reason=planned or "the planner found no grasp")
            record = {"object": subject.name, "genus": subject.genus, "nominal_size": subject.size,
                      "size": float(np.ptp(obj.mesh.bounds, 0).max()),
                      "mass": obj.body.mass, "fixture": subject.stand is not None, "method": method,
                      "grasp": cand.describe() if cand is not None and not reason else None, "reason": reason,
                      "plan_s": time.perf_counter() - t1, "cells": {}}
            done = {}  # protocol -> results: the sweeps share the moderate protocol
            standing = sim.stands(obj)
            for sweep, label, protocol in PROTOCOLS:
                protocol = protocol if timestep is None else replace(protocol, timestep=timestep)
                if protocol not in done:
                    motions = sim.trial_motions(trials, seed, protocol, standing)
                    done[protocol] = sim.run_trials(obj, hand, cand, reason, motions, protocol, jobs)
                results = done[protocol]
                fails = {}
                for r in results:
                    if not r.success:
                        fails[r.failure] = fails.get(r.failure, 0) + 1
                record["cells"][f"{sweep}/{label}"] = {"successes": sum(r.success for r in results),
                                                       "trials": len(results), "failures": fails}
            moderate = record["cells"]["shaking/on"]
            print(f"  {method:9s} moderate {moderate['successes']:3d}/{trials}  hardest "
                  f"{record['cells'][f'hardest/{PROTOCOLS[-1][1]}']['successes']:3d}/{trials}  "
                  f"{time.perf_counter() - t1:5.1f} s  {reason[:80] if reason else (cand.label if cand else '')}",
                  file=sys.stderr, flush=True)
            records.append(record)
    return records


def pooled(records, method, cell, keep=lambda r: True) -> tuple:
    """(successes, trials) of `method` in `cell` over the records kept."""
    rows = [r["cells"][cell] for r in records if r["method"] == method and keep(r)]
    return sum(c["successes"] for c in rows), sum(c["trials"] for c in rows)


def rate_text(successes: int, trials: int) -> str:
    if not trials:
        return "-"
    lo, hi = wilson_interval(successes, trials)
    return f"{100 * successes / trials:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}]"


def small_holed(r) -> bool:
    return (r["genus"] or 0) >= 1 and r["nominal_size"] == SMALL


def provenance() -> str:
    """'commit abc1234 (with uncommitted changes), 2026-12-24'."""
    import datetime

    return f"commit {commit()}, {datetime.date.today().isoformat()}"


def tables(records, methods, trials, command: str, measured: str = "") -> str:
    objects = sorted({r["object"] for r in records})
    lines = ["# Grasp success under disturbance", "",
             f"Measured at {measured or provenance()} with {library_versions()}. Command: `{command}`.", "",
             f"{len(objects)} objects, {trials} trials per object, method and protocol; each cell is the success "
             "rate over all trials of the objects in it with its 95% Wilson interval. Protocols "
             "(cageloop.sim.protocol): moderate = perception level 2 (σ 10 mm, 10°), μ = 0.5, shaking on; each sweep "
             "moves one disturbance from it; hardest = level 3 (20 mm, 15°), μ = 0.2, shaking.", ""]
    groups = [("all objects", lambda r: True), ("small (0.08 m) objects of genus ≥ 1", small_holed)]
    for title, keep in groups:
        count = len({r["object"] for r in records if keep(r)})
        lines += [f"## {title} ({count})", "", "| protocol | " + " | ".join(methods) + " |",
                  "|---|" + "---|" * len(methods)]
        for sweep, label, _ in PROTOCOLS:
            cell = f"{sweep}/{label}"
            lines.append(f"| {sweep}: {label} | " + " | ".join(rate_text(*pooled(records, m, cell, keep))
                                                              for m in methods) + " |")
        lines.append("")
    lines += ["## Failures, moderate protocol (trials, all objects)", "",
              "| method | " + " | ".join(FAILURES) + " |", "|---|" + "---|" * len(FAILURES)]
    for m in methods:
        counts = {}
        for r in records:
            if r["method"] == m:
                for why, k in r["cells"]["shaking/on"]["failures"].items():
                    counts[why] = counts.get(why, 0) + k
        lines.append(f"| {m} | " + " | ".join(str(counts.get(f, 0)) for f in FAILURES) + " |")
    lines.append("")
    lines += ["## Per object, moderate protocol", "",
              "| object | genus | size (m) | mass (kg) | fixture | " + " | ".join(methods) + " |",
              "|---|---|---|---|---|" + "---|" * len(methods)]
    for name in objects:
        rows = {r["method"]: r for r in records if r["object"] == name}
        first = next(iter(rows.values()))
        cells = [f"{rows[m]['cells']['shaking/on']['successes']}/{rows[m]['cells']['shaking/on']['trials']}"
                 + ("" if rows[m]["grasp"] else " (no grasp)") if m in rows else "-" for m in methods]
        lines.append(f"| {name} | {first['genus']} | {first['size']:.3f} | {first['mass']:.3f} | "
                     f"{'yes' if first['fixture'] else 'no'} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def curves(records, methods, folder: Path) -> list:
    """One PNG per sweep: success against level, one line per method, the
    Wilson interval as error bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for sweep in ("perception", "friction", "shaking"):
        levels = [(label, f"{s}/{label}") for s, label, _ in PROTOCOLS if s == sweep]
        fig, ax = plt.subplots(figsize=(5.5, 3.6), dpi=120)
        for k, method in enumerate(methods):
            stats = [pooled(records, method, cell) for _, cell in levels]
            rate = np.array([s / n if n else np.nan for s, n in stats])
            ci = np.array([wilson_interval(s, n) for s, n in stats])
            x = np.arange(len(levels)) + 0.04 * (k - (len(methods) - 1) / 2)
            ax.errorbar(x, 100 * rate, yerr=100 * np.abs(ci.T - rate), marker="o", capsize=3, label=method)
        ax.set_xticks(range(len(levels)), [label for label, _ in levels])
        ax.set_ylim(-2, 102)
        ax.set_ylabel("success (%)")
        ax.set_xlabel(sweep + (" (moderate protocol otherwise)"))
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        path = folder / f"disturbance_{sweep}.png"
        fig.savefig(path)
        plt.close(fig)
        written.append(path)
    return written


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", nargs="+", default=["own", "dataset"], choices=["own", "dataset"])
    ap.add_argument("--methods", nargs="+", default=list(sim.METHODS), choices=list(sim.METHODS))
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--jobs", type=int, default=2, help="trials run at once in separate processes")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="the mug and two dataset objects only")
    ap.add_argument("--timestep", type=float, help="physics step of every protocol, seconds (default: the "
                    "protocol's, 0.002)")
    ap.add_argument("--out", type=Path, help="folder for disturbance.md, disturbance.json and the PNG curves")
    ap.add_argument("--from-json", type=Path, metavar="FILE",
                    help="redraw the tables and curves from a disturbance.json written before (no simulation)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if args.from_json:
        saved = json.loads(args.from_json.read_text())
        records, methods = saved["records"], saved["methods"]
        text = tables(records, methods, saved["trials"], saved["command"], saved["measured"])
        print(text)
        if args.out:
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / "disturbance.md").write_text(text)
            for path in curves(records, methods, args.out):
                print(f"wrote {path}", file=sys.stderr)
        return 0
    subjects = []
    if "own" in args.objects:
        subjects += [s for s in own_subjects() if not args.quick or s.name == "mug"]
    if "dataset" in args.objects:
        found = dataset_subjects(args.seed)
        subjects += found[:2] if args.quick else found
    records = measure(subjects, args.methods, args.trials, args.seed, args.jobs, args.timestep)
    command = ("python benchmarks/disturbance.py " + " ".join(argv if argv is not None else sys.argv[1:])).strip()
    measured = provenance()
    text = tables(records, args.methods, args.trials, command, measured)
    print(text)
    print(f"total {time.perf_counter() - t0:.0f} s")
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "disturbance.md").write_text(text)
        saved = {"command": command, "measured": measured, "trials": args.trials, "methods": args.methods,
                 "seconds": round(time.perf_counter() - t0), "records": records}
        (args.out / "disturbance.json").write_text(json.dumps(saved, indent=1, default=str) + "\n")
        for path in curves(records, args.methods, args.out):
            print(f"wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
