"""docs/cli.md is generated from the argparse parser (python -m cageloop.cli.docs
> docs/cli.md). These tests fail when the committed page is not the generator's
output, so an option added, removed or reworded without regenerating the page
is caught."""

import argparse
import os
import subprocess
import sys
from pathlib import Path

from cageloop.cli import docs as cli_docs
from cageloop.cli.main import build_parser

PAGE = Path(__file__).resolve().parents[2] / "docs" / "cli.md"
REGENERATE = "regenerate it: python -m cageloop.cli.docs > docs/cli.md"


def test_the_committed_page_is_the_generators_output():
    assert PAGE.read_text(encoding="utf-8") == cli_docs.render(), f"docs/cli.md is out of date: {REGENERATE}"


def test_the_module_prints_the_page():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    out = subprocess.run([sys.executable, "-m", "cageloop.cli.docs"], capture_output=True, text=True,
                         env=env, check=True, timeout=120).stdout
    assert out == PAGE.read_text(encoding="utf-8"), f"docs/cli.md is out of date: {REGENERATE}"


def test_every_command_and_option_of_the_parser_is_on_the_page():
    page = cli_docs.render()
    parser = build_parser()
    commands = cli_docs._subcommands(parser)
    assert [name for name, _, _ in commands] == ["plan", "view", "scan", "simulate", "batch", "serve"]
    for name, sub, _ in commands:
        section = page.split(f"## cageloop {name}\n", 1)[1].split("\n## ", 1)[0]
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            for option in action.option_strings:
                assert f"`{option}`" in section, f"{option} of 'cageloop {name}' is not on the page"


def test_an_option_added_to_the_parser_changes_the_page():
    parser = build_parser()
    plan = {name: sub for name, sub, _ in cli_docs._subcommands(parser)}["plan"]
    plan.add_argument("--an-undocumented-option", type=float, metavar="M", help="a test option")
    page = cli_docs.render(parser)
    assert page != cli_docs.render()
    assert "| `--an-undocumented-option` | `M` |  | a test option |" in page
