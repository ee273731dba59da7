"""Reading the files a command is given, with one clear line when one is damaged; and rewriting
the generated part of a document.

Every JSON file a command reads (a run's ``config.json``, metrics, stability models, a sweep's
own records) goes through :func:`read_json`, so a truncated or foreign file gives one
:class:`~aac_jax.errors.BadInput` line that names the file and what is wrong with it, never a
parser's traceback.
"""

from __future__ import annotations

import json
from typing import Any

from aac_jax.errors import BadInput


def read_json(path: str, what: str = "file") -> Any:
    """The parsed content of the JSON file ``path``; BadInput naming it (as ``what``) when it is
    missing, unreadable or not JSON (e.g. truncated)."""
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except FileNotFoundError:
        raise BadInput(f"{path}: no such {what}") from None
    except OSError as err:
        raise BadInput(f"{path}: cannot read this {what} ({err.strerror or err})") from None
    except UnicodeDecodeError:
        raise BadInput(f"{path}: this {what} is damaged (not UTF-8 text)") from None
    except json.JSONDecodeError as err:
        raise BadInput(
            f"{path}: this {what} is damaged (not valid JSON at line {err.lineno}, column {err.colno}: {err.msg})"
        ) from None


def field(data: Any, key: str, path: str, what: str = "file") -> Any:
    """``data[key]`` of a file read by :func:`read_json`; BadInput naming the file when it lacks it."""
    if not isinstance(data, dict) or key not in data:
        raise BadInput(f"{path}: this {what} has no {key!r} (damaged, or not written by aac-jax)")
    return data[key]


def replace_between(path: str, begin: str, end: str, text: str) -> bool:
    """Replace what lies between the ``begin`` and ``end`` markers of the document ``path`` with
    ``text`` (atomically: written beside it, then renamed); False when it or a marker is missing."""
    import os

    if not os.path.isfile(path):
        return False
    with open(path) as f:
        content = f.read()
    if begin not in content or end not in content:
        return False
    head, rest = content.split(begin, 1)
    _, tail = rest.split(end, 1)
    with open(path + ".partial", "w") as f:
        f.write(head + begin + "\n" + text + "\n" + end + tail)
    os.replace(path + ".partial", path)
    return True
