"""The paper's noise experiment (Fig. 8, top row) on point clouds.

Usage::

    python benchmarks/noise.py [--models torus fertility ...] [--levels 0.01 0.03 ...]
                               [--figure out/noise.png] [--markdown] [--smoothing L ...]
                               [--seeds 0 1 2] [--no-symmetry] [--min-margin M]
                               [--check-from-resampled] [--free-space]
    python benchmarks/noise.py --margins [--models ...] [--markdown]
    python benchmarks/noise.py --slack [--seeds 0 1 2 3 4 5] [--markdown]
    python benchmarks/noise.py --seed-spread [--models ...] [--seeds 0 1 2 3 4 5] [--markdown]
    python benchmarks/noise.py --verdicts [--models ...] [--levels 0.01 0.03] [--seeds ...] [--markdown]

For every model (the torus, core radius 0.05 m and tube 0.02 m, and the
shared models at 0.20 m) the pipeline runs on

- the clean mesh (the reference),
- clouds of 20,000 area-uniform samples of the mesh with isotropic Gaussian
  noise of σ = level × the object's size (its longest bounding-box extent),
  without normals (cageloop estimates and orients them),
- a two-view scan (``cageloop scan``'s defaults: front and back cameras at
  0.8 m, 30° above the object, structured-light depth noise; shared models
  with y up and their front toward +z, as OBJ files have them),

every plan with gravity along −up (−y for the shared models, −z for the
torus): the scene the cameras see is the scene the hand lifts in, and the
ranking's tilt term needs the same up (with −z, every loop round Fertility's
upright figure is a vertical one, tilt ≈ 1, and the near-ties between its
loops are decided by the seed),

and prints one row per model and input, medians over the seeds
(``--seeds``, default 0 1 2: noise, samples and planner all change): points,
the cloud's noise as the planner estimates it (``object.cloud.noise``, mm)
and in how many seeds the plan warned that the cloud is noisy, loops found, the best loop's length,
its clearance from the true mesh (smallest distance, mm, against r − one
voxel), and its distance to the clean mesh's best loop: the symmetric mean
closest-point distance between the two polylines over the object's size
(``Δ best``), and the same to the nearest of the clean mesh's loops
(``Δ nearest``: a noisy plan may rank another loop of the clean set first),
and the distance of the clean best loop to the nearest loop of the noisy
plan (``Δ found``: whether the loop survives the noise, whatever the ranking);
``Δ best ≤ 0.05`` counts the seeds where the issue's bound holds, and the
"min clearance all" column is the worst over every loop of every seed;
"hand into true mesh" is how deep the best loop's wrapped hand, posed from
what the planner knew, reaches into the true mesh (worst seed; the
planner's own check allows half the finger radius).
Each seed's noisy runs are compared with the clean mesh planned with the
same seed.
On the torus every meridian is the same loop, so there the distances are
taken after turning the loop about the z-axis onto the reference's azimuth.
Likewise a loop and its mirror image in a plane of symmetry of the true
mesh are the same grasp: every distance is the smallest over the clean
loops' mirror images in the mesh's symmetry planes (principal planes
through its centroid that map it onto itself to ``SYMMETRY_TOLERANCE`` of
its size, measured from 5,000 samples: the Tweezers' two arms, the front
and back of Fertility and Tucano, the torus's three; Kitten and Yoga have
none, their mirror images are 0.02 of their size or more away).

``--margins`` measures how close each clean mesh's best loop is to being
closed: the planner runs on the clean mesh with the finger radius grown by
1–6 mm, and the table gives Δ found of the clean best loop (≤ 0.05: still
there). A fitted surface that errs outward by δ narrows the grasping space
as a finger δ thicker does, so this is the accuracy a cloud's fit needs to
keep that loop. The last column is the same loop's ``margin`` as
``cageloop plan --margins`` measures it (the loop kept in place, f fitted
again at r + 1 … 6 mm: :func:`cageloop.planner.pipeline.measure_margins`), and the
part that loop wraps: the width and length (mm) of the mesh's section in
the loop's plane inside the loop (a torus meridian wraps the tube: 40 × 40).

``--seed-spread`` measures how much of Δ best the seed alone explains: each
clean mesh is planned with every seed of ``--seeds`` and the table gives
Δ best between the best loops of every pair (median, largest, how many
pairs exceed the issue's 0.05), their lengths and the part they wrap. Where
loops nearly tie in score, the seed (base points, RBF centres) decides
which is first, with no noise at all.

``--verdicts`` shows where each best loop went in the other plans of its
seed: for the best loop of the clean mesh, of each noise level and of the
scan, one row, and per plan the loop within ``VERDICT_MATCH`` of the size
(the issue's bound) that is nearest to it, among the loops reported and
those the stability probe dropped (:attr:`cageloop.Plan.unstable`): its
rank, or "dropped", and the probe's largest shortening (the shortest of
its shifted copies, small and girth shifts, relative to the loop:
:func:`cageloop.stages.loops.probe_stability`), or "–" when no loop is that
near. A loop whose shortening sits near the probe's thresholds is a
marginal one: its verdict, and with it the best loop, can flip with the
seed or the noise, and the row shows it.

``--slack`` measures how much noise a passage of known width takes: tori
with core radius 0.05 m whose hole is wider than the finger's diameter by
2 × ``SLACKS`` (tube 0.05 − r − slack), each as clouds of 20,000 samples with
isotropic Gaussian noise of σ = ``SLACK_SIGMAS``. A row gives the slack, the
clean torus's best-loop margin (``cageloop plan --margins``), per σ in how
many seeds the best loop links the core circle (the loop through the hole;
the column head gives the median noise the planner estimated at that σ),
the smallest clearance of any loop of any seed from the true torus (mm)
and r − one voxel.

The figure shows the first seed's cloud of each run (grey) with its best
loop (red) and the clean mesh's best loop (blue, dashed), each panel in a
cube of the cloud's extent. Progress goes to stderr, the table to stdout.
``--smoothing`` repeats the cloud runs with RBF smoothing λ (metres, see
:func:`cageloop.surface.offset.solve_rbf`) to measure its effect.
``--check-from-resampled`` plans every run (any of the tables) with
:attr:`cageloop.stages.loops.LoopParams.check_from_resampled`, the tightening
convergence check that is measured but not yet the default, and
``--free-space`` fits the scans with :attr:`cageloop.Tuning.free_space` on (the
bounds of f where the cameras saw empty space; by default only scans that
record their table get them, and this benchmark's scans float, with no
table): both reach every plan as its ``tuning`` (:func:`plan_tuning`).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import sys
import time
from pathlib import Path

import numpy as np
import trimesh
from matplotlib.path import Path as MplPath
from scipy.spatial import ConvexHull, cKDTree

import cageloop
from cageloop.core.topology import circle, linking_number
from cageloop.io.clouds import Cloud
from cageloop.io.meshes import load_mesh
from cageloop.io.shapes import torus
from cageloop.planner.grasp import ObjectDistance, wrapped_penetration
from cageloop.planner.gripper import HandModel
from cageloop.planner.hands import load_gripper
from cageloop.planner.pipeline import Tuning
from cageloop.sim.scan import scan_mesh
from cageloop.stages.loops import LoopParams

sys.path.insert(0, str(Path(__file__).resolve().parent))
import provenance  # noqa: E402  (benchmarks/provenance.py, beside this script)

MODELS_DIR = Path(__file__).resolve().parents[2] / "shared" / "models"
SHARED = ["fertility", "kitten", "yoga", "tweezers", "tucano"]
LEVELS = [0.01, 0.03, 0.05, 0.07]
SAMPLES = 20000
OBJ_UP, OBJ_FRONT = (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
#: mean distance (over the size) from a mesh of its samples mirrored in a
#: plane, below which the plane is a symmetry: the exact torus gives
#: 0.0008-0.0014 (faceting), the symmetric models 0.0014-0.0035, Kitten and
#: Yoga 0.021 and more
SYMMETRY_TOLERANCE = 0.005
DEFAULT_FIGURE = str(Path(__file__).resolve().parents[1] / "out" / "noise.png")


def parse_args(argv=None) -> argparse.Namespace:
    """Command-line options."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--models", nargs="+", default=["torus"] + SHARED, help="torus and/or shared model names")
    p.add_argument("--levels", nargs="+", type=float, default=LEVELS, help="noise as fractions of the size")
    p.add_argument("--figure", default=DEFAULT_FIGURE,
                   help="PNG to write (default out/noise.png in the checkout, out/slack.png with --slack; "
                        "'' for none)")
    p.add_argument("--smoothing", nargs="*", type=float, default=[], help="also run clouds with these λ (m)")
    p.add_argument("--markdown", action="store_true", help="print a GitHub markdown table")
    p.add_argument("--no-symmetry", action="store_true",
                   help="compare loops as they are, not also with the mirror images of the clean loops")
    p.add_argument("--margins", action="store_true",
                   help="instead of the noise table, print how much the finger radius can grow on each clean "
                        "mesh before its best loop is lost (seed 0)")
    p.add_argument("--slack", action="store_true",
                   help="instead of the noise table, print in how many seeds the loop through a torus's hole "
                        "survives noise, by the hole's slack and the noise σ")
    p.add_argument("--seed-spread", action="store_true",
                   help="instead of the noise table, print how far each clean mesh's best loop moves between "
                        "the seeds (Δ best between the clean plans of every pair of --seeds)")
    p.add_argument("--verdicts", action="store_true",
                   help="instead of the noise table, print where each plan's best loop is in the other plans of "
                        "its seed (rank, or dropped by the stability probe) and the probe's shortening")
    p.add_argument("--perturb", type=float, nargs="+", metavar="RMS",
                   help="instead of the noise table, plan each clean mesh displaced along its normals by a "
                        "smooth random field of these RMS amplitudes (metres, e.g. 0.00025 0.0005 0.001) and "
                        "count the seeds whose best loop stays within 0.05 of the clean mesh's")
    p.add_argument("--min-margin", type=float, metavar="M",
                   help="plan every run with cageloop plan --min-margin M (metres): loops with less margin are "
                        "ranked after the others")
    p.add_argument("--clearance", type=float, metavar="M",
                   help="plan every run, the clean mesh's too, with cageloop plan --clearance M (metres): the "
                        "loops keep r + M from the fit (docs/results/noise.md, \"A clearance for every input\")")
    p.add_argument("--free-space", action="store_true",
                   help="fit every scan with cageloop.Tuning.free_space on (bounds of f where the cameras saw empty "
                        "space; by default only scans that record their table, and these have none: docs/results/noise.md)")
    p.add_argument("--check-from-resampled", action="store_true",
                   help="plan with LoopParams.check_from_resampled (tightening's convergence check of each "
                        "level taken from the loop as resampled for it; off by default, see docs/results/noise.md)")
    p.add_argument("--rows", metavar="FILE",
                   help="also write every run's numbers (one row per model, input and seed, before the medians) "
                        "to this JSON file, to combine seed sets or count seeds")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2],
                   help="seeds of the samples, noise and plans; every run is repeated for each and the "
                        "table gives medians (default 0 1 2)")
    return p.parse_args(argv)


