"""The one exception type for bad input.

Our own validation raises :class:`BadInput` for anything a user gave that cannot be used: a
flag out of its range, a damaged or mismatched file, an unknown env.  The CLI reports it as
one line and exit status 2; every other exception is a bug, reported with its traceback and
exit status 1.  It subclasses ``ValueError``, so code that catches ``ValueError`` from the
Python API keeps working.
"""

from __future__ import annotations


class BadInput(ValueError):
    """Input that cannot be used; its message says what and, where it helps, how to fix it."""


def first_line(err: BaseException, limit: int = 200) -> str:
    """The first line of an exception's message, cut to ``limit`` characters (for foreign errors
    whose messages run to pages, like TensorStore's)."""
    text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."
