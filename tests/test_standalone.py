"""The repository stands alone: no file cites documents or trackers that do not ship with it.

Code, tests, README, configs and docstrings cite README sections or code. This scans every
text file of the checkout (``git ls-files`` when it is a git work tree, else every file not
matched by ``.gitignore``, as in the copy that ``.ci/run`` tests) for the names of external
spec documents, paths into a sibling ``shared`` folder, and tracker references such as
"issue" followed by a number.
"""

from __future__ import annotations

import fnmatch
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Built from pieces so that this file's own pattern definitions do not match themselves.
_DOCUMENTS = ("MODEL", "INTERFACE", "VALIDATION", "ARCHITECTURE", "TAICHI")
FORBIDDEN = re.compile(
    "|".join(
        [r"\b(?:" + "|".join(_DOCUMENTS) + r")" + r"\.md\b",
         r"\.\./" + "shared",
         "shared" + r"/(?:spec|data)\b",
         r"\b[Ii]" + r"ssues?\s*#?\s*\d"]
    )
)


def _ignored_names() -> list[str]:
    gitignore = ROOT / ".gitignore"
    lines = gitignore.read_text().splitlines() if gitignore.exists() else []
    return [line.strip().rstrip("/") for line in lines if line.strip() and not line.startswith("#")] + [".git"]


def repository_files() -> list[Path]:
    """Tracked and untracked-not-ignored files; without git, every file not matched by .gitignore."""
    try:
        listed = subprocess.run(
            ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
            cwd=ROOT, capture_output=True, check=True,
        ).stdout.decode().split("\0")
        inside = subprocess.run(["git", "rev-parse", "--show-toplevel"], cwd=ROOT, capture_output=True,
                                text=True, check=True).stdout.strip()
        if Path(inside).resolve() == ROOT:
            return [ROOT / name for name in listed if name and (ROOT / name).is_file()]
    except (OSError, subprocess.CalledProcessError):
        pass
    ignored = _ignored_names()
    files = []
    for path in ROOT.rglob("*"):
        parts = path.relative_to(ROOT).parts
        if any(fnmatch.fnmatch(part, pattern) for part in parts for pattern in ignored):
            continue
        if path.is_file():
            files.append(path)
    return files


def _text(path: Path) -> str | None:
    data = path.read_bytes()
    if b"\0" in data:
        return None  # binary (figures)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def test_the_scan_sees_the_repository():
    names = {path.relative_to(ROOT).as_posix() for path in repository_files()}
    assert {"README.md", "pyproject.toml", "tests/test_standalone.py", "tests/data/golden_public.csv"} <= names
    assert not any(name.startswith(".venv/") for name in names)


def test_the_pattern_finds_what_it_must():
    cited = ["see " + "MODEL" + ".md §7", "../" + "shared" + "/data/x.csv", "fixed in " + "iss" + "ue 5",
             "(Iss" + "ue #12)", "shared" + "/spec/"]
    assert all(FORBIDDEN.search(text) for text in cited)
    assert not FORBIDDEN.search("README, *Statuses and structures*; tests/data/README.md; /shared/runs/fsa")


def test_no_file_cites_external_documents_or_issue_numbers():
    hits = []
    for path in repository_files():
        text = _text(path)
        if text is None:
            continue
        for number, line in enumerate(text.splitlines(), start=1):
            if FORBIDDEN.search(line):
                hits.append(f"{path.relative_to(ROOT).as_posix()}:{number}: {line.strip()[:120]}")
    assert not hits, "files cite what does not ship with the repository:\n" + "\n".join(hits)