def model(name: str):
    """(mesh in metres, size option used, up, front) of a benchmark model."""
    if name == "torus":
        return torus(0.05, 0.02), None, (0.0, 0.0, 1.0), (0.0, -1.0, 0.0)
    path = MODELS_DIR / f"{name}.obj"
    if not path.is_file():
        print(f"benchmarks/noise.py: model not found: {path}", file=sys.stderr)
        sys.exit(2)
    size = 0.25 if name == "tucano" else 0.20
    return load_mesh(path, size=size).mesh, size, OBJ_UP, OBJ_FRONT


def noisy_cloud(mesh, level: float, seed: int) -> np.ndarray:
    """SAMPLES area-uniform samples (n, 3) of the mesh with isotropic
    Gaussian noise of σ = level × the longest extent."""
    points, _ = trimesh.sample.sample_surface(mesh, SAMPLES, seed=seed)
    rng = np.random.default_rng(seed + 1)
    return points + rng.normal(scale=level * float(mesh.extents.max()), size=points.shape)


def polyline_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric mean closest-point distance (m) between closed polylines
    a (n, 3) and b (m, 3): the vertices of each against the other's
    densified segments."""
    def dense(p):
        q = np.roll(p, -1, axis=0)
        t = np.linspace(0, 1, 8, endpoint=False)[None, :, None]
        return (p[:, None, :] + t * (q - p)[:, None, :]).reshape(-1, 3)

    return 0.5 * (cKDTree(dense(b)).query(a)[0].mean() + cKDTree(dense(a)).query(b)[0].mean())


@functools.lru_cache(maxsize=None)
def symmetry_planes(name: str) -> tuple:
    """mirror_planes of a benchmark model, found once however many seeds run."""
    return tuple(mirror_planes(model(name)[0]))


def mirror_planes(mesh) -> list:
    """Planes of symmetry of the mesh as (point (3,), unit normal (3,)):
    those of its principal planes through the samples' centroid that map it
    onto itself to SYMMETRY_TOLERANCE of its size."""
    samples, _ = trimesh.sample.sample_surface(mesh, 5000, seed=0)
    centre = samples.mean(axis=0)
    _, axes = np.linalg.eigh(np.cov((samples - centre).T))
    planes = []
    for normal in axes.T:
        mirrored = mirror(samples, (centre, normal))
        if trimesh.proximity.closest_point(mesh, mirrored)[1].mean() <= SYMMETRY_TOLERANCE * mesh.extents.max():
            planes.append((centre, normal))
    return planes


def mirror(points: np.ndarray, plane) -> np.ndarray:
    """Points (n, 3) reflected in plane = (point, unit normal)."""
    centre, normal = plane
    return points - 2.0 * ((points - centre) @ normal)[:, None] * normal


def images(loop: np.ndarray, planes) -> list:
    """The loop (n, 3) and its mirror images in the planes."""
    return [loop] + [mirror(loop, plane) for plane in planes]


def turned_onto(loop: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """The loop (n, 3) turned about the z-axis so its centroid's azimuth is the reference's."""
    ang = lambda p: np.arctan2(p[:, 1].mean(), p[:, 0].mean())
    a = ang(reference) - ang(loop)
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    return loop @ rot.T


def measure(name, label, mesh, plan, reference, cloud_points, seconds, planes=()) -> dict:
    """One table row; `planes` are the mesh's symmetry planes (see mirror_planes)."""
    size = float(mesh.extents.max())
    need = plan.gripper.finger_radius - plan.space.spacing
    row = dict(model=name, input=label, points=len(cloud_points), loops=len(plan.loops),
               length=float("nan"), clearance=float("nan"), need=need, d_best=float("nan"),
               d_near=float("nan"), d_found=float("nan"), seconds=seconds, best=None, cloud=cloud_points,
               all_clear=float("nan"), noise=(plan.object.cloud_info or {}).get("noise", float("nan")),
               warned=bool(plan.warnings), hand_depth=float("nan"))
    if plan.loops:
        row["hand_depth"] = hand_depth_in(mesh, plan)
        best = plan.loops[0].points
        row["best"] = best
        row["length"] = plan.loops[0].length
        row["clearance"] = float(trimesh.proximity.closest_point(mesh, best)[1].min())
        row["all_clear"] = min(float(trimesh.proximity.closest_point(mesh, l.points)[1].min()) for l in plan.loops)
        if reference:
            apart = functools.partial(loop_apart, name, planes=planes, size=size)
            row["d_best"] = apart(best, reference[0].points)
            row["d_near"] = min(apart(best, r.points) for r in reference)
            row["d_found"] = min(apart(l.points, reference[0].points) for l in plan.loops)
    return row


