"""The wheel's build settings agree with each other: `make wheel` installs the
maturin that pyproject.toml names as its build requirement, and the stable
ABI the extension is built for is the oldest Python the package supports.
(.ci/wheel-check builds the wheel and runs the demo from it.)"""

import re
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python 3.11 and later

ROOT = Path(__file__).resolve().parents[2]


def pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def test_make_wheel_installs_the_build_requirement():
    requires = pyproject()["build-system"]["requires"]
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    match = re.search(r"^MATURIN \?= (.+)$", makefile, re.M)
    assert match, "the Makefile names no MATURIN requirement"
    assert [match.group(1).strip()] == requires


def test_the_stable_abi_is_the_oldest_supported_python():
    minimum = re.fullmatch(r">=\s*3\.(\d+)", pyproject()["project"]["requires-python"])
    assert minimum, "requires-python is not of the form >=3.N"
    cargo = tomllib.loads((ROOT / "rust/py/Cargo.toml").read_text(encoding="utf-8"))
    pyo3 = cargo["dependencies"]["pyo3"]
    assert f"abi3-py3{minimum.group(1)}" in pyo3["features"]
