"""Shared fixtures: the project's test models live in ../shared/models,
beside the checkout; tests that need them skip where that folder is absent."""

from pathlib import Path

import pytest

MODELS = Path(__file__).resolve().parents[2] / "shared" / "models"


def model_path(name: str) -> Path:
    """Path of a shared model, skipping the test when it is not there."""
    path = MODELS / name
    if not path.is_file():
        pytest.skip(f"needs {path} (the shared models folder beside the checkout is absent)")
    return path
