"""mkdocs hooks: the command-line reference made from the commands themselves, the results
pages made from the committed results (with their figures), and links into the repository
made to work on the site.

Nothing here is typed by hand: ``reference/cli.md`` is every command's ``--help`` as
``aac-jax`` prints it, and each results page is the committed Markdown of a report, so the
site cannot drift from the code or from the measurements.
"""

from __future__ import annotations

import contextlib
import glob
import io
import os
import posixpath
import re

from mkdocs.structure.files import File

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = (  # (site page, committed report); the report's folder's figures come with it
    ("results/paper.md", "results/paper/RESULTS.md"),
    ("results/paper32.md", "results/paper32/RESULTS.md"),
    ("results/stability-prereg.md", "results/beyond/stability_prereg/PREREG.md"),
    ("results/held-out.md", "results/beyond/held_out/ADVISERS.md"),
    ("results/held-out-reverse.md", "results/beyond/held_out_reverse/ADVISERS.md"),
    ("results/td3.md", "results/td3_msd/RESULTS.md"),
    ("results/benchmarks.md", "BENCHMARKS.md"),
    ("results/beyond.md", "results/beyond/REPORT.md"),
    ("results/advisers.md", "results/beyond/ADVISERS.md"),
    ("results/flights.md", "results/beyond/flights/like_for_like/FLIGHTS.md"),
    ("results/pretrained-authors.md", "results/pretrained/AUTHORS_PROTOCOL.md"),
    ("results/pretrained-sound.md", "results/pretrained/SOUND_PROTOCOL.md"),
    ("results/compat.md", "results/compat/COMPAT.md"),
    ("results/fetch.md", "results/fetch/FETCH.md"),
    ("results/fetch-reach-cpu.md", "results/fetch/reach_cpu/RESULTS.md"),
    ("results/fetch-push-cpu.md", "results/fetch/push_cpu/RESULTS.md"),
    ("results/fetch-push-gpu.md", "results/fetch/push_gpu/RESULTS.md"),
    ("results/fetch-push-gpu-normalised.md", "results/fetch/push_gpu_normalised/RESULTS.md"),
    ("results/fetch-push-gpu-update-heavy.md", "results/fetch/push_gpu_update_heavy/RESULTS.md"),
    ("results/fetch-push-gpu-8-seeds.md", "results/fetch/push_gpu_8_seeds/RESULTS.md"),
    ("results/fetch-pick-and-place-gpu-update-heavy.md", "results/fetch/pick_and_place_gpu_update_heavy/RESULTS.md"),
)
LINK = re.compile(r"(!?)\[([^\]]*)\]\(([^)\s]+)\)")


def cli_reference() -> str:
    """Every command's --help, in the order ``aac-jax`` lists them."""
    from aac_jax import cli

    parts = [
        "# Command reference\n",
        "Each command's `--help`, as `aac-jax COMMAND --help` prints it (made from the commands "
        "when the site is built). [The command line](../cli.md) explains the flags they share.\n",
    ]
    columns = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "76"  # the width of the page's content column, so no line is cut
    try:
        for name in cli.commands():
            text = io.StringIO()
            with contextlib.redirect_stdout(text), contextlib.suppress(SystemExit):
                cli.parse([name, "--help"])
            parts.append(f"## `aac-jax {name}`\n\n```text\n{text.getvalue().rstrip()}\n```\n")
    finally:
        if columns is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = columns
    return "\n".join(parts)


def results_page(source: str, page: str) -> tuple[str, list]:
    """The report's Markdown, its figures shown at the end, and the figures' (site path, file)."""
    text = open(os.path.join(ROOT, source), encoding="utf-8").read()
    folder = os.path.dirname(os.path.join(ROOT, source))
    figures = sorted(glob.glob(os.path.join(folder, "*.png")))
    assets = [(f"{page[:-3]}/{os.path.basename(f)}", f) for f in figures]
    note = f"\n\n---\n\n*From `{source}` in the repository.*\n"
    if figures:
        shown = "\n\n".join(
            f"![{os.path.basename(f)}]({posixpath.basename(page[:-3])}/{os.path.basename(f)})" for f in figures
        )
        text += f"\n\n## Figures\n\n{shown}\n"
    return text + note, assets


def on_files(files, config):
    files.append(File.generated(config, "reference/cli.md", content=cli_reference()))
    for page, source in RESULTS:
        text, assets = results_page(source, page)
        files.append(File.generated(config, page, content=text))
        for uri, path in assets:
            files.append(File.generated(config, uri, abs_src_path=path))
    return files


def _site_target(target: str, page_uri: str, docs: set) -> str | None:
    """The site page a repository path stands for, relative to the page: paths as the README
    writes them (from the repository root), or, on a results page, from its report's folder."""
    path, _, anchor = target.partition("#")
    here = posixpath.dirname(page_uri)
    if posixpath.normpath(posixpath.join(here, path)) in docs:
        return target  # a link between pages of the site
    source = dict(RESULTS).get(page_uri)
    if source and not path.startswith("/"):
        path = posixpath.normpath(posixpath.join(posixpath.dirname(source), path))
    repo = posixpath.normpath(path.lstrip("./")) if not path.startswith("../") else None
    for site, source in RESULTS:
        if repo == source:
            return posixpath.relpath(site, here or ".") + (f"#{anchor}" if anchor else "")
    if repo and repo.startswith("docs/") and repo[5:] in docs:
        return posixpath.relpath(repo[5:], here or ".")
    return None


def on_page_markdown(markdown, page, config, files):
    """A link to a repository file that is not on the site becomes its text (the path, in code)."""
    docs = {f.src_uri for f in files}

    def fix(match):
        bang, text, target = match.groups()
        if re.match(r"^[a-z]+:|^#", target):
            return match.group(0)
        site = _site_target(target, page.file.src_uri, docs)
        if site is not None:
            return f"{bang}[{text}]({site})"
        if bang:
            return match.group(0)
        return text if text.startswith("`") else f"{text} (`{target}`)"

    return LINK.sub(fix, markdown)
