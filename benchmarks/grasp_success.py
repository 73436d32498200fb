"""The grasp-success experiment of the paper's Table I, in MuJoCo.

Usage::

    python benchmarks/grasp_success.py [--objects mug kettle ...] [--methods ...] [--trials 10] [--seed 0] [--json OUT.json]
                                       [--check-from-resampled] [--free-space]

For every object: the convex decomposition (cached; its fidelity printed),
one plan per loop method in the object's rest frame, and ``--trials``
grasp-and-lift trials (object turned by a new angle and shifted each time,
the plan moved with it; see :mod:`cageloop.sim.trials`) for cageloop, the
surface-shell loop baseline and a top-down power grasp at the centre of
mass; ``--methods scan`` adds cageloop planned from a two-view scan of the
object on its table or fixture (``cageloop scan --table``'s cameras, noise
and table: the planner knows only what the cameras saw) and executed on the true object, the paper's
unknown-object experiment (§VI-C); ``--methods noise`` adds cageloop
planned from a cloud of the object with Gaussian noise of ``--noise`` of
its size (default 0.03; the clouds of ``benchmarks/noise.py``) and executed
on the true object: whether the grasp holds where the loop has changed. Prints the table (object, size, success rates) and per object the
seconds of planning and of simulating the trials. Objects lying flat (the
pliers, tweezers, and the shared models in their files' orientation) are
presented on a fixture 25 cm above the table that lets go when the hand
lifts: on the table no hand reaches under them (``sim.prepare_object(...,
stand=...)``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import trimesh

import cageloop
from cageloop.io import shapes
from cageloop.io.clouds import Cloud
from cageloop.sim import trials as sim
from cageloop.sim.candidates import candidates_from_plan
from cageloop.sim.decompose import mug_hole_probe
from cageloop.sim.scan import scan_mesh
from noise import library_versions, noisy_cloud, plan_tuning  # benchmarks/noise.py, beside this script

MODELS = Path(__file__).resolve().parents[2] / "shared" / "models"
STAND = (0.02, 0.25)


def kettle_probe(scale=1.0):
    top = 0.12 + 0.15 * 0.12  # body height + lid (shapes.kettle defaults)
    z = top - 0.004 + 0.5 * (0.055 - 0.011)
    return (np.array([0.0, -0.03, z]) * scale, np.array([0.0, 0.03, z]) * scale)


def lamp_probe(scale=1.0):
    h = 0.30
    z = 0.5 * (0.08 * h + 0.72 * h)
    return (np.array([0.0, -0.03, z]) * scale, np.array([0.0, 0.03, z]) * scale)


# name: (source, size (m) or None, mass (kg) or None for density 600, probes(scale), stand)
OBJECTS = {
    "mug": ("mug", None, 0.30, lambda s: [], None),
    "kettle": (shapes.kettle, None, 0.80, lambda s: [kettle_probe(s)], None),
    "thermos": (shapes.thermos, None, 0.50, lambda s: [], None),
    "big-lamp": (shapes.desk_lamp, 0.35, 0.60, lambda s: [lamp_probe(s)], None),
    "small-lamp": (shapes.desk_lamp, 0.22, 0.35, lambda s: [lamp_probe(s)], None),
    "big-pliers": (shapes.pliers, 0.25, 0.30, lambda s: [], STAND),
    "small-pliers": (shapes.pliers, 0.16, 0.15, lambda s: [], STAND),
    "fertility": (MODELS / "fertility.obj", 0.20, None, lambda s: [], STAND),
    "kitten": (MODELS / "kitten.obj", 0.15, None, lambda s: [], STAND),
    "yoga": (MODELS / "yoga.obj", 0.25, None, lambda s: [], STAND),
    "tweezers": (MODELS / "tweezers.obj", 0.15, None, lambda s: [], STAND),
}


#: The benchmark's own methods besides sim.METHODS: cageloop from a scan,
#: and from a noisy cloud (``--noise`` of the size, default NOISE_LEVEL).
SCAN_METHOD = "scan"
NOISE_METHOD = "noise"
NOISE_LEVEL = 0.03


def scanned_candidates(obj, seed: int, clearance=None, tuning=None) -> list:
    """Candidates (rest frame) of cageloop planned from a two-view scan
    (front and back cameras, 30° above the object, Kinect-like depth noise:
    :func:`cageloop.sim.scan.scan_mesh`'s defaults with gravity −z) of the
    object where it waits for the hand: the cameras see the table, under it
    or under its fixture, and the scan records the table's plane; `seed`
    seeds the scan and the plan; `clearance` (metres or None) and `tuning`
    (:class:`cageloop.Tuning` or None) are cageloop.plan's."""
    scan = scan_mesh(obj.mesh, views=2, seed=seed, table=0.0 if obj.stand is None else float(obj.stand[1]))
    plan = cageloop.plan(scan.to_cloud(), gripper="bh8-282", seed=seed,  # simulate()'s default hand
                         clearance=clearance, tuning=tuning)
    return candidates_from_plan(plan, "cageloop", np.eye(4))


def noisy_candidates(obj, seed: int, level: float = NOISE_LEVEL, clearance=None, tuning=None) -> list:
    """Candidates (rest frame) of cageloop planned from the noise
    benchmark's cloud of the resting object (:func:`noise.noisy_cloud`:
    area-uniform samples with isotropic Gaussian noise of σ = `level` × its
    size, no normals; the paper's Fig. 8); `seed` seeds the samples, the
    noise and the plan; `clearance` and `tuning` as for :func:`scanned_candidates`."""
    plan = cageloop.plan(Cloud(noisy_cloud(obj.mesh, level, seed)), gripper="bh8-282", seed=seed,
                         clearance=clearance, tuning=tuning)
    return candidates_from_plan(plan, "cageloop", np.eye(4))


def scale_of(source, size):
    if size is None:
        return 1.0
    mesh = source if isinstance(source, trimesh.Trimesh) else trimesh.load(str(source), force="mesh")
    return size / float(mesh.extents.max())


def run(names, trials, seed, methods, noise=NOISE_LEVEL, clearance=None, tuning=None):
    """Rows of the table and every trial's record; `clearance` (metres or
    None) is passed to every cageloop plan (not the surface baseline's),
    `tuning` (:class:`cageloop.Tuning` or None) to every plan."""
    rows, details = [], {}
    for name in names:
        source, size, mass, probes, stand = OBJECTS[name]
        if isinstance(source, Path) and not source.is_file():
            print(f"{name}: skipped, {source} is absent", file=sys.stderr)
            continue
        if callable(source):
            source = source()
        t0 = time.perf_counter()
        obj = sim.prepare_object(source, size, mass=mass, probes=probes(scale_of(source, size)), name=name,
                                 stand=stand)
        prep = time.perf_counter() - t0
        row = {"object": name, "size": float(np.ptp(obj.mesh.bounds, axis=0).max()), "mass": obj.body.mass,
               "prepare_s": prep}
        for method in methods:
            if method in (SCAN_METHOD, NOISE_METHOD):
                t1 = time.perf_counter()
                cands = (scanned_candidates(obj, seed, clearance, tuning) if method == SCAN_METHOD
                         else noisy_candidates(obj, seed, noise, clearance, tuning))
                plan_s = time.perf_counter() - t1
                res = sim.simulate(None, method="cageloop", trials=trials, seed=seed, obj=obj, candidates=cands)
                res.timings["plan"] = plan_s
            else:
                extra = {"clearance": clearance} if clearance is not None and method == "cageloop" else {}
                res = sim.simulate(None, method=method, trials=trials, seed=seed, obj=obj, tuning=tuning, **extra)
            row[method] = res.success_rate
            row[f"{method}_plan_s"] = res.timings["plan"]
            row[f"{method}_sim_s"] = res.timings["simulate"]
            fails = {}
            for t in res.trials:
                if not t.success:
                    fails[t.failure] = fails.get(t.failure, 0) + 1
            row[f"{method}_failures"] = fails
            row[f"{method}_loop"] = res.trials[0].loop if res.trials else {}
            details[f"{name}/{method}"] = res.to_dict()
            print(f"{name:13s} {method:9s} {100 * res.success_rate:5.0f}%  plan {res.timings['plan']:5.1f} s  "
                  f"{trials} trials {res.timings['simulate']:5.1f} s  {fails or ''}  loop {row[f'{method}_loop']}",
                  file=sys.stderr, flush=True)
        row["fidelity"] = dict(obj.fidelity)
        rows.append(row)
    return rows, details


def table(rows, methods, trials, noise=NOISE_LEVEL, clearance=None) -> str:
    head = {"cageloop": "cageloop", "surface": "surface loops", "topdown": "top-down", "antipodal": "antipodal",
            SCAN_METHOD: "cageloop from a 2-view scan", NOISE_METHOD: f"cageloop from a cloud, noise {noise:g}"}
    timed = "cageloop" in methods  # the timing columns are those of cageloop on the mesh
    lines = [f"Grasp success over {trials} trials per object and method (MuJoCo, BH8-282 model)", "",
             f"Measured with {library_versions()}."
             + ("" if clearance is None else f" Every cageloop plan with --clearance {clearance:g}."), "",
             "| object | size (m) | mass (kg) | " + " | ".join(head[m] for m in methods)
             + (" | cageloop plan (s) | 10 trials simulated (s) |" if timed else " |"),
             "|---|---|---|" + "---|" * len(methods) + ("---|---|" if timed else "")]
    for r in rows:
        times = f" {r['cageloop_plan_s']:.1f} | {r['cageloop_sim_s'] * 10 / trials:.1f} |" if timed else ""
        lines.append(f"| {r['object']} | {r['size']:.3f} | {r['mass']:.3f} | "
                     + " | ".join(f"{100 * r[m]:.0f}%" for m in methods) + " |" + times)
    if rows:
        lines.append("| **average** | | | " + " | ".join(f"**{100 * np.mean([r[m] for r in rows]):.0f}%**"
                                                    for m in methods) + (" | | |" if timed else " |"))
    lines += ["", "Convex decomposition (CoACD) fidelity", "",
              "| object | parts | volume error | symmetric volume error | Hausdorff (mm) | mean distance (mm) "
              "| hole probes | chosen loop points inside parts |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        f = r["fidelity"]
        probes = "convex, not decomposed" if f.get("convex") else (
            f"{f['probes'] - len(f['probes_blocked'])} of {f['probes']} open" if f.get("probes") else "none")
        lines.append(f"| {r['object']} | {f['parts']} | {100 * f.get('volume_error', float('nan')):+.1f}% | "
                     f"{100 * f.get('symmetric_volume_error', float('nan')):.1f}% | {1000 * f['hausdorff']:.1f} | "
                     f"{1000 * f['mean_distance']:.2f} | {probes} | {f.get('chosen_loop_points_inside_parts', '-')} |")
    lines += ["", "Failures (counts over the trials)", ""]
    for r in rows:
        lines.append(f"- {r['object']}: " + "; ".join(f"{m}: {r[f'{m}_failures'] or 'none'}" for m in methods))
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", nargs="+", default=list(OBJECTS), choices=list(OBJECTS))
    ap.add_argument("--methods", nargs="+", default=list(sim.METHODS),
                    choices=list(sim.METHODS) + [SCAN_METHOD, NOISE_METHOD],
                    help=f"default: {' '.join(sim.METHODS)}; '{SCAN_METHOD}': cageloop planned from a two-view scan; "
                         f"'{NOISE_METHOD}': from a cloud with Gaussian noise of --noise of the size")
    ap.add_argument("--noise", type=float, default=NOISE_LEVEL,
                    help=f"σ of the '{NOISE_METHOD}' method's cloud, a fraction of the object's size "
                         f"(default {NOISE_LEVEL})")
    ap.add_argument("--clearance", type=float, metavar="M",
                    help="plan every cageloop method (mesh, scan, noisy cloud) with cageloop plan --clearance M "
                         "(metres; the surface baseline as always)")
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", help="also write every trial's record here")
    ap.add_argument("--check-from-resampled", action="store_true",
                    help="plan with LoopParams.check_from_resampled (off by default; see docs/results/noise.md)")
    ap.add_argument("--free-space", action="store_true",
                    help="fit every scan with cageloop.Tuning.free_space on (by default only scans that record "
                         "their table, which these do; see docs/results/noise.md)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if not 0.0 < args.noise < 1.0:
        ap.error(f"--noise must be a fraction of the size between 0 and 1, got {args.noise}")
    rows, details = run(args.objects, args.trials, args.seed, args.methods, args.noise, args.clearance,
                        plan_tuning(args.check_from_resampled, args.free_space))
    print(table(rows, args.methods, args.trials, args.noise, args.clearance))
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "trials": details}, indent=1, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
