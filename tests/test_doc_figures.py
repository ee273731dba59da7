"""The figures the README and the docs quote come from committed files: every span
``<!-- fig:NAME -->`` is what experiments/doc_figures.py renders, an unknown span is refused, and
no measured-looking figure (a time, a percentage, a ratio) stands outside a span or a rendered
block unless it is a setting listed below with its reason."""

import os
import re

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MEASURED = re.compile(
    r"(?<![\w.])\d[\d,]*(?:\.\d+)?\s?(?:%|x\b|s\b|ms\b|min\b|minutes\b|h\b|hours\b|env steps/s)"
    r"|\b(?:under|about|within|in) (?:a|one) (?:minute|hour)\b"
    # a ratio in words: "2.5 to 2.7 times", "3 times faster", "4-fold", "twice as fast"
    r"|(?<![\w.])\d[\d,]*(?:\.\d+)?(?:\s?(?:to|-|–)\s?\d[\d,]*(?:\.\d+)?)?[\s-]?(?:times\b|fold\b)"
    r"|\b(?:twice|thrice|half) as (?:fast|slow|long|large|many|much)\b"
)
# (page, the figure with a little context): settings and definitions, not measurements
SETTINGS = [
    ("README.md", r"a 5x horizon"),  # the longer horizon, a setting of the protocol
    ("docs/cli.md", r"4x the seeds"),  # the spec's seed count
    ("docs/method.md", r"\b(0\.05|0\.1) s\b|\b1 ms\b|\b1 s\b"),  # control steps, filter constant, PX4's rule
    ("docs/python-api.md", r"5 % of the initial error|\(, 120 s"),  # the settling band; the test's budget
    # timeouts, rates, the CI level; the load test's flight length and its clock bound
    ("docs/tutorials/mavlink.md", r"\b(0\.25|1\.5|0\.5|1|2|3) s\b|\b5 ms\b|95 %|20 s flight|50 ms of the"),
    ("docs/tutorials/own-env.md", r"\b(0\.05|0\.1) s\b|\b1 ms\b|50 x 1 ms"),  # control steps
    ("docs/tutorials/pretrained.md", r"1 x sigma|10 % of the steps|95 %|5x it"),  # the grid, the window, the level
    ("docs/tutorials/sweep.md", r"3 x 3 grid|95 %"),  # the grid's shape, the level
    (
        "docs/tutorials/fetch.md",
        r"\b0\.002 s\b|\b0\.04 s\b|90 %|95 %|100,000 env steps/s|under 30 s",
    ),  # Gymnasium-Robotics' physics and control steps; the test's bar; the level; the Fetch step's speed goal
]


def _stripped(text: str) -> str:
    """The prose: code, rendered spans and marked blocks removed."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    text = re.sub(r"<!-- fig:[a-z0-9_]+ -->.*?<!-- /fig -->", "", text, flags=re.S)
    text = re.sub(r"<!-- ([a-z0-9_]+):begin -->.*?<!-- \1:end -->", "", text, flags=re.S)
    text = re.sub(r"<!-- bench:([a-z0-9_]+) -->.*?<!-- /bench:\1 -->", "", text, flags=re.S)
    return re.sub(r"`[^`\n]*`", "", text)


def unbacked(page: str, text: str) -> list[str]:
    allowed = [re.compile(p) for where, p in SETTINGS if where == page]
    found = []
    for line in _stripped(text).splitlines():
        for m in MEASURED.finditer(line):
            context = line[max(0, m.start() - 25) : m.end() + 25]
            if not any(a.search(context) for a in allowed):
                found.append(context)
    return found


def test_every_figure_span_is_what_its_committed_files_give(experiment):
    figures = experiment("doc_figures")
    stale = []
    for path in figures.pages():
        text = open(path).read()
        if figures.render(text) != text:
            stale.append(os.path.relpath(path, ROOT))
    assert not stale, f"run python experiments/doc_figures.py: {stale}"
    assert sum(len(figures.SPAN.findall(open(p).read())) for p in figures.pages()) >= 8


def test_an_unknown_span_is_refused(experiment):
    with pytest.raises(KeyError, match="unknown figure 'made_up'"):
        experiment("doc_figures").render("a <!-- fig:made_up -->12 %<!-- /fig --> b")


def test_no_measured_figure_outside_a_span(experiment):
    pages = experiment("doc_figures").pages()
    found = {os.path.relpath(p, ROOT): unbacked(os.path.relpath(p, ROOT), open(p).read()) for p in pages}
    assert not {p: f for p, f in found.items() if f}
    # and the checker sees one: a timing typed into prose
    assert unbacked("README.md", "The sweep takes about 15 min on the CPU.") == [
        "The sweep takes about 15 min on the CPU."
    ]
    assert unbacked("docs/python-api.md", "runs in under a minute") != []
    # and a ratio typed in words, the audit's own example among them
    for typed in ("the sweep ran 2.5 to 2.7 times faster", "a 4-fold speed-up", "3 times the rate", "twice as fast"):
        assert unbacked("README.md", f"On the H100 {typed} than before.") != [], typed
    assert unbacked("README.md", "Each seed trains one actor.") == []


def test_no_page_or_docstring_cites_a_reference_file_the_repository_does_not_have():
    import glob

    for folder in ("aac_jax", "envs", "docs"):
        for path in glob.glob(os.path.join(ROOT, folder, "**", "*.*"), recursive=True):
            if path.endswith((".py", ".md")):
                assert "REFERENCE.md" not in open(path).read(), path
    assert "REFERENCE.md" not in open(os.path.join(ROOT, "README.md")).read()
