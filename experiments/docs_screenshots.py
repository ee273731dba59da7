"""Screenshots of the documentation site's widest pages in headless Chromium, to look at whether
code blocks and tables wrap or scroll inside their box (rather than being cut off at the edge).

    python experiments/docs_screenshots.py --out runs/docs-screenshots

Builds the site (``mkdocs build --strict``) into a temporary folder, serves it on localhost and
writes one PNG per page at a laptop's width and at a phone's.  Needs Chromium
(``apt-get install chromium``; ``--chromium`` names another binary).
"""

from __future__ import annotations

import dataclasses
import functools
import http.server
import os
import shutil
import subprocess
import sys
import tempfile
import threading

from aac_jax.cli import parse_script, script_error

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PAGES = ("index.html", "reference/cli/index.html", "tutorials/own-env/index.html", "tutorials/pretrained/index.html")
WIDTHS = {"laptop": (1280, 2600), "phone": (420, 3000)}


@dataclasses.dataclass(frozen=True)
class Args:
    """Screenshot the docs site's widest pages."""

    out: str = os.path.join("runs", "docs-screenshots")
    """Folder for the PNGs."""
    chromium: str = "chromium"
    """The Chromium binary."""


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    browser = shutil.which(args.chromium)
    if browser is None:
        script_error(f"no {args.chromium!r} on PATH: apt-get install chromium, or pass --chromium")
    site = tempfile.mkdtemp(prefix="aac-jax-site-")
    mkdocs = os.path.join(os.path.dirname(sys.executable), "mkdocs")
    subprocess.run([mkdocs, "build", "--strict", "--quiet", "-d", site], cwd=ROOT, check=True)
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=site)
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    os.makedirs(args.out, exist_ok=True)
    profile = tempfile.mkdtemp(prefix="aac-jax-chromium-")
    try:
        for page in PAGES:
            for name, (width, height) in WIDTHS.items():
                png = os.path.join(args.out, page.replace("/index.html", "").replace("/", "_").replace(".html", "")
                                   + f"_{name}.png")  # fmt: skip
                subprocess.run(
                    [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                     "--disable-background-networking", "--disable-component-update", "--disable-sync",
                     f"--user-data-dir={profile}", f"--window-size={width},{height}",
                     f"--screenshot={os.path.abspath(png)}", f"http://127.0.0.1:{server.server_port}/{page}"],
                    check=True, capture_output=True, timeout=120,
                )  # fmt: skip
                print(f"wrote {png}")
    finally:
        server.shutdown()
        shutil.rmtree(site, ignore_errors=True)
        shutil.rmtree(profile, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
