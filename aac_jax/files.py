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


def splice(content: str, begin: str, end: str, text: str) -> str | None:
    """``content`` with what lies between its first ``begin`` marker and the next ``end`` marker
    replaced by ``text`` (on lines of its own); None when a marker is missing."""
    if begin not in content:
        return None
    head, rest = content.split(begin, 1)
    if end not in rest:
        return None
    _, tail = rest.split(end, 1)
    return head + begin + "\n" + text + "\n" + end + tail


def replace_between(path: str, begin: str, end: str, text: str) -> bool:
    """:func:`splice` the document ``path`` in place (atomically); False when it or a marker is missing."""
    if not os.path.isfile(path):
        return False
    with open(path) as f:
        fresh = splice(f.read(), begin, end, text)
    if fresh is None:
        return False
    write_text(path, fresh)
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


FILE_HASH = "aac-jax-sha256"
"""The key of a JSON file of ours that holds the SHA-256 of the rest of its content, so an edit
to it (a key added by hand) makes it the user's file."""


def _content_hash(payload: dict) -> str:
    import hashlib

    return hashlib.sha256(json.dumps(payload, sort_keys=True, allow_nan=True).encode()).hexdigest()


def edited_since_written(path: str) -> bool:
    """True for a JSON file of ours whose content no longer matches the hash it was written with."""
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except (OSError, ValueError):
        return False
    if not isinstance(data, dict) or FILE_HASH not in data:
        return False
    rest = {k: v for k, v in data.items() if k not in (FILE_HASH,)}
    return _content_hash(rest) != data[FILE_HASH]


def check_writable(folder: str, what: str) -> None:
    """BadInput, before any work, unless a file can be created in ``folder`` (tried, then removed):
    permissions, a read-only file system and a full disk all show here rather than after the work."""
    import tempfile

    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".aac-jax-write-check-"):
            pass
    except OSError as err:
        raise BadInput(f"{what}: its folder {folder!r} cannot be written ({err.strerror or err})") from None


def check_out_text(path, flag: str) -> str:
    """``path`` as given for an output flag, refused when empty (an empty --out would mean the default)."""
    if path is not None and not str(path).strip():
        raise BadInput(f"{flag} is empty: pass a path, or leave {flag} out for the default")
    return path


def file_target(path: str, overwrite: bool, flag: str) -> str:
    """The absolute path a single-file output goes to, checked before any work: not empty, ``~``
    expanded, its folder must exist and be writable, it must not be a folder, and an existing file
    that aac-jax did not write (or wrote and someone edited since) is refused unless ``overwrite``."""
    check_out_text(path, flag)
    path = os.path.abspath(os.path.expanduser(path))
    folder = os.path.dirname(path)
    if os.path.lexists(folder) and not os.path.isdir(folder):
        raise BadInput(f"{flag} {path!r}: {folder!r} is a file, not a folder; pass another path")
    if not os.path.isdir(folder):
        raise BadInput(f"{flag} {path!r}: its folder {folder!r} does not exist; create it or pass another path")
    if os.path.isdir(path):
        raise BadInput(f"{flag} {path!r} is a folder; pass a file name")
    if os.path.lexists(path) and not overwrite:
        if not is_our_file(path):
            raise BadInput(
                f"{flag} {path!r} exists and was not written by aac-jax; pass --overwrite to replace it, "
                "or another path (nothing was changed)"
            )
        if edited_since_written(path):
            raise BadInput(
                f"{flag} {path!r} was written by aac-jax but edited since; pass --overwrite to replace it, "
                "or another path (nothing was changed)"
            )
    check_writable(folder, f"{flag} {path!r}")
    return path


def write_file(path: str, write) -> str:
    """Write one file atomically: ``write(tmp)`` fills a hidden file beside ``path`` (its folder
    made if needed), which is then renamed onto it; on any failure the hidden file is removed and
    ``path`` is untouched."""
    path = os.path.abspath(path)
    root, ext = os.path.splitext(os.path.basename(path))
    tmp = os.path.join(os.path.dirname(path), f".{root}.partial{ext}")  # keeps the extension writers look at
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        write(tmp)
        os.replace(tmp, path)
    except OSError as err:  # checked before the work, but a disk may fill or a mount turn read-only since
        if os.path.exists(tmp):
            os.remove(tmp)
        raise BadInput(f"cannot write {path!r} ({err.strerror or err})") from None
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return path


def write_text(path: str, text: str) -> str:
    """``text`` written to ``path`` atomically (:func:`write_file`)."""

    def write(tmp):
        with open(tmp, "w") as f:
            f.write(text)

    return write_file(path, write)


def check_page(path: str, text: str, source: str) -> int:
    """A report's ``--check``: 0 and "PATH is current" when ``path`` holds exactly ``text``, else 1
    and "PATH differs from what SOURCE give"."""
    current = os.path.isfile(path) and open(path).read() == text
    print(f"{path} is current" if current else f"{path} differs from what {source} give", flush=True)
    return 0 if current else 1


def write_or_check_page(path: str, text: str, check: bool, source: str) -> int:
    """A report's page: with ``check``, :func:`check_page`; else ``text`` written (atomically) and said."""
    if check:
        return check_page(path, text, source)
    write_text(path, text)
    print(f"wrote {path}")
    return 0


def save_figure(fig, path: str, dpi: int = 110, signed: bool = False) -> str:
    """A Matplotlib figure laid out (``tight_layout``), saved to ``path`` atomically (:func:`write_file`;
    ``signed``: with :data:`FILE_SIGNATURE` in its metadata, for a single-file
    output a rerun may replace) and closed; returns ``path``."""
    import matplotlib.pyplot as plt  # only where a figure is drawn: importing aac_jax stays light

    fig.tight_layout()
    metadata = {"Software": FILE_SIGNATURE} if signed else None
    try:
        write_file(path, lambda tmp: fig.savefig(tmp, dpi=dpi, metadata=metadata))
    finally:
        plt.close(fig)
    return path


def write_json(path: str, payload: Any, indent: int = 2, allow_nan: bool = True) -> str:
    """``payload`` as JSON, written atomically as it is (a result file: no signature added)."""
    return write_text(path, json.dumps(payload, indent=indent, allow_nan=allow_nan))


def write_json_file(path: str, payload: dict, what: str) -> str:
    """A JSON object written atomically, signed as ours (``"aac-jax-output": what`` first) and with
    the hash of its content (:data:`FILE_HASH`), so a later edit makes it the user's."""
    content = {FILE_SIGNATURE: what, **payload}
    return write_json(path, {**content, FILE_HASH: _content_hash(json.loads(json.dumps(content, allow_nan=True)))})
