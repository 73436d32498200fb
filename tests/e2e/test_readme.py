"""The README's Python example is short and runs."""

import os
import re
import subprocess
import sys
from pathlib import Path


ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"


def readme_example() -> str:
    """The README's first ```python block."""
    match = re.search(r"^```python\n(.*?)^```", README.read_text(encoding="utf-8"), re.S | re.M)
    assert match, "README.md has no ```python block"
    return match.group(1)


def test_the_readme_python_example_is_short_and_runs(tmp_path):
    code = readme_example()
    assert len(code.strip().splitlines()) <= 15, "the README's example is a short one"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, f"the README's example failed:\n{done.stderr[-3000:]}"
    assert "caging loop" in done.stdout  # plan.message