def loop_apart(name: str, loop: np.ndarray, ref: np.ndarray, planes=(), size: float = 1.0) -> float:
    """The benchmark's distance between loops (n, 3) and ref (m, 3): the
    symmetric mean closest-point distance to the nearest of ref's mirror
    images in `planes`, over `size` (on the torus after turning the loop
    onto each image's azimuth: every meridian is the same loop)."""
    align = turned_onto if name == "torus" else (lambda l, r: l)
    return min(polyline_distance(align(loop, im), im) for im in images(ref, planes)) / size


def hand_depth_in(mesh: trimesh.Trimesh, plan) -> float:
    """Metres the wrapped hand of the plan's best loop reaches into `mesh`
    (0 when clear): the planner's interference check of the fingers
    (cageloop.planner.grasp.check_interference) made against the true mesh."""
    return wrapped_penetration(plan.loops[0].grasp, HandModel(plan.gripper), ObjectDistance(mesh.vertices, mesh),
                               exact_within=np.inf)


def run_model(name: str, levels, smoothing, seed: int, symmetry: bool = True, min_margin=None,
              clearance=None, tuning: Tuning = Tuning()) -> list:
    """All runs of one model; `min_margin` and `clearance` (metres or
    None) and `tuning` are passed to every plan, the clean mesh's too."""
    mesh, size, up, front = model(name)
    rows = []
    t = time.perf_counter()
    gravity = tuple(-u for u in up)
    plan_with = functools.partial(cageloop.plan, seed=seed, gravity=gravity, up="none", min_margin=min_margin,
                                  clearance=clearance, tuning=tuning)
    clean = plan_with(mesh)
    planes = symmetry_planes(name) if symmetry else ()
    rows.append(measure(name, "mesh", mesh, clean, clean.loops, mesh.vertices, time.perf_counter() - t, planes))
    print(f"{name} (seed {seed}): mesh, {len(clean.loops)} loops", file=sys.stderr, flush=True)
    for level in levels:
        cloud = noisy_cloud(mesh, level, seed)
        for lam in [None, *smoothing]:
            t = time.perf_counter()
            if lam is None:
                plan = plan_with(Cloud(cloud))
                label = f"noise {level:.2f}"
            else:  # the same plan with another smoothing λ (metres)
                plan = plan_with(Cloud(cloud), tuning=smoothed(tuning, lam / float(np.ptp(cloud, axis=0).max())))
                label = f"noise {level:.2f} λ={lam:g}"
            rows.append(measure(name, label, mesh, plan, clean.loops, cloud, time.perf_counter() - t, planes))
            print(f"{name}: {label}, {len(plan.loops)} loops", file=sys.stderr, flush=True)
    scan = scan_mesh(mesh, views=2, seed=seed, up=up, front=front)
    t = time.perf_counter()
    plan = plan_with(scan.to_cloud())
    rows.append(measure(name, "scan, 2 views", mesh, plan, clean.loops, scan.points, time.perf_counter() - t,
                        planes))
    print(f"{name}: two-view scan, {len(plan.loops)} loops", file=sys.stderr, flush=True)
    return rows


