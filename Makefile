# The two commands of the README. Each installs what it needs first, so both
# work on a fresh machine with Python ≥ 3.10, pip and a Rust toolchain.
PYTHON ?= python3

# The build requirement of pyproject.toml ([build-system] requires), which
# pip installs to build cageloop; `make wheel` installs the same.
MATURIN ?= maturin>=1.9,<2
WHEEL_DIR ?= dist

.PHONY: install install-test demo test test-fast wheel

install:
	$(PYTHON) -m pip install -e .

install-test:
	$(PYTHON) -m pip install -e ".[test]"

# Plan caging loops for the bundled mug with a Barrett BH8-282 hand.
demo: install
	$(PYTHON) -m cageloop plan mug --gripper bh8-282 --out mug-plan.json

# Rust core unit tests, then the Python test suite: tests/unit and tests/e2e.
test: install-test
	cargo test -p cageloop-core --quiet
	$(PYTHON) -m pytest -q

# A wheel with the compiled core in $(WHEEL_DIR)/, for the stable ABI
# (cp310-abi3: CPython 3.10 and later): `pip install dist/cageloop-*.whl`
# installs cageloop where no Rust toolchain is. .ci/wheel-check tests it.
wheel:
	$(PYTHON) -m pip install --quiet "$(MATURIN)"
	$(PYTHON) -m maturin build --release --out $(WHEEL_DIR)

# The fast Python tests alone (tests/unit: no MuJoCo, no shared models, no
# whole plan), about a minute.
test-fast: install-test
	$(PYTHON) -m pytest -q tests/unit
