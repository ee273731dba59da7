"""Every Python block of the README and of the documentation site (docs/) runs as pasted, from
the repository root, in a fresh interpreter (as a user would paste it), within about a minute
on 2 cores.  A docs page that includes a README block (``--8<--``) does not repeat it."""

from __future__ import annotations

import glob
import os
import re
import subprocess
import sys
import time

import pytest
from helpers import run_experiment

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUDGET_S = 120  # the slowest block: 74 s alone on 2 cores, 99 s beside the other CI worker's tests


def python_blocks(path: str) -> list[tuple[int, str]]:
    """(line number, code) of every ```python block of a Markdown file."""
    text = open(path, encoding="utf-8").read()
    blocks = []
    for match in re.finditer(r"^```python\n(.*?)^```$", text, flags=re.S | re.M):
        blocks.append((text[: match.start()].count("\n") + 1, match.group(1)))
    return blocks


PAGES = [
    "README.md",
    *sorted(os.path.relpath(p, ROOT) for p in glob.glob(os.path.join(ROOT, "docs", "**", "*.md"), recursive=True)),
]
BLOCKS = [(page, line, code) for page in PAGES for line, code in python_blocks(os.path.join(ROOT, page))]


def test_the_readme_and_the_docs_have_their_python_blocks():
    assert len([b for b in BLOCKS if b[0] == "README.md"]) >= 1
    assert len(BLOCKS) >= 6, [f"{page}:{line}" for page, line, _ in BLOCKS]


@pytest.mark.parametrize("page, line, code", BLOCKS, ids=[f"{page}:{line}" for page, line, _ in BLOCKS])
def test_a_readme_block_runs_as_pasted(page, line, code, tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "AAC_JAX_CPU_BACKEND", "PYTHONPATH")}
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-"], input=code, capture_output=True, text=True, cwd=ROOT, env=env, timeout=300
    )
    took = time.perf_counter() - start
    assert proc.returncode == 0, f"{page}:{line} failed:\n{proc.stderr[-3000:]}"
    assert "configure_cpu() was not called" not in proc.stderr  # every block that trains sets the CPU up first
    assert took < BUDGET_S, f"{page}:{line} took {took:.0f} s"


def test_the_demo_table_and_time_come_from_the_committed_record():
    """README's demo block is what experiments/demo_report.py renders from results/demo/ (make demo-record)."""
    proc = run_experiment("demo_report", "--check", timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
