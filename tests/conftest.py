"""Shared by tests/unit and tests/e2e: the project's test models live in
../shared/models, beside the checkout (tests that need them skip where that
folder is absent), plans shared between tests, and the markers ``unit`` and
``e2e`` given by each test's folder (``pytest -m unit``: the fast tests)."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

MODELS = Path(__file__).resolve().parents[2] / "shared" / "models"
#: Test folders and their markers (registered in pyproject.toml).
KINDS = ("unit", "e2e")


def pytest_collection_modifyitems(config, items):
    """Mark every test ``unit`` or ``e2e`` by the folder it is in."""
    for item in items:
        kind = item.path.parent.name
        if kind in KINDS:
            item.add_marker(kind)


def model_path(name: str) -> Path:
    """Path of a shared model, skipping the test when it is not there."""
    path = MODELS / name
    if not path.is_file():
        pytest.skip(f"needs {path} (the shared models folder beside the checkout is absent)")
    return path


_PLANS: dict = {}


def cached_plan(source, **options):
    """cageloop.plan(source, **options), computed once per pytest run (the
    same call is deterministic, so sharing it between tests is safe)."""
    import cageloop

    key = (str(source), repr(sorted(options.items())))
    if key not in _PLANS:
        _PLANS[key] = cageloop.plan(str(source), **options)
    return _PLANS[key]


def mean_distance(a, b):
    """Symmetric mean closest-point distance of two point sets (n, 3) and (m, 3), metres."""
    from scipy.spatial import cKDTree

    return 0.5 * (cKDTree(a).query(b)[0].mean() + cKDTree(b).query(a)[0].mean())


BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def benchmark_module(name: str):
    """benchmarks/NAME.py as a module, loaded once (registered in
    sys.modules: the scripts' dataclasses look their module up)."""
    key = f"{name}_bench"
    if key not in sys.modules:
        spec = importlib.util.spec_from_file_location(key, BENCHMARKS / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[key] = module
        spec.loader.exec_module(module)
    return sys.modules[key]


@pytest.fixture(scope="module")
def noise_bench():
    """benchmarks/noise.py as a module."""
    return benchmark_module("noise")


@pytest.fixture(scope="module")
def dataset_bench():
    """benchmarks/dataset.py as a module."""
    return benchmark_module("dataset")


@pytest.fixture(scope="module")
def plan_bench():
    """benchmarks/plan.py as a module."""
    return benchmark_module("plan")


def torus_cloud(count=4000, seed=0, noise=0.0, core=0.05, tube=0.02):
    """Area-uniform samples of a torus about z (by default the default
    torus, core radius 0.05, tube 0.02) with their exact outward normals,
    optionally with isotropic Gaussian noise (m)."""
    rng = np.random.default_rng(seed)
    # rejection sampling of the torus parametrisation for uniform area
    u, v = rng.uniform(0, 2 * np.pi, (2, 4 * count))
    keep = rng.uniform(0, 1, 4 * count) < (core + tube * np.cos(v)) / (core + tube)
    u, v = u[keep][:count], v[keep][:count]
    normals = np.column_stack([np.cos(v) * np.cos(u), np.cos(v) * np.sin(u), np.sin(v)])
    points = np.column_stack([np.cos(u) * core, np.sin(u) * core, np.zeros_like(u)]) + tube * normals
    return points + noise * rng.standard_normal(points.shape), normals
