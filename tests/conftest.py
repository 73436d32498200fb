"""Shared by tests/unit and tests/e2e: the project's test models live in
../shared/models, beside the checkout (tests that need them skip where that
folder is absent), plans shared between tests, and the markers ``unit`` and
``e2e`` given by each test's folder (``pytest -m unit``: the fast tests)."""

from pathlib import Path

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
