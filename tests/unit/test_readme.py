"""The README is the project's front door: it stays short, and every
relative link of it and of docs/ leads somewhere.

The project's prose describes the project as it is: the README uses no
word of its history, and no text of the package, the tests or the docs
counts the work that made it (the history is in git log and CHANGELOG.md)."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
PAGES = [README] + sorted((ROOT / "docs").rglob("*.md"))

MAX_LINES = 250
#: The word for a stretch of work, spelt so that this file does not match itself.
WORK_LOG_WORD = "ses" + "sion"
#: Words that tell how the project got where it is rather than what it is.
HISTORY_WORDS = (WORK_LOG_WORD, "now", "before", "previously", "re-run", "rerun", "used to", "was changed", "new")

FENCE = re.compile(r"^(```|~~~)")
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
CODE_SPAN = re.compile(r"`[^`]*`")


def prose_lines(text: str):
    """(line number, line) of the text outside fenced code blocks, inline code removed."""
    inside = False
    for number, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line.strip()):
            inside = not inside
            continue
        if not inside:
            yield number, CODE_SPAN.sub("", line)


def slug(heading: str) -> str:
    """The anchor GitHub gives a heading: lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(page: Path) -> set:
    """Every anchor of a markdown page's headings (a repeated heading gets -1, -2, ...)."""
    seen, out = {}, set()
    inside = False
    for line in page.read_text(encoding="utf-8").splitlines():
        if FENCE.match(line.strip()):
            inside = not inside
            continue
        match = None if inside else re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if match:
            base = slug(match.group(1))
            count = seen.get(base, 0)
            seen[base] = count + 1
            out.add(base if count == 0 else f"{base}-{count}")
    return out


def test_the_readme_is_at_most_250_lines():
    lines = README.read_text(encoding="utf-8").count("\n")
    assert lines <= MAX_LINES, f"README.md has {lines} lines, at most {MAX_LINES}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_leads_to_a_file(page):
    missing = []
    for number, line in prose_lines(page.read_text(encoding="utf-8")):
        for target in LINK.findall(line):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # https:, mailto:
                continue
            path, _, anchor = target.partition("#")
            file = page if not path else (page.parent / path).resolve()
            if not file.exists():
                missing.append(f"line {number}: {target} (no such file)")
            elif anchor and file.suffix == ".md" and anchor not in anchors(file):
                missing.append(f"line {number}: {target} (no such heading in {file.name})")
    assert not missing, f"{page.relative_to(ROOT)}: " + "; ".join(missing)


def test_the_readme_tells_no_history():
    found = []
    for number, line in enumerate(README.read_text(encoding="utf-8").splitlines(), 1):
        for word in HISTORY_WORDS:
            if re.search(rf"(?<![\w-]){re.escape(word)}(?![\w-])", line, re.I):
                found.append(f"line {number}: {word!r}")
    assert not found, "README.md: " + "; ".join(found)


def test_no_project_text_counts_the_work_that_made_it():
    word = WORK_LOG_WORD
    allowed = re.compile(r"\bstart_new_" + word + r"\b")  # subprocess's keyword argument, code not prose
    hits = []
    files = [README, *sorted((ROOT / "docs").rglob("*")), *sorted((ROOT / "python").rglob("*")),
             *sorted((ROOT / "tests").rglob("*"))]
    for file in files:
        if not file.is_file() or file.suffix not in {".md", ".py", ".pyi", ".toml", ".json", ".txt"}:
            continue
        for number, line in enumerate(file.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            if word in allowed.sub("", line).lower():
                hits.append(f"{file.relative_to(ROOT)}:{number}")
    assert not hits, "the word is in: " + ", ".join(hits)
