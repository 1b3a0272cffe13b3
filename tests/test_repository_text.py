"""The repository speaks of itself alone: every file a text of the repository names exists in it, and no text
cites an issue-tracker number.

- **File links**: in the tracked text files (sources, docs, READMEs, the Makefile, pyproject.toml), each markdown
  link ``[text](target)`` of a markdown file that is not a URL or an anchor, each ``name.md`` and each path that
  starts at a folder of the repository (``docs/…``, ``tests/…``) or outside it (``reference/…``, ``../…``) must
  name an existing file, relative to the repository root or to the file's own directory. (Bare names of other
  files — ``Run.csv``, ``errors.json`` — are outputs, not links.)
- **Tracker numbers**: "issue 4", "issues 12", "issue #3" (any case) may not appear.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: the texts checked for links and tracker numbers
TEXT_SUFFIXES = {".py", ".md", ".toml", ".cfg", ".txt", ".json", ".xml"}
TEXT_NAMES = {"Makefile"}
#: data whose content is not prose (case definitions and reference tables are checked for nothing)
SKIP_DIRS = ("tests/data/",)
#: a path-like token: optional directories, a name, an extension
_PATH = re.compile(r"(?<![\w./:-])((?:\.\./|\./)?(?:[\w.-]+/)*[\w-][\w.-]*\.(?:md|py|csv|json|toml|xml|txt))(?![\w/])")
#: first folders that name places outside the repository
FOREIGN = {"..", "reference", "shared"}
#: names of files a run writes (outputs, not links)
OUTPUT_NAMES = {"table.md"}
#: a path with a placeholder folder or name (``cases/X/X_Def.xml``, ``<Case>``) is a template, not a link
_TEMPLATE = re.compile(r"(^|/)(X|NAME|CASE|DIROUT)(/|_|$)")
_MDLINK = re.compile(r"\]\(([^)\s]+)\)")
_ISSUE = re.compile(r"\bissues?\s+#?\d+", re.IGNORECASE)


def tracked_texts() -> list[Path]:
    out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout.split()
    files = []
    for rel in out:
        p = ROOT / rel
        if rel.startswith(SKIP_DIRS) or rel == "tests/test_repository_text.py" or not p.is_file():
            continue
        if p.suffix in TEXT_SUFFIXES or p.name in TEXT_NAMES:
            files.append(p)
    return files


def broken_links(path: Path, text: str) -> list[str]:
    """The file names in ``text`` (of ``path``) that exist neither from the repository root nor from its folder."""
    bad = []
    targets = []
    if path.suffix == ".md":
        targets += [t.split("#")[0] for t in _MDLINK.findall(text) if not re.match(r"^(\w+:|#)", t)]
    for t in _PATH.findall(text):
        first = t.split("/")[0] if "/" in t else None
        if t.split("/")[-1] in OUTPUT_NAMES or _TEMPLATE.search(t):
            continue
        if t.endswith(".md") or first in FOREIGN or (first is not None and (ROOT / first).is_dir()):
            targets.append(t)
    for t in targets:
        if t and not ((ROOT / t).exists() or (path.parent / t).exists()):
            bad.append(t)
    return bad


def test_the_link_checker_sees_a_missing_file(tmp_path):
    doc = ROOT / "docs" / "solver.md"
    assert broken_links(doc, "see [the solver](solver.md#where), rheology.md, docs/nnpost.md, Run.csv") == []
    assert broken_links(doc, "see reference/validation.md §3 and [x](../shared/a.md)") == \
        ["../shared/a.md", "reference/validation.md", "../shared/a.md"]
    assert broken_links(ROOT / "solver" / "run.py", "tests/data/nothing.csv, validation.md §1") == \
        ["tests/data/nothing.csv", "validation.md"]
    assert _ISSUE.search("needs the solver (issue 4)") and _ISSUE.search("Issues #12")
    assert not _ISSUE.search("known issues: none") and not _ISSUE.search("tissue 3")


@pytest.mark.parametrize("path", tracked_texts(), ids=lambda p: str(p.relative_to(ROOT)))
def test_texts_name_only_files_of_the_repository_and_no_tracker_numbers(path):
    text = path.read_text(encoding="utf-8", errors="replace")
    bad = broken_links(path, text)
    assert not bad, f"{path.relative_to(ROOT)}: names files the repository does not have: {', '.join(sorted(set(bad)))}"
    issues = sorted(set(m.group(0) for m in _ISSUE.finditer(text)))
    assert not issues, f"{path.relative_to(ROOT)}: cites the issue tracker: {', '.join(issues)}"
