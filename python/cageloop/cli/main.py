"""Command line: ``cageloop plan INPUT [options]``, ``cageloop view
PLAN.json`` (:mod:`cageloop.cli.view`), ``cageloop scan MESH --out CLOUD``
(:mod:`cageloop.sim.scan`), ``cageloop simulate INPUT`` (:mod:`cageloop.sim.trials`),
``cageloop batch INPUTS... --out DIR`` (:mod:`cageloop.cli.batch`) and
``cageloop serve`` (:mod:`cageloop.cli.serve`).

Exit status: 0 on success (also when no loop fits the hand: then ``loops``
is empty and ``message`` says why), 2 with one line on stderr for bad input
or options, 1 for an internal error, 130 when interrupted (Ctrl-C), 143
when terminated (SIGTERM), 141 when the reader of standard output closed
it early. Output files are written whole or not at all, also when a signal
ends the command (:mod:`cageloop.cli.interrupt`).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .. import __version__
from ..core.errors import CageloopInputError
from ..io.files import check_outputs, check_picture_targets, write_atomically, write_stdout
from .batch import add_batch_command
from .interrupt import install
from ..planner.gripper import GRIPPER_MAP_HELP, gripper_help
from ..planner.hands import load_gripper
from .serve import add_serve_command
from .view import add_view_command


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line and exit 2."""

    def error(self, message):  # noqa: D102 (argparse API)
        raise CageloopInputError(message)