def smoothed(tuning: Tuning, fraction: float) -> Tuning:
    """`tuning` with every cloud's fit smoothed by λ = `fraction` × its
    size, its strays filtered or not (:class:`cageloop.surface.offset.FitParams`)."""
    fit = dataclasses.replace(tuning.fit, cloud_smoothing=fraction, filtered_cloud_smoothing=fraction)
    return dataclasses.replace(tuning, fit=fit)


COLUMNS = ["model", "input", "points", "noise est. (mm)", "warned", "loops", "best length (m)", "clearance (mm)",
           "r − voxel (mm)", "min clearance all (mm)", "hand into true mesh (mm)", "Δ best / size", "Δ best ≤ 0.05", "Δ nearest / size",
           "Δ found / size", "time (s)"]
NUMERIC = ["points", "noise", "loops", "length", "clearance", "need", "all_clear", "d_best", "d_near", "d_found",
           "seconds"]


def aggregate(rows) -> list:
    """One row per (model, input): medians over the seeds of every number,
    taken over the seeds that give one (a run with no loop has no length,
    clearance or Δ; ``loops`` counts every seed), the smallest of ``all_clear``
    (the worst clearance of any loop in any seed), the largest
    ``hand_depth``, the number of seeds
    whose Δ best is at most 0.05 (``within``) and the first seed's loops
    and cloud for the figure."""
    groups = {}
    for r in rows:
        groups.setdefault((r["model"], r["input"]), []).append(r)
    out = []
    for (model_name, label), runs in groups.items():
        row = dict(runs[0])
        for key in NUMERIC:
            values = np.array([r[key] for r in runs], dtype=float)
            row[key] = float(np.median(values)) if np.isfinite(values).all() else (
                float(np.median(values[np.isfinite(values)])) if np.isfinite(values).any() else float("nan"))
        clear = [r["all_clear"] for r in runs if r["all_clear"] == r["all_clear"]]
        row["all_clear"] = min(clear) if clear else float("nan")
        depth = [r["hand_depth"] for r in runs if r["hand_depth"] == r["hand_depth"]]
        row["hand_depth"] = max(depth) if depth else float("nan")
        row["within"] = f"{sum(1 for r in runs if r['d_best'] <= 0.05)}/{len(runs)}"
        row["warned"] = f"{sum(1 for r in runs if r['warned'])}/{len(runs)}"
        out.append(row)
    return out


def cells(row) -> list:
    """Formatted cells of one row."""
    f = lambda v, fmt: "–" if v != v else format(v, fmt)
    return [row["model"], row["input"], f(row["points"], ".0f"), f(row["noise"] * 1000, ".2f"),
            row.get("warned", "–"), f(row["loops"], ".0f"), f(row["length"], ".4f"),
            f(row["clearance"] * 1000, ".1f"), f(row["need"] * 1000, ".1f"), f(row["all_clear"] * 1000, ".1f"),
            f(row["hand_depth"] * 1000, ".1f"), f(row["d_best"], ".4f"), row.get("within", "–"), f(row["d_near"], ".4f"), f(row["d_found"], ".4f"),
            f(row["seconds"], ".1f")]


#: Libraries whose versions the tables depend on (printed with them).
MEASURED_WITH = ("numpy", "scipy", "trimesh", "mujoco", "coacd")


def library_versions(names=MEASURED_WITH) -> str:
    """:func:`provenance.library_versions` of `names` (Table I moved when a
    fresh machine installed newer libraries)."""
    return provenance.library_versions(names)


def print_table(rows, markdown: bool) -> None:
    """The noise table on stdout, after the libraries it was measured with."""
    print(f"Measured with {library_versions()}.\n")
    print_rows(COLUMNS, [cells(r) for r in rows], markdown)


def print_rows(header: list, rows: list, markdown: bool) -> None:
    """A table of strings on stdout: GitHub markdown, or aligned columns."""
    if markdown:
        print("| " + " | ".join(header) + " |")
        print("|" + "|".join("---" for _ in header) + "|")
        for r in rows:
            print("| " + " | ".join(r) + " |")
        return
    table = [header] + rows
    widths = [max(len(r[i]) for r in table) for i in range(len(header))]
    for r in table:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))


