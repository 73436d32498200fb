"""The typed stub python/cageloop/_core.pyi against the compiled Rust core.

Every public name of the module has a stub and no stub names something the
module lacks; each function's parameters (names, order, which have
defaults) are the runtime's; the dicts the core returns have exactly the
keys of the stub's TypedDicts (from real calls)."""

import ast
import inspect
import math
from pathlib import Path

import numpy as np
import pytest

from cageloop import _core

STUB = Path(_core.__file__).with_name("_core.pyi")


def stub_tree() -> ast.Module:
    return ast.parse(STUB.read_text())


def typed_dicts(tree) -> dict:
    """{name: [keys]} of the stub's TypedDict classes."""
    out = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and any(getattr(b, "id", "") == "TypedDict" for b in node.bases):
            out[node.name] = [n.target.id for n in node.body if isinstance(n, ast.AnnAssign)]
    return out


def stubbed_functions(tree) -> dict:
    """{name: ast.FunctionDef} of the module-level functions and, as
    'Class.method', of the methods of the other classes."""
    out = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            out[node.name] = node
        elif isinstance(node, ast.ClassDef) and node.name not in typed_dicts(tree):
            out[node.name] = node
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    out[f"{node.name}.{item.name}"] = item
    return out


def stub_parameters(node: ast.FunctionDef) -> list:
    """[(name, has default, keyword-only)] without self."""
    args = node.args.args
    defaults = [False] * (len(args) - len(node.args.defaults)) + [True] * len(node.args.defaults)
    out = [(a.arg, d, False) for a, d in zip(args, defaults) if a.arg != "self"]
    return out + [(a.arg, d is not None, True) for a, d in zip(node.args.kwonlyargs, node.args.kw_defaults)]


def runtime_parameters(obj) -> list:
    return [(p.name, p.default is not inspect.Parameter.empty, p.kind is inspect.Parameter.KEYWORD_ONLY)
            for p in inspect.signature(obj).parameters.values() if p.name != "self"]


def test_every_public_name_of_the_core_has_a_stub_and_no_more():
    tree = stub_tree()
    public = {n for n in dir(_core) if not n.startswith("_")}
    stubbed = {n for n in stubbed_functions(tree) if "." not in n}
    assert stubbed == public


@pytest.mark.parametrize("name", sorted(n for n in dir(_core) if not n.startswith("_")
                                        and inspect.isbuiltin(getattr(_core, n))))
def test_function_parameters_match_the_runtime(name):
    assert stub_parameters(stubbed_functions(stub_tree())[name]) == runtime_parameters(getattr(_core, name))


def test_mesh_distance_matches_the_runtime():
    stubs = stubbed_functions(stub_tree())
    assert stub_parameters(stubs["MeshDistance.__init__"]) == runtime_parameters(_core.MeshDistance)
    box = _core.MeshDistance(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float), np.array([[0, 1, 2]]))
    assert stub_parameters(stubs["MeshDistance.closest"]) == runtime_parameters(box.closest)
    points, distance, face = box.closest(np.array([[0.2, 0.2, 0.5]]))
    assert points.shape == (1, 3) and distance.dtype == np.float64 and face.dtype == np.int64
    assert distance[0] == pytest.approx(0.5) and face[0] == 0


@pytest.mark.parametrize("name", ["SampleDistance", "Hand"])
def test_class_parameters_match_the_runtime(name):
    stubs = stubbed_functions(stub_tree())
    cls = getattr(_core, name)
    assert stub_parameters(stubs[f"{name}.__init__"]) == runtime_parameters(cls)
    methods = [m for m in stubs if m.startswith(f"{name}.") and m != f"{name}.__init__"]
    assert sorted(m.split(".")[1] for m in methods) == sorted(n for n in dir(cls) if not n.startswith("_"))
    for m in methods:
        assert stub_parameters(stubs[m]) == runtime_parameters(getattr(cls, m.split(".")[1])), m


def test_returned_dicts_have_the_stub_s_keys():
    keys = typed_dicts(stub_tree())
    n, h = 24, 0.01
    grid = (np.indices((n, n, n)).transpose(1, 2, 3, 0) + 0.5) * h - n * h / 2  # cell centres
    radius = np.linalg.norm(grid[..., :2], axis=-1)
    field = np.hypot(radius - 0.06, grid[..., 2])  # distance to a ring of radius 0.06 in z = 0
    mask = (field > 0.02) & (np.linalg.norm(grid, axis=-1) < 0.11)
    traced = _core.trace_loops(mask, np.full(3, -n * h / 2), h, np.array([[0.0, 0.0, 0.0]]), 0.2, 0.0, 0.0,
                               0.02, 4)
    assert sorted(traced) == sorted(keys["TracedLoops"])
    assert sorted(traced["stats"]) == sorted(keys["TraceStats"])
    ring = np.array([[0.06 * math.cos(t), 0.06 * math.sin(t), 0.0] for t in np.linspace(0, 2 * math.pi, 40,
                                                                                          endpoint=False)])
    tightened = _core.tighten_loops(field, np.full(3, -n * h / 2), h, 0.02, 1.0, np.zeros((0, 4)), [ring], 0.005,
                                    1, 50, 1e-6, 0.01, False)
    assert len(tightened) == 1 and sorted(tightened[0]) == sorted(keys["TightenedLoop"])
