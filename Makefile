# The two commands of the README. Each installs what it needs first, so both
# work on a fresh machine with Python ≥ 3.10, pip and a Rust toolchain.
PYTHON ?= python3

.PHONY: install install-test demo test test-fast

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

# The fast Python tests alone (tests/unit: no MuJoCo, no shared models, no
# whole plan), about a minute.
test-fast: install-test
	$(PYTHON) -m pytest -q tests/unit