def draw(rows, path: str) -> None:
    """Fig. 8-like grid: a row per model, a column per input; each panel
    the first seed's cloud (grey), its best loop (red) and the clean mesh's
    best loop (blue, dashed, on top), in a cube so loops keep their shape."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    models = list(dict.fromkeys(r["model"] for r in rows))
    inputs = list(dict.fromkeys(r["input"] for r in rows if "λ" not in r["input"]))
    height = 2.6 * len(models) + 0.9  # inches: the rows, the title and the legend
    fig = plt.figure(figsize=(2.6 * len(inputs), height))
    ref = {r["model"]: r["best"] for r in rows if r["input"] == "mesh"}
    for i, m in enumerate(models):
        for j, label in enumerate(inputs):
            row = next((r for r in rows if r["model"] == m and r["input"] == label), None)
            ax = fig.add_subplot(len(models), len(inputs), i * len(inputs) + j + 1, projection="3d")
            ax.set_axis_off()
            if row is None:
                continue
            pts = np.asarray(row["cloud"])
            pts = pts[np.random.default_rng(0).permutation(len(pts))[:2500]]
            ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], s=1.5, c="0.3", alpha=0.35, linewidths=0)
            for loop, colour, style in ((row["best"], "tab:red", "-"), (ref.get(m), "tab:blue", "--")):
                if loop is not None:
                    closed = np.vstack([loop, loop[:1]])
                    ax.plot(closed[:, 0], closed[:, 1], closed[:, 2], color=colour, ls=style, lw=1.4)
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            c, h = (lo + hi) / 2, (hi - lo).max() / 2
            ax.set_xlim(c[0] - h, c[0] + h), ax.set_ylim(c[1] - h, c[1] + h), ax.set_zlim(c[2] - h, c[2] + h)
            ax.set_box_aspect((1, 1, 1), zoom=1.25)  # matplotlib's default box is 4:4:3: circles would squash
            up_axis = "z" if m == "torus" else "y"  # the scene's up, see model()
            ax.view_init(elev=20, azim=-60, vertical_axis=up_axis)
            ax.set_title(f"{m}: {panel_name(label)}\n{row['loops']:.0f} loops (median of seeds)", fontsize=9)
    fig.suptitle("cageloop: best loop of each input (first seed) against the clean mesh's", fontsize=11,
                 y=1 - 0.1 / height)
    fig.legend(handles=[Line2D([], [], color="tab:red", lw=1.4, label="best loop of the noisy cloud or scan"),
                        Line2D([], [], color="tab:blue", ls="--", lw=1.4, label="best loop of the clean mesh"),
                        Line2D([], [], color="0.3", marker="o", markersize=3, lw=0, alpha=0.6,
                               label="the input's points (2,500 shown)")],
               loc="lower center", ncol=3, fontsize=9, frameon=False)
    fig.tight_layout(rect=(0, 0.4 / height, 1, 1 - 0.45 / height))
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"benchmarks/noise.py: figure written to {path}", file=sys.stderr)


def panel_name(label: str) -> str:
    """'noise 0.01' → 'σ = 0.01 × size'; other input labels as they are."""
    if label.startswith("noise "):
        return f"σ = {label.split()[1]} × size"
    return label


#: Finger radius increases (m) tried by --margins.
MARGIN_STEPS = (0.001, 0.002, 0.003, 0.004, 0.006)


def loop_margins(name: str, steps=MARGIN_STEPS, seed: int = 0, symmetry: bool = True,
                 tuning: Tuning = Tuning()) -> tuple:
    """(Δ found (over the size) of the clean mesh's best loop in plans of the
    same clean mesh with the finger radius grown by each of ``steps`` (m),
    that loop's own ``margin`` (m) from ``cageloop.plan(margins=True)``,
    the (width, length) in metres of the part it wraps: :func:`wrapped_section`).

    A surface that errs outward by δ closes the grasping space like a finger
    δ thicker: a loop still found (Δ found ≤ 0.05) at r + δ survives such an
    error; one lost at r + δ needs the object known to better than δ. The
    planner's margin asks the same of the loop kept in place, without
    planning again. Every plan takes `tuning`.
    """
    mesh, _, up, _ = model(name)
    gravity = tuple(-u for u in up)
    clean = cageloop.plan(mesh, seed=seed, gravity=gravity, up="none", margins=True, tuning=tuning)
    planes = symmetry_planes(name) if symmetry else ()
    r = clean.gripper.finger_radius
    found = []
    for step in steps:
        grown = cageloop.plan(mesh, seed=seed, gravity=gravity, up="none", finger_radius=r + step, tuning=tuning)
        found.append(measure(name, "grown", mesh, grown, clean.loops, mesh.vertices, 0.0, planes)["d_found"])
        print(f"{name}: r + {1000 * step:g} mm, Δ found {found[-1]:.4f}", file=sys.stderr, flush=True)
    return found, clean.loops[0].margin, wrapped_section(mesh, clean.loops[0].points)


def wrapped_section(mesh: trimesh.Trimesh, loop: np.ndarray) -> tuple:
    """(width, length) in metres of the part a loop wraps: the mesh's
    section in the loop's best-fit plane, the points of it inside the loop
    (n, 3 polyline), as the sides of the smallest rectangle round them
    (width the smaller). (nan, nan) when no section lies inside the loop. A meridian
    loop of a torus wraps its tube: both are the tube's diameter."""
    loop = np.asarray(loop, float)
    centre = loop.mean(axis=0)
    axes = np.linalg.svd(loop - centre)[2]
    section = mesh.section(plane_origin=centre, plane_normal=axes[2])
    if section is None:
        return float("nan"), float("nan")
    flat = lambda p: (np.asarray(p, float) - centre) @ axes[:2].T
    outline = np.vstack(section.discrete)  # the section's curves, at the mesh's edge crossings
    inside = flat(outline)[MplPath(flat(loop)).contains_points(flat(outline))]
    if len(inside) < 3:
        return float("nan"), float("nan")
    return smallest_rectangle(inside)


def smallest_rectangle(points: np.ndarray) -> tuple:
    """(width, length), width ≤ length, of the smallest-area rectangle
    round 2-D points (n, 2): one of its sides lies along an edge of their
    convex hull, so only those directions are tried."""
    hull = points[ConvexHull(points).vertices]
    edges = np.roll(hull, -1, axis=0) - hull
    directions = edges / np.linalg.norm(edges, axis=1, keepdims=True)
    along = hull @ directions.T  # (hull points, directions)
    across = hull @ np.c_[-directions[:, 1], directions[:, 0]].T
    sides = np.c_[np.ptp(along, axis=0), np.ptp(across, axis=0)]
    best = sides[np.argmin(sides.prod(axis=1))]
    return float(best.min()), float(best.max())


