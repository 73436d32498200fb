"""Stage 1 (load and place) on the shared models: scaling about the origin
and a multi-body mesh."""

from pathlib import Path

import numpy as np
import pytest

from cageloop.io.meshes import load_mesh

# shared/ sits beside the checkout: /work/shared next to /work/main
MODELS = Path(__file__).resolve().parents[3] / "shared" / "models"
needs_models = pytest.mark.skipif(not MODELS.is_dir(), reason=f"test models folder {MODELS} not found")


# ---------------------------------------------------------------- loading


@needs_models
def test_size_scales_about_the_origin():
    path = MODELS / "fertility.obj"
    plain = load_mesh(path)
    scaled = load_mesh(path, size=0.2)
    extent = plain.mesh.extents.max()
    assert scaled.mesh.extents.max() == pytest.approx(0.2, abs=1e-9)
    assert scaled.scale == pytest.approx(0.2 / extent, rel=1e-12)
    assert np.allclose(scaled.mesh.vertices, plain.mesh.vertices * scaled.scale, rtol=0, atol=1e-12)
    assert plain.scale == 1.0 and scaled.watertight


@needs_models
def test_tucano_bodies_are_concatenated():
    loaded = load_mesh(MODELS / "tucano.obj")
    assert not loaded.watertight
    assert len(loaded.mesh.split(only_watertight=False)) == 3
    assert loaded.mesh.extents.max() == pytest.approx(180.2, abs=0.1)  # file units kept
