"""No issue number of this project's tracker in the code, its comments or the repository's file
names: code says what it does and why, and the history says which issue asked for it. The two
pre-registered stability rules are frozen by their SHA-256 (experiments/stability_prereg.py
refuses a rule whose hash differs), so their headers stay as registered. References to other
projects' trackers are written as their URLs."""

import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ISSUE = re.compile(r"\bissue[ _-]?\d+", re.IGNORECASE)
CODE = (".py", ".toml", ".sh", ".yml", ".yaml", ".cfg")
SKIPPED_DIRS = {".git", ".venv", "site", "node_modules", "__pycache__", ".pytest_cache", ".ruff_cache", ".hypothesis"}
FROZEN = {os.path.join("experiments", "stability_rule.toml"), os.path.join("experiments", "stability_rule_v2.toml")}


def _files():
    for folder, dirs, files in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d not in SKIPPED_DIRS and not d.startswith(".")]
        for name in files:
            yield os.path.relpath(os.path.join(folder, name), ROOT)


def test_no_file_or_folder_is_named_for_an_issue():
    named = [path for path in _files() if ISSUE.search(path)]
    assert not named, named


def test_no_code_or_comment_names_an_issue():
    found = []
    for path in _files():
        if (path.endswith(CODE) or os.path.basename(path) == "Makefile") and path not in FROZEN:
            with open(os.path.join(ROOT, path), encoding="utf-8", errors="replace") as f:
                found += [f"{path}:{n}: {line.strip()}" for n, line in enumerate(f, 1) if ISSUE.search(line)]
    assert not found, "\n".join(found)