def seed_spread(name: str, seeds, symmetry: bool = True, tuning: Tuning = Tuning()) -> dict:
    """How far the clean mesh's best loop moves when only the planner's seed
    changes: Δ best (the benchmark's distance, over the size) between the
    best loops of every pair of seeds. Keys: ``pairs`` (list of floats),
    ``lengths`` (m) and ``wraps`` ((width, length) m, :func:`wrapped_section`)
    per seed whose plan found a loop, and ``missing`` (seeds that found none).
    Every plan takes `tuning`."""
    mesh, _, up, _ = model(name)
    size = float(mesh.extents.max())
    gravity = tuple(-u for u in up)
    planes = symmetry_planes(name) if symmetry else ()
    found = []
    for seed in seeds:
        plan = cageloop.plan(mesh, seed=seed, gravity=gravity, up="none", tuning=tuning)
        found += plan.loops[:1]
        print(f"{name} (seed {seed}): mesh, {len(plan.loops)} loops", file=sys.stderr, flush=True)
    pairs = [loop_apart(name, a.points, b.points, planes, size) for i, a in enumerate(found) for b in found[i + 1:]]
    return dict(pairs=pairs, lengths=[b.length for b in found],
                wraps=[wrapped_section(mesh, b.points) for b in found], missing=len(seeds) - len(found))


def value_span(values, scale: float, fmt: str) -> str:
    """'low–high' of values × scale in format fmt, one value when both
    print alike, '–' for none."""
    if not values:
        return "–"
    low, high = (format(scale * fn(values), fmt) for fn in (min, max))
    return low if low == high else f"{low}–{high}"


def print_seed_spread(models, seeds, markdown: bool, symmetry: bool = True, tuning: Tuning = Tuning()) -> None:
    """The --seed-spread table: per model, Δ best between the clean plans of
    every pair of seeds (median, largest, pairs above the issue's 0.05), the
    best loops' lengths and the part they wrap."""
    header = ["model", "seeds", "best length (m)", "Δ best between seeds, median", "largest",
              "pairs > 0.05", "part wrapped (mm)"]
    rows = []
    for name in models:
        s = seed_spread(name, seeds, symmetry, tuning)
        pairs = np.array(s["pairs"], float)
        widths = [w for w, _ in s["wraps"] if w == w]
        lengths = [l for _, l in s["wraps"] if l == l]
        wraps = f"{value_span(widths, 1000, '.1f')} × {value_span(lengths, 1000, '.1f')}" if widths else "–"
        stat = lambda fn: f"{fn(pairs):.3f}" if len(pairs) else "–"
        rows.append([name, f"{len(seeds) - s['missing']}/{len(seeds)}", value_span(s["lengths"], 1, ".3f"),
                     stat(np.median), stat(np.max), f"{int((pairs > 0.05).sum())}/{len(pairs)}", wraps])
    print_rows(header, rows, markdown)


#: --perturb: correlation length (m) and count of the Gaussian bumps whose
#: sum displaces a mesh along its vertex normals.
BUMP_SIGMA = 0.010
BUMP_COUNT = 400


def perturbed(mesh: trimesh.Trimesh, rms: float, seed: int) -> tuple:
    """A copy of `mesh` with each vertex moved along its normal by a smooth
    random field: BUMP_COUNT Gaussian bumps (σ = BUMP_SIGMA) centred on
    surface samples with normal random weights, scaled to an RMS of `rms`
    metres over the vertices. Returns (mesh, largest displacement in m)."""
    rng = np.random.default_rng(1000 + seed)
    centres, _ = trimesh.sample.sample_surface(mesh, BUMP_COUNT, seed=seed)
    weights = rng.normal(size=len(centres))
    field = np.zeros(len(mesh.vertices))
    for c, w in zip(centres, weights):  # one bump at a time: (vertices × bumps) would not fit for big meshes
        field += w * np.exp(-((mesh.vertices - c) ** 2).sum(axis=1) / (2 * BUMP_SIGMA ** 2))
    field *= rms / np.sqrt((field ** 2).mean())
    out = mesh.copy()
    out.vertices = mesh.vertices + field[:, None] * mesh.vertex_normals
    return out, float(np.abs(field).max())


def print_perturbed(models, amplitudes, seeds, markdown: bool, symmetry: bool = True,
                    tuning: Tuning = Tuning()) -> None:
    """The --perturb table: per model and RMS displacement (m), in how many
    seeds the best loop of the perturbed mesh (planned as a mesh with the
    seed of the clean plan) lies within VERDICT_MATCH of the clean mesh's,
    and the median Δ best: how stable the clean plan's choice is under
    changes of the surface far smaller than the noise."""
    header = ["model"] + [f"RMS {1000 * a:g} mm" for a in amplitudes]
    rows = []
    for name in models:
        mesh, _, up, _ = model(name)
        size, gravity = float(mesh.extents.max()), tuple(-u for u in up)
        planes = symmetry_planes(name) if symmetry else ()
        apart = {a: [] for a in amplitudes}
        for seed in seeds:
            ref = cageloop.plan(mesh, seed=seed, gravity=gravity, up="none", tuning=tuning).loops[0].points
            for a in amplitudes:
                plan = cageloop.plan(perturbed(mesh, a, seed)[0], seed=seed, gravity=gravity, up="none", tuning=tuning)
                apart[a].append(loop_apart(name, plan.loops[0].points, ref, planes, size) if plan.loops else np.inf)
            print(f"{name} (seed {seed}): " + ", ".join(f"{1000 * a:g} mm: {apart[a][-1]:.4f}" for a in amplitudes),
                  file=sys.stderr, flush=True)
        cells = [f"{sum(d <= VERDICT_MATCH for d in apart[a])}/{len(seeds)} ({np.median(apart[a]):.3f})"
                 for a in amplitudes]
        rows.append([name] + cells)
    print_rows(header, rows, markdown)


#: Loops nearer than this fraction of the size are the same loop (the issue's bound).
VERDICT_MATCH = 0.05


def verdict_plans(name: str, mesh: trimesh.Trimesh, up, front, levels, seed: int,
                  tuning: Tuning = Tuning()) -> dict:
    """Plans of one seed of the model `name` (`mesh`, `up`, `front` as
    :func:`model` gives them), keyed by input label: the clean mesh ("mesh"),
    each noise level ("noise 0.03") and the two-view scan ("scan"), each
    planned with `tuning`."""
    plan_with = functools.partial(cageloop.plan, seed=seed, gravity=tuple(-u for u in up), tuning=tuning)
    plans = {"mesh": plan_with(mesh)}
    for level in levels:
        plans[f"noise {level:.2f}"] = plan_with(Cloud(noisy_cloud(mesh, level, seed)))
    plans["scan"] = plan_with(scan_mesh(mesh, views=2, seed=seed, up=up, front=front).to_cloud())
    print(f"{name} (seed {seed}): {len(plans)} plans", file=sys.stderr, flush=True)
    return plans


