"""No docstring or page names a file the repository does not have: every path under one of the
repository's own folders that a module of aac_jax or envs, a docs page, the README or
BENCHMARKS names exists (a glob's prefix or a generated site page excepted, each listed with its
reason)."""

import glob
import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PATH = re.compile(r"(?<![\w/.<-])((?:aac_jax|envs|experiments|tests|docs|results|examples)/[\w./-]*\w)")
GENERATED = {
    # the site's results pages, made from the committed reports when the site is built (docs/hooks.py)
    *(f"results/{page}.md" for page in ("advisers", "benchmarks", "beyond", "compat", "flights", "paper",
                                         "pretrained-authors", "pretrained-sound", "td3", "fetch",
                                         "fetch-reach-cpu", "fetch-push-cpu", "fetch-push-gpu", "fetch-push-gpu-normalised", "fetch-push-gpu-update-heavy", "fetch-push-gpu-8-seeds",
                                         "fetch-pick-and-place-gpu-update-heavy", "paper32", "stability-prereg",
                                         "held-out", "held-out-reverse")),
}  # fmt: skip


def named_paths(text: str) -> set:
    return {m.group(1).rstrip(".") for m in PATH.finditer(text) if not any(c in m.group(1) for c in "*<>{}")}


def missing_in(path: str) -> list:
    found = []
    for ref in sorted(named_paths(open(path, encoding="utf-8").read()) - GENERATED):
        full = os.path.join(ROOT, ref)
        if not (os.path.exists(full) or glob.glob(full + "*")):
            found.append(ref)
    return found


def test_every_named_file_exists():
    pages = [os.path.join(ROOT, n) for n in ("README.md", "BENCHMARKS.md")]
    for folder in ("aac_jax", "envs", "docs"):
        for where, _, names in os.walk(os.path.join(ROOT, folder)):
            if os.sep + "reference" not in where:
                pages += [os.path.join(where, n) for n in names if n.endswith((".py", ".md"))]
    missing = {os.path.relpath(p, ROOT): m for p in pages if (m := missing_in(p))}
    assert not missing


def test_the_check_sees_a_file_that_is_not_there(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("see `aac_jax/envs/registry.py` and experiments/bench.py")
    assert missing_in(str(page)) == ["aac_jax/envs/registry.py"]
