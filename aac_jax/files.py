"""Reading the files a command is given, with one clear line when one is damaged; writing a
single-file output without ever replacing a file aac-jax did not write; and rewriting the
generated part of a document.

Every JSON file a command reads (a run's ``config.json``, metrics, stability models, a sweep's
own records) goes through :func:`read_json`, so a truncated or foreign file gives one
:class:`~aac_jax.errors.BadInput` line that names the file and what is wrong with it, never a
parser's traceback.
"""

from __future__ import annotations

import json
import os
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


# Single-file outputs (--json, --out FILE.png/.gif/.mp4, --log): never a silent replacement.

FILE_SIGNATURE = "aac-jax-output"
"""The token every single file aac-jax writes carries near its start or end (a JSON key, a PNG
or GIF comment, MP4 metadata, a log's first line), so that a rerun may replace it and
``--overwrite`` is needed for anything else."""
_SCAN_BYTES = 1 << 16


def is_our_file(path: str) -> bool:
    """True when the file at ``path`` carries :data:`FILE_SIGNATURE` in its first or last 64 KiB."""
    token = FILE_SIGNATURE.encode()
    try:
        with open(path, "rb") as f:
            head = f.read(_SCAN_BYTES)
            f.seek(max(0, os.path.getsize(path) - _SCAN_BYTES))
            tail = f.read()
    except OSError:
        return False
    return token in head or token in tail


def file_target(path: str, overwrite: bool, flag: str) -> str:
    """The absolute path a single-file output goes to, checked before any work: ``~`` expanded,
    its folder must exist, it must not be a folder, and an existing file that aac-jax did not
    write is refused unless ``overwrite``."""
    path = os.path.abspath(os.path.expanduser(path))
    folder = os.path.dirname(path)
    if not os.path.isdir(folder):
        raise BadInput(f"{flag} {path!r}: its folder {folder!r} does not exist; create it or pass another path")
    if os.path.isdir(path):
        raise BadInput(f"{flag} {path!r} is a folder; pass a file name")
    if os.path.lexists(path) and not overwrite and not is_our_file(path):
        raise BadInput(
            f"{flag} {path!r} exists and was not written by aac-jax; pass --overwrite to replace it, "
            "or another path (nothing was changed)"
        )
    return path


def write_file(path: str, write) -> str:
    """Write one file atomically: ``write(tmp)`` fills a hidden file beside ``path``, which is then
    renamed onto it; on any failure the hidden file is removed and ``path`` is untouched."""
    path = os.path.abspath(path)
    root, ext = os.path.splitext(os.path.basename(path))
    tmp = os.path.join(os.path.dirname(path), f".{root}.partial{ext}")  # keeps the extension writers look at
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return path


def write_json_file(path: str, payload: dict, what: str) -> str:
    """A JSON object written atomically, signed as ours (``"aac-jax-output": what`` first)."""

    def write(tmp):
        with open(tmp, "w") as f:
            json.dump({FILE_SIGNATURE: what, **payload}, f, indent=2)

    return write_file(path, write)