def probe_shortening(probe: dict) -> float:
    """The largest relative shortening of the probe's shifted copies (small
    and girth shifts; negative when every copy came back longer)."""
    copies = [v for key in ("small", "girth") if probe.get(key) for v in probe[key] if v > 0]
    return 1.0 - min(copies) if copies else float("nan")


def where_in(plan, loop: np.ndarray, name: str, planes, size: float) -> str:
    """The cell of --verdicts for `loop` (n, 3) in `plan`: the rank of the
    nearest reported or dropped loop within VERDICT_MATCH, or "dropped", with
    its probe's largest shortening; "–" when none is that near."""
    found = [(loop_apart(name, l.points, loop, planes, size), f"{rank}", l)
             for rank, l in enumerate(plan.loops, start=1)]
    found += [(loop_apart(name, l.points, loop, planes, size), "dropped", l) for l in plan.unstable]
    near = [f for f in found if f[0] <= VERDICT_MATCH]
    if not near:
        return "–"
    _, where, l = min(near, key=lambda f: f[0])
    return f"{where} ({100 * -probe_shortening(l.probe):+.1f}%)" if l.probe else where


def verdict_rows(name: str, levels, seed: int, symmetry: bool = True, tuning: Tuning = Tuning()) -> list:
    """Rows of --verdicts for one model and seed: one per distinct best loop."""
    mesh, _, up, front = model(name)
    size = float(mesh.extents.max())
    planes = symmetry_planes(name) if symmetry else ()
    plans = verdict_plans(name, mesh, up, front, levels, seed, tuning)
    rows, seen = [], []
    for label, plan in plans.items():
        if not plan.loops:
            continue
        best = plan.loops[0].points
        if any(loop_apart(name, best, other, planes, size) <= VERDICT_MATCH for other in seen):
            continue
        seen.append(best)
        firsts = [k for k, p in plans.items() if p.loops and loop_apart(name, p.loops[0].points, best, planes, size)
                  <= VERDICT_MATCH]
        rows.append([name, str(seed), f"{plan.loops[0].length:.3f}", ", ".join(firsts)]
                    + [where_in(p, best, name, planes, size) for p in plans.values()])
    return rows


def print_verdicts(models, levels, seeds, markdown: bool, symmetry: bool = True, tuning: Tuning = Tuning()) -> None:
    """The --verdicts table (see the module docstring)."""
    header = ["model", "seed", "loop length (m)", "best in"] + ["mesh"] + [f"noise {l:.2f}" for l in levels] + ["scan"]
    rows = [row for name in models for seed in seeds for row in verdict_rows(name, levels, seed, symmetry, tuning)]
    print_rows(header, rows, markdown)


def print_margins(models, markdown: bool, symmetry: bool = True, tuning: Tuning = Tuning()) -> None:
    """The --margins table: Δ found per model and radius increase, the
    best loop's margin as the planner measures it and the part it wraps."""
    header = ["model"] + [f"r + {1000 * s:g} mm" for s in MARGIN_STEPS] + ["plan --margins (mm)",
                                                                           "part wrapped (mm)"]
    rows = []
    for name in models:
        found, margin, (width, length) = loop_margins(name, symmetry=symmetry, tuning=tuning)
        wraps = "–" if width != width else f"{1000 * width:.1f} × {1000 * length:.1f}"
        rows.append([name] + [f"{d:.3f}" for d in found] + [f"{1000 * margin:.1f}", wraps])
    print_rows(header, rows, markdown)


#: metres the torus hole is wider than the finger, on each side
SLACKS = (0.0025, 0.0045, 0.0065, 0.0085)
#: σ of the isotropic Gaussian noise, metres
SLACK_SIGMAS = (0.001, 0.002, 0.003, 0.004, 0.006)


def slack_torus(slack: float, r: float) -> trimesh.Trimesh:
    """Torus with core radius 0.05 m whose hole (radius 0.05 − tube) leaves
    `slack` metres beside a finger of radius r (metres) on each side."""
    return torus(0.05, 0.05 - (r + slack))


def threads_hole(plan, core: np.ndarray) -> bool:
    """Whether the plan's best loop links the torus's core circle (n, 3)."""
    return bool(plan.loops) and round(abs(linking_number(plan.loops[0].points, core))) == 1


