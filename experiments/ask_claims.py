"""Ask finished sweeps the questions of a claims file: each sweep's record gets the claims (as asked
after its runs, with the date and the file), and its RESULTS.md and results.json are regenerated
from its saved metrics (which are not touched).

    python experiments/ask_claims.py --claims experiments/claims/paper.toml \\
        --sweeps results/paper results/beyond/sweeps/paper

What the committed sweeps of the paper's grid were asked this way is in their RESULTS.md ("Questions: asked
of these results on ..."); every report's questions are then the spec's own, as for a sweep run today.
"""

from __future__ import annotations

import dataclasses
import os
import time

from aac_jax.cli import parse_script
from aac_jax.run.sweep import claims as claims_lib
from aac_jax.run.sweep import report

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@dataclasses.dataclass(frozen=True)
class Args:
    """Flags of ask_claims.py."""

    claims: str
    """A claims file: [[claims]] tables and nothing else (experiments/claims/paper.toml)."""
    sweeps: tuple[str, ...]
    """Finished sweep folders (each with its config.json and metrics)."""
    when: str = ""
    """When the questions are asked (ISO time; default: now, in UTC)."""


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    claims = claims_lib.from_file(os.path.abspath(args.claims), os.path.abspath(args.claims))
    when = args.when or time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    source = os.path.relpath(os.path.abspath(args.claims), ROOT)
    for sweep in args.sweeps:
        print(f"wrote {report.ask(sweep, claims, source, when)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
