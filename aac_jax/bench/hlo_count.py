"""Counting what becomes a kernel launch in a compiled XLA program (for the benchmarks).

``kernels_per_iteration(compiled_text, trip_count)`` finds the ``while`` loop that XLA
marked with ``known_trip_count == trip_count`` (the training scan) and counts the
launches of one of its iterations: fusions, library calls (``custom-call``: cuBLAS
matmuls and the like) and the other unfused ops that run as kernels of their own,
following nested loops (times their trip counts) and conditionals (the costlier
branch).  It is a static proxy: what really launches also depends on the runtime.
"""

from __future__ import annotations

import re
from typing import NamedTuple

from aac_jax.errors import BadInput

_HEAD = re.compile(r"^(?:ENTRY )?%(\S+) \(.*\{$")
_OP = re.compile(r"= .*? ([a-z][a-z0-9\-_]*)\(")
_FREE = {
    "parameter",
    "constant",
    "tuple",
    "get-tuple-element",
    "bitcast",
    "after-all",
    "partition-id",
    "replica-id",
    "opt-barrier",
    "copy-start",
    "copy-done",
    "add-dependency",
}


class KernelCount(NamedTuple):
    fusions: int
    library_calls: int
    other_kernels: int

    @property
    def total(self) -> int:
        return self.fusions + self.library_calls + self.other_kernels


def computations(text: str) -> dict[str, list[str]]:
    """The program's computations: name -> instruction lines."""
    out, name = {}, None
    for line in text.splitlines():
        head = _HEAD.match(line)
        if head:
            name = head.group(1)
            out[name] = []
        elif name is not None and line.strip() and line.strip() != "}":
            out[name].append(line)
    return out


def _count(comps, name: str, seen=()) -> KernelCount:
    fusions = library = other = 0
    for line in comps.get(name, []):
        op = _OP.search(line)
        if not op:
            continue
        kind = op.group(1)
        if kind == "fusion":
            fusions += 1
        elif kind == "custom-call":
            library += 1
        elif kind == "while":
            body = re.search(r"body=%([^\s,]+)", line).group(1)
            trips = re.search(r'known_trip_count":\{"n":"(\d+)"', line)
            inner = _count(comps, body, seen + (name,))
            n = int(trips.group(1)) if trips else 1
            fusions, library, other = (
                fusions + n * inner.fusions,
                library + n * inner.library_calls,
                other + n * inner.other_kernels,
            )
        elif kind == "conditional":
            branches = (
                re.findall(r"%([^\s,{}]+)", line.split("branch_computations=")[-1])
                if "branch_computations=" in line
                else [
                    re.search(r"true_computation=%([^\s,]+)", line).group(1),
                    re.search(r"false_computation=%([^\s,]+)", line).group(1),
                ]
            )
            best = max((_count(comps, b, seen + (name,)) for b in branches), key=lambda k: k.total)
            fusions, library, other = fusions + best.fusions, library + best.library_calls, other + best.other_kernels
        elif kind in ("call", "async-start"):
            callee = re.search(r"(?:to_apply|calls)=%([^\s,]+)", line)
            if callee:
                inner = _count(comps, callee.group(1), seen + (name,))
                fusions, library, other = (
                    fusions + inner.fusions,
                    library + inner.library_calls,
                    other + inner.other_kernels,
                )
        elif kind not in _FREE and not kind.endswith("-done"):
            other += 1
    return KernelCount(fusions, library, other)


def kernels_per_iteration(text: str, trip_count: int) -> KernelCount:
    """Launches of one iteration of the loop that runs ``trip_count`` times (see the module docstring)."""
    comps = computations(text)
    for lines in comps.values():
        for line in lines:
            if " while(" in line and f'"known_trip_count":{{"n":"{trip_count}"}}' in line:
                return _count(comps, re.search(r"body=%([^\s,]+)", line).group(1))
    raise BadInput(f"no while loop with a known trip count of {trip_count} in the program")


def kernels_of_program(text: str) -> KernelCount:
    """Launches of one execution of the whole program (the ENTRY computation)."""
    comps = computations(text)
    entry = next(line for line in text.splitlines() if line.startswith("ENTRY"))
    return _count(comps, _HEAD.match(entry).group(1))