def slack_row(slack: float, seeds, r: float, tuning: Tuning = Tuning()) -> tuple:
    """One --slack row: (cells, kept, estimates). The cells are the slack
    (mm), the clean torus's best-loop margin (mm), per σ in SLACK_SIGMAS
    the seeds whose best loop threads the hole ("k/n"), the smallest
    clearance (mm) of any loop of any noisy plan from the true torus and
    r − one voxel (mm) of the noisiest plan; kept is those counts (list of
    int, one per σ); estimates is {σ: [the planner's noise estimate (m) of
    each seed's cloud]}. Every plan takes `tuning`."""
    mesh = slack_torus(slack, r)
    core = circle((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 0.05)
    clean = cageloop.plan(mesh, margins=True, up="none", tuning=tuning)
    margin = clean.loops[0].margin if threads_hole(clean, core) else 0.0
    clearance, need, kept, estimates = np.inf, float("nan"), [], {}
    for sigma in SLACK_SIGMAS:
        through = 0
        for seed in seeds:
            points, _ = trimesh.sample.sample_surface(mesh, SAMPLES, seed=seed)
            points = points + np.random.default_rng(seed + 1).normal(scale=sigma, size=points.shape)
            plan = cageloop.plan(Cloud(points), seed=seed, up="none", tuning=tuning)
            threads = threads_hole(plan, core)
            through += threads
            estimates.setdefault(sigma, []).append(plan.object.cloud_info["noise"])
            for loop in plan.loops:
                clearance = min(clearance, float(trimesh.proximity.closest_point(mesh, loop.points)[1].min()))
            need = r - plan.space.spacing
            print(f"slack {1000 * slack:g} mm, σ {1000 * sigma:g} mm, seed {seed}: {len(plan.loops)} loops, "
                  f"through the hole: {threads}", file=sys.stderr, flush=True)
        kept.append(through)
    cells = ([f"{1000 * slack:g}", f"{1000 * margin:.1f}"] + [f"{k}/{len(seeds)}" for k in kept]
             + [f"{1000 * clearance:.1f}" if np.isfinite(clearance) else "–", f"{1000 * need:.1f}"])
    return cells, kept, estimates


def print_slack(seeds, markdown: bool, figure: str = "", tuning: Tuning = Tuning()) -> None:
    """The --slack table (see the module docstring); each σ's column head
    also gives the median of the planner's noise estimates at that σ.
    `figure`: PNG path of the same counts as a chart ('' for none)."""
    r = load_gripper("bh8-282").finger_radius  # cageloop.plan's default hand
    rows, kept, estimates = [], [], {}
    for slack in SLACKS:
        cells, counts, seen = slack_row(slack, seeds, r, tuning)
        rows.append(cells)
        kept.append(counts)
        for sigma, values in seen.items():
            estimates.setdefault(sigma, []).extend(values)
    header = (["slack (mm)", "clean margin (mm)"]
              + [f"σ {1000 * s:g} mm (est. {1000 * np.median(estimates[s]):.1f})" for s in SLACK_SIGMAS]
              + ["min clearance all (mm)", "r − voxel (mm)"])
    print_rows(header, rows, markdown)
    if figure:
        draw_slack(np.array(kept), len(seeds), figure)


def draw_slack(kept: np.ndarray, seeds: int, path: str) -> None:
    """The --slack counts as a chart: kept (len(SLACKS), len(SLACK_SIGMAS))
    int, seeds of `seeds` whose best loop threads the hole, with the line
    slack = SLACK_PER_NOISE × σ the planner's warning quotes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from cageloop.planner.pipeline import SLACK_PER_NOISE

    sigmas, slacks = 1000 * np.array(SLACK_SIGMAS), 1000 * np.array(SLACKS)
    fig, ax = plt.subplots(figsize=(5.2, 3.6))
    grid_sigma, grid_slack = np.meshgrid(sigmas, slacks)
    # cividis: ordered and readable with colour-blind vision (red-green maps are not)
    points = ax.scatter(grid_sigma.ravel(), grid_slack.ravel(), c=kept.ravel() / seeds, cmap="cividis", vmin=0,
                        vmax=1, s=900, marker="s", edgecolors="0.4")
    for (i, j), k in np.ndenumerate(kept):
        ax.text(sigmas[j], slacks[i], f"{k}/{seeds}", ha="center", va="center", fontsize=8,
                color="black" if k / seeds > 0.5 else "white")  # cividis runs dark blue to light yellow
    x = np.array([0.0, sigmas.max() + 1.0])
    ax.plot(x, SLACK_PER_NOISE * x, "k--", lw=1)
    ax.text(0.2, slacks.max() + 1.0, f"dashed: slack = {SLACK_PER_NOISE:g} σ (the warning's rule)", fontsize=7,
            ha="left", va="center")
    ax.set_xlim(0, sigmas.max() + 1.0)
    ax.set_ylim(slacks.min() - 1.5, slacks.max() + 1.5)
    ax.set_xlabel("noise σ (mm)")
    ax.set_ylabel("hole slack beside the finger (mm)")
    ax.set_title("torus hole loop kept under noise (best loop through the hole)", fontsize=9)
    fig.colorbar(points, ax=ax, label="fraction of seeds")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"benchmarks/noise.py: figure written to {path}", file=sys.stderr)


def plan_tuning(check_from_resampled: bool = False, free_space: bool = False) -> Tuning:
    """The :class:`cageloop.Tuning` every plan of the benchmark takes:
    :attr:`cageloop.stages.loops.LoopParams.check_from_resampled` and
    :attr:`cageloop.Tuning.free_space` on when asked, the planner's
    defaults otherwise."""
    return Tuning(loops=LoopParams(check_from_resampled=check_from_resampled),
                  free_space=True if free_space else None)


def main(argv=None) -> int:
    return run(parse_args(argv))


def write_rows(rows, path: str) -> None:
    """The runs' rows as a JSON list, numbers and labels only (no loops or
    clouds): lengths and distances in metres, Δ over the size."""
    plain = [{k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in row.items()
              if k not in ("best", "cloud")} for row in rows]
    Path(path).write_text(json.dumps(plain, indent=1, allow_nan=True) + "\n")


def run(args: argparse.Namespace) -> int:
    """What main does with its parsed options."""
    tuning = plan_tuning(args.check_from_resampled, args.free_space)
    if args.slack:
        figure = args.figure
        if figure == DEFAULT_FIGURE:
            figure = str(Path(DEFAULT_FIGURE).with_name("slack.png"))
        print_slack(args.seeds, args.markdown, figure, tuning)
        return 0
    if args.seed_spread:
        print_seed_spread(args.models, args.seeds, args.markdown, symmetry=not args.no_symmetry, tuning=tuning)
        return 0
    if args.margins:
        print_margins(args.models, args.markdown, symmetry=not args.no_symmetry, tuning=tuning)
        return 0
    if args.perturb:
        print_perturbed(args.models, args.perturb, args.seeds, args.markdown, symmetry=not args.no_symmetry,
                        tuning=tuning)
        return 0
    if args.verdicts:
        print_verdicts(args.models, args.levels, args.seeds, args.markdown, symmetry=not args.no_symmetry,
                       tuning=tuning)
        return 0
    rows = []
    for name in args.models:
        for seed in args.seeds:
            for row in run_model(name, args.levels, args.smoothing, seed, symmetry=not args.no_symmetry,
                                 min_margin=args.min_margin, clearance=args.clearance, tuning=tuning):
                rows.append({**row, "seed": seed})
    if args.rows:
        write_rows(rows, args.rows)
    table = aggregate(rows)
    print_table(table, args.markdown)
    if args.figure:
        draw(table, args.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
