"""The package's imports go one way, down the layers of docs/layout.md.

Every module of python/cageloop is read with ast (nothing is imported):
each import, at the top of a module or inside a function, absolute or
relative, is mapped to the module it loads, and must go to a lower layer
or stay in its own; and no modules may import each other in a circle.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "python" / "cageloop"

#: Bottom to top. A module may import from its own layer and the layers
#: below it; the layers of one row are peers and do not import each other.
LAYERS = (
    ("core",),      # errors, progress, topology, spread subsets; the native core and the package's face
    ("io",),        # mesh and cloud files, bundled shapes, atomic file writing
    ("cloud",),     # normals, orientation, stray points, the table, the fit's constraints
    ("surface",),   # stage 1 (the object's samples) and stage 2 (the RBF offset S_r)
    ("stages",),    # stages 3-9: grasping space, base points, loops and stability, verification
    ("planner",),   # the pipeline, gripper profiles, grasp configuration, scene, ranking, the JSON report
    ("sim", "viz"),  # simulated scans and grasp-and-lift trials; pictures of a plan
    ("cli",),       # the command line and the programs behind it
)
RANK = {layer: rank for rank, row in enumerate(LAYERS) for layer in row}
#: Modules at the top of the package and the layer they belong to.
TOP_LEVEL = {"cageloop": "core", "cageloop._core": "core", "cageloop.__main__": "cli"}


def module_name(path: Path) -> str:
    """'cageloop.io.clouds' for python/cageloop/io/clouds.py ('cageloop.io' for its __init__.py)."""
    parts = ["cageloop", *path.relative_to(PACKAGE).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def is_module(name: str) -> bool:
    """Whether the dotted name is a module or package of the package (the native core included)."""
    relative = Path(*name.split(".")[1:]) if "." in name else Path()
    return (name == "cageloop._core" or (PACKAGE / relative).with_suffix(".py").is_file()
            or (PACKAGE / relative / "__init__.py").is_file())


def public_names() -> dict:
    """cageloop's lazy public names (``_PUBLIC`` in __init__.py): name -> the module that defines it."""
    tree = ast.parse((PACKAGE / "__init__.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "_PUBLIC" for t in node.targets):
            table = ast.literal_eval(node.value)
            return {name: f"cageloop.{module}" for name, (module, _) in table.items()}
    return {}


def targets(node, package: str, public: dict) -> list:
    """The package's modules an import node loads, seen from `package`."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == "cageloop"]
    if node.level:
        base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
        module = ".".join(base + ([node.module] if node.module else []))
    else:
        module = node.module or ""
    if module.split(".")[0] != "cageloop":
        return []
    out = []
    for alias in node.names:
        name = f"{module}.{alias.name}"
        if is_module(name):
            out.append(name)
        elif module == "cageloop" and alias.name in public:
            out.append(public[alias.name])  # the lazy name loads its module
        else:
            out.append(module)
    return out


def read_imports() -> dict:
    """module -> [(imported module, line)] for every module of the package."""
    public = public_names()
    graph = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        name = module_name(path)
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        edges = []
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                edges += [(t, node.lineno) for t in targets(node, package, public) if t != name]
        graph[name] = edges
    return graph


def layer_of(module: str) -> str:
    if module in TOP_LEVEL:
        return TOP_LEVEL[module]
    return module.split(".")[1]


def layering_errors(graph: dict) -> list:
    """One line per import that goes up the layers or across peers, or per module of no layer."""
    errors = []
    for module, edges in graph.items():
        layer = layer_of(module)
        if layer not in RANK:
            errors.append(f"{module}: in no layer (docs/layout.md): put it in one of {', '.join(RANK)}")
            continue
        for target, line in edges:
            other = layer_of(target)
            if other not in RANK:
                continue  # reported as a module of no layer
            if other != layer and RANK[other] >= RANK[layer]:
                errors.append(f"{module}:{line} imports {target}: {layer} may not import {other}")
    return errors


def circles(graph: dict) -> list:
    """The groups of two or more modules that import each other in a circle
    (strongly connected components, Tarjan's algorithm), each sorted."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w, _ in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    for v in graph:
        if v not in index:
            visit(v)
    return found


@pytest.fixture(scope="module")
def graph():
    return read_imports()


def test_every_import_goes_down_the_layers(graph):
    errors = layering_errors(graph)
    assert not errors, "imports against the layers of docs/layout.md:\n" + "\n".join(errors)


def test_no_modules_import_each_other_in_a_circle(graph):
    found = circles(graph)
    assert not found, "modules that import each other: " + "; ".join(" ↔ ".join(c) for c in found)


def test_the_reader_sees_imports_of_every_kind(graph):
    """Relative and absolute, at the top and inside functions, a module by
    name and a lazy public name: each is mapped to the module it loads."""
    tree = {
        "cageloop.x.a": "from ..core.errors import CageloopInputError\n",
        "cageloop.x.b": "def f():\n    from ..planner import pipeline\n",
        "cageloop.x.c": "import cageloop.io.files\nfrom cageloop import plan\n",
        "cageloop.x.d": "from . import a\nfrom .. import _core\n",
    }
    public = {"plan": "cageloop.planner.pipeline"}
    seen = {m: [t for n in ast.walk(ast.parse(src)) if isinstance(n, (ast.Import, ast.ImportFrom))
                for t in targets(n, "cageloop.x", public)] for m, src in tree.items()}
    assert seen["cageloop.x.a"] == ["cageloop.core.errors"]
    assert seen["cageloop.x.b"] == ["cageloop.planner.pipeline"]
    assert seen["cageloop.x.c"] == ["cageloop.io.files", "cageloop.planner.pipeline"]
    assert seen["cageloop.x.d"] == ["cageloop.x", "cageloop._core"]


def test_an_import_up_the_layers_and_a_circle_are_found():
    graph = {
        "cageloop.io.files": [("cageloop.planner.pipeline", 3)],
        "cageloop.planner.pipeline": [("cageloop.io.files", 1)],
        "cageloop.sim.trials": [("cageloop.viz.pictures", 7)],
        "cageloop.viz.pictures": [],
        "cageloop.loose": [],
    }
    errors = layering_errors(graph)
    assert any("cageloop.io.files:3" in e and "io may not import planner" in e for e in errors)
    assert any("sim may not import viz" in e for e in errors)
    assert any("cageloop.loose: in no layer" in e for e in errors)
    assert circles(graph) == [["cageloop.io.files", "cageloop.planner.pipeline"]]


def test_every_public_name_comes_from_a_module_of_the_package():
    for name, module in public_names().items():
        assert is_module(module), f"cageloop.{name}: {module} is no module of the package"