def _height(text: str):
    """``--table-height``: metres, or ``auto``."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected metres or 'auto', got {text!r}") from None


def add_up_argument(p) -> None:
    """``--up``, shared by plan and simulate (:mod:`cageloop.planner.scene`)."""
    p.add_argument("--up", default="auto", metavar="AXIS",
                   help="the file's axis that points up: x, y, z, -x, -y, -z; 'auto' (default): the file's "
                        "z-up (then y-up) orientation when the object can rest so, else its most probable "
                        "resting pose, on a table; 'none': the file's frame as it is, no table (the paper's "
                        "free-floating object)")


def add_gripper_arguments(p) -> None:
    """``--gripper`` and ``--gripper-map``, shared by plan and simulate."""
    p.add_argument("--gripper", default="bh8-282", metavar="PROFILE", help=gripper_help())
    p.add_argument("--gripper-map", metavar="FILE", help=GRIPPER_MAP_HELP)


def gripper_of(args):
    """The ``--gripper`` to plan with: its name or path, or with
    ``--gripper-map`` the hand measured with that mapping."""
    return args.gripper if args.gripper_map is None else load_gripper(args.gripper, args.gripper_map)


def add_plan_command(sub) -> None:
    """``cageloop plan``."""
    p = sub.add_parser("plan", help="compute caging loops for an object and a gripper")
    p.add_argument("input", help="mesh file (OBJ, PLY, STL, OFF, GLB), point cloud (PLY without faces, PCD, XYZ, NPY) "
                   "or a bundled shape: torus, sphere, mug")
    p.add_argument("--size", type=float, metavar="M",
                   help="scale the object so its longest extent is M metres (default: the file's units, read as metres)")
    add_gripper_arguments(p)
    p.add_argument("--finger-radius", type=float, metavar="M",
                   help="override the finger sweep radius r, metres (default: the profile's)")
    p.add_argument("--finger-length", type=float, metavar="M",
                   help="override the finger length h, metres (default: the profile's)")
    p.add_argument("--resolution", type=int, default=50, metavar="N", help="voxels along the longest axis (default 50)")
    p.add_argument("--base-points", type=int, default=500, metavar="N", help="base points on S_r (default 500)")
    p.add_argument("--max-loops", type=int, default=10, metavar="N", help="distinct loops to keep, best first (default 10)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="random seed (default 0)")
    p.add_argument("--gravity", default="0,0,-1", metavar="X,Y,Z", help="gravity direction x,y,z for ranking (default 0,0,-1)")
    p.add_argument("--weights", metavar="NAME=V,...", help="ranking weights over the defaults centre=1,tilt=1,length=0.5,stability=0.5,support=1 "
                        "(support=3 on clouds noisier than a quarter of the finger radius)")
    p.add_argument("--margins", action="store_true",
                   help="also measure how far the object may grow with each loop still there (loops[].margin; "
                        "a few seconds more)")
    p.add_argument("--min-margin", type=float, metavar="M",
                   help="measure the margins and rank loops with less than M metres of margin after the others "
                        "(0 to 0.48 r, e.g. 0.004)")
    p.add_argument("--table-height", type=_height, metavar="H",
                   help="the object stands on (or above) a table whose top is at height H against gravity, in "
                        "the input's frame and units, or 'auto' to find the table in a raw scan and cut it out: "
                        "loops through it get no grasp, and a scan is fitted with the space its cameras saw "
                        "through (default: the table a scan file records, else none)")
    p.add_argument("--scan-clearance", type=float, metavar="M",
                   help="for a scan (a cloud that records its view points): keep the loops M metres farther "
                        "from the fit than r, since the fit guesses what no camera saw (default: 1%% of the "
                        "object's size; 0: none)")
    p.add_argument("--clearance", type=float, metavar="M",
                   help="for any input: keep the loops M metres farther from the fit than r, so that no loop "
                        "needs a passage that noise or a rough reconstruction can close (e.g. 0.004; replaces a "
                        "scan's default; not with --scan-clearance)")
    add_up_argument(p)
    p.add_argument("--fixture", type=float, metavar="M",
                   help="the object is held M metres above the table (its lowest point above the table top), as "
                        "'cageloop simulate --fixture' presents objects lying flat (default: it rests on the table)")
    p.add_argument("--obstacle", action="append", default=[], metavar="FILE",
                   help="a mesh in the input's frame and units that the hand must keep clear of, on its approach "
                        "and when wrapped, like the table (repeatable)")
    p.add_argument("--frame", default="world", choices=["world", "file"],
                   help="report loops and poses in the world frame (default: the file's frame turned so that up "
                        "is +z, object.transform) or in the file's own (scaled) frame")
    p.add_argument("--frame-id", metavar="NAME",
                   help="the name of that frame in the headers of the stamped poses (ROS frame_id; default "
                        "'world', or 'object_file' with --frame file)")
    p.add_argument("--out", metavar="FILE", help="write the JSON here instead of standard output")
    p.add_argument("--png", metavar="FILE", help="also draw the plan: a figure (three views) in this PNG file")
    p.add_argument("--html", metavar="FILE", help="also draw the plan: a self-contained interactive page in this HTML file")
    p.add_argument("--quiet", action="store_true", help="no progress or summary on stderr")
    p.set_defaults(run=run_plan)


def add_scan_command(sub) -> None:
    """``cageloop scan``: simulated depth cameras around a mesh (paper Fig. 5a)."""
    p = sub.add_parser("scan", help="simulate depth cameras around a mesh and write the fused point cloud")
    p.add_argument("input", help="mesh file (OBJ, PLY, STL, OFF, GLB) or a bundled shape: torus, sphere, mug")
    p.add_argument("--out", required=True, metavar="FILE", help="cloud file to write: .ply (default binary), .pcd, .xyz or .npy")
    p.add_argument("--size", type=float, metavar="M",
                   help="scale the mesh first so its longest extent is M metres (default: the file's units)")
    p.add_argument("--views", type=int, default=2, help="cameras evenly spaced around the object (default 2: front and back)")
    p.add_argument("--noise", type=float, default=0.0,
                   help="extra Gaussian depth noise, a fraction of the object's size (default 0; sensor noise is always on)")
    p.add_argument("--distance", type=float, default=0.8, help="camera to object centre, metres (default 0.8)")
    p.add_argument("--elevation", type=float, default=30.0, help="cameras above the object's centre, degrees (default 30)")
    p.add_argument("--up", default="z", help="the world's up: x, y, z, -x, ... or X,Y,Z (default z)")
    p.add_argument("--front", default="-y", help="side of the first camera, as --up (default -y)")
    p.add_argument("--table", type=float, metavar="GAP",
                   help="a table GAP metres below the object's lowest point along --up (0: it rests on it): the "
                        "cameras see it, its plane is fitted, recorded in the cloud and its returns dropped; "
                        "planning then uses the space the cameras saw through (default: no table)")
    p.add_argument("--stride", type=int, default=1,
                   help="cast every STRIDE-th pixel row and column of the 640x480 image (default 1: all)")
    p.add_argument("--keep-table", action="store_true",
                   help="with --table: keep the table's returns in the cloud, as a raw scan has them, and record "
                        "no plane (cageloop plan --table-height auto finds it)")
    p.add_argument("--ascii", action="store_true", help="write PLY or PCD as text instead of binary")
    p.add_argument("--seed", type=int, default=0, help="random seed of the noise (default 0)")
    p.add_argument("--quiet", action="store_true", help="no summary on stderr")
    p.set_defaults(run=run_scan)


# Each subcommand is (function adding its parser, which sets ``run``). A new
# command lives in its own module and adds one entry here.
COMMANDS = [add_plan_command, add_view_command, add_scan_command]


def add_simulate_command(sub) -> None:
    """``cageloop simulate``: grasp-and-lift trials in MuJoCo (:mod:`cageloop.sim.trials`)."""
    p = sub.add_parser("simulate", help="grasp and lift the object in MuJoCo, trials with the object turned")
    p.add_argument("input", help="mesh file or a bundled shape: torus, sphere, mug")
    p.add_argument("--plan", help="a 'cageloop plan' JSON for INPUT (same --size) to execute instead of planning")
    p.add_argument("--method", default="cageloop", choices=["cageloop", "surface", "topdown", "antipodal"],
                   help="cageloop loops (default), surface-shell loops, a top-down power grasp, or an antipodal "
                        "friction grasp")
    p.add_argument("--trials", type=int, default=10, help="trials, the object turned each time (default 10)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the turns and shifts (default 0)")
    p.add_argument("--size", type=float, metavar="M",
                   help="scale the object so its longest extent is M metres (default: the file's units)")
    add_gripper_arguments(p)
    p.add_argument("--density", type=float, default=600.0, help="object density, kg/m^3 (default 600)")
    p.add_argument("--mass", type=float, help="object mass in kg (default: from the density and volume)")
    p.add_argument("--fixture", type=float, metavar="M", help="present the object this many metres above the table, held "
                   "until the lift (for objects lying flat; default: on the table)")
    add_up_argument(p)
    p.add_argument("--allow-infeasible", action="store_true",
                   help="execute a grasp the planner's interference check failed when no feasible one is left "
                        "(default: the trials fail, with the planner's reason)")
    p.add_argument("--perception", type=int, choices=range(4), metavar="LEVEL",
                   help="perception error level 0-3: sigma 0, 5 mm/5 deg, 10 mm/10 deg, 20 mm/15 deg of position "
                        "and turn, tilted for standing objects (default: 2 mm/1 deg)")
    p.add_argument("--friction", type=float, metavar="MU",
                   help="friction coefficient between the hand and the object (levels 1.0, 0.5, 0.2; default 1.0)")
    p.add_argument("--shake", action="store_true",
                   help="shake the wrist after the lift: +-3 cm at 2 Hz along x for 2 s, then hold")
    p.add_argument("--timestep", type=float, metavar="S", help="physics time step in seconds (default 0.002)")
    p.add_argument("--jobs", type=int, default=1, help="trials run at once in separate processes (default 1)")
    p.add_argument("--frames", help="render the first trial into this folder (PNG every 0.1 s; created if missing)")
    p.add_argument("--out", metavar="FILE", help="write the JSON here instead of standard output")
    p.add_argument("--quiet", action="store_true", help="no progress or summary on stderr")

    def protocol_of(args):
        from dataclasses import replace

        from ..sim.protocol import SimProtocol

        proto = SimProtocol().with_levels(perception=args.perception, shake=args.shake or None)
        for option, name in (("--friction", "friction"), ("--timestep", "timestep")):
            value = getattr(args, name)
            if value is not None:
                try:
                    proto = replace(proto, **{name: value})
                except ValueError as exc:
                    raise CageloopInputError(f"{option}: {exc}") from None
        return proto

    def run(args) -> int:
        import json

        from ..sim.trials import simulate

        check_outputs({"--out": args.out}, inputs=(args.input, args.plan))
        if args.trials is None or not 1 <= args.trials <= 1000:
            raise CageloopInputError(f"--trials must be a whole number from 1 to 1000, got {args.trials}")
        if not 1 <= args.jobs <= 256:
            raise CageloopInputError(f"--jobs must be from 1 to 256, got {args.jobs}")
        protocol = protocol_of(args)
        if args.frames is not None:
            try:
                Path(args.frames).mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise CageloopInputError(f"--frames: cannot create folder '{args.frames}': {exc.strerror}") from None
        if args.fixture is not None and not (0.0 < args.fixture <= 2.0):
            raise CageloopInputError(f"--fixture must be a height in metres above 0 and at most 2, got {args.fixture}")
        doc = None
        if args.plan:
            try:
                doc = json.loads(Path(args.plan).read_text())
            except OSError as exc:
                raise CageloopInputError(f"cannot read plan '{args.plan}': {exc.strerror}") from None
            except (UnicodeDecodeError, ValueError) as exc:
                raise CageloopInputError(f"plan '{args.plan}' is not JSON: {exc}") from None
        report = None if args.quiet else (lambda k, n, r: print(
            f"cageloop: trial {k}/{n}: {'held' if r.success else r.failure} ({r.detail})", file=sys.stderr))
        result = simulate(args.input, method=args.method, trials=args.trials, seed=args.seed, size=args.size,
                          gripper=gripper_of(args), plan_doc=doc, density=args.density, mass=args.mass,
                          frames=args.frames, progress=report,
                          stand=None if args.fixture is None else (0.0, args.fixture), up=args.up,
                          allow_infeasible=args.allow_infeasible, protocol=protocol, workers=args.jobs,
                          notify=None if args.quiet else lambda text: print(f"cageloop: {text}", file=sys.stderr))
        text = result.to_json()
        if args.out is not None:
            write_atomically(args.out, text)
        else:
            write_stdout(text)
        if not args.quiet:
            print(f"cageloop: {result.message}", file=sys.stderr)
        return 0

    p.set_defaults(run=run)


COMMANDS.append(add_simulate_command)

COMMANDS.append(add_batch_command)

COMMANDS.append(add_serve_command)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="cageloop", description="Caging loops for multi-finger grasps (Liu et al., ICRA 2018).")
    parser.add_argument("--version", action="version", version=f"cageloop {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    for add in COMMANDS:
        add(sub)
    return parser


def run_plan(args) -> int:
    from ..planner.pipeline import plan  # heavy imports only when needed

    check_outputs({"--out": args.out, "--png": args.png, "--html": args.html}, inputs=(args.input,))
    check_picture_targets(args.png, args.html)
    result = plan(args.input, gripper=gripper_of(args), finger_radius=args.finger_radius,
                  finger_length=args.finger_length, size=args.size, resolution=args.resolution,
                  base_points=args.base_points, seed=args.seed, max_loops=args.max_loops,
                  gravity=args.gravity, weights=args.weights, margins=args.margins, min_margin=args.min_margin,
                  table_height=args.table_height, scan_clearance=args.scan_clearance,
                  clearance=args.clearance, up=args.up, fixture=args.fixture, obstacles=args.obstacle,
                  frame_id=args.frame_id, progress=not args.quiet)
    text = result.to_json(frame=args.frame)
    if args.out is not None:
        write_atomically(args.out, text)
    else:
        write_stdout(text)
    if args.png or args.html:
        from ..viz.pictures import scene_from_plan, write_pictures

        write_pictures(scene_from_plan(result), png=args.png, html=args.html)
    if not args.quiet:
        for warning in result.warnings:
            print(f"cageloop: warning: {warning}", file=sys.stderr)
        print(f"cageloop: {result.message} ({result.total_seconds:.2f} s)", file=sys.stderr)
    return 0


def run_scan(args) -> int:
    from ..io.clouds import cloud_format, write_cloud  # heavy imports only when needed
    from ..io.meshes import load_mesh
    from ..io.shapes import DEFAULT_OBJECTS, default_object
    from ..sim.scan import parse_direction, scan_mesh

    if cloud_format(args.out) is None:
        raise CageloopInputError(f"cannot write '{args.out}': expected a .ply, .pcd, .xyz or .npy file")
    check_outputs({"--out": args.out}, inputs=(args.input,))
    if args.keep_table and args.table is None:
        raise CageloopInputError("--keep-table keeps the returns of a table: give it with --table GAP")
    up, front = parse_direction(args.up, "up"), parse_direction(args.front, "front")
    source = args.input
    if source in DEFAULT_OBJECTS and not Path(source).exists():
        source = default_object(source)
    mesh = load_mesh(source, size=args.size).mesh
    result = scan_mesh(mesh, views=args.views, distance=args.distance, elevation_deg=args.elevation,
                       noise=args.noise, stride=args.stride, seed=args.seed, up=up, front=front,
                       table=args.table, cut_table=not args.keep_table)
    write_cloud(args.out, result.to_cloud(), binary=not args.ascii)
    if not args.quiet:
        counts = ", ".join(str(int((result.view == i).sum())) for i in range(len(result.cameras)))
        table = ", the table's returns kept" if args.keep_table else "" if result.support is None else (
            f", table plane at {result.support[3]:.4f} m along ({', '.join(f'{v:.3f}' for v in result.support[:3])})")
        views = f"{len(result.cameras)} view" + ("s" if len(result.cameras) != 1 else "")
        print(f"cageloop: {len(result.points)} points from {views} ({counts}){table}, "
              f"written to {args.out}", file=sys.stderr)
    return 0


def run() -> None:
    """The ``cageloop`` console script: :func:`main` with Ctrl-C and
    SIGTERM ending it at once (:mod:`cageloop.cli.interrupt`)."""
    install()
    sys.exit(main())


def main(argv=None) -> int:
    """Entry point of the ``cageloop`` command."""
    try:
        args = build_parser().parse_args(argv)
        return args.run(args)
    except CageloopInputError as exc:
        print(f"cageloop: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cageloop: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of stdout (e.g. head) left: stop quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except MemoryError:
        print("cageloop: error: out of memory: lower --resolution or --base-points", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: say so in one line, full trace with CAGELOOP_DEBUG=1
        if os.environ.get("CAGELOOP_DEBUG"):
            raise
        print(f"cageloop: internal error: {type(exc).__name__}: {exc} (set CAGELOOP_DEBUG=1 for a traceback)",
              file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
