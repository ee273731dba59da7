"""The one atomic output directory of every command that writes one (train, sweep).

Work happens in ``.<name>.partial`` beside ``<name>``; ``publish`` renames it into place at
the end, so a failed or interrupted command never leaves a half-written ``<name>``.  The
partial folder's name is fixed, so an interrupted sweep can be found again (``--resume``).

Every folder we write starts with a marker file, :data:`MARKER`, written before anything
else; when the folder is published the marker records every file in it with its SHA-256 (its
manifest), so a file of ours edited since (notes added to ``summary.txt``) counts as the user's.
``--overwrite`` replaces only a folder that holds the marker (one of our own runs) or an empty
one, and never the working directory, one of its parents, the home directory, the file
system's root or a repository root, whatever they hold.  Nor does it replace one of our folders
that holds a file aac-jax did not write: a file outside the manifest, without the signature of
our single files (:func:`aac_jax.files.is_our_file`, which files aac-jax adds to a run later,
such as ``stability.json`` or a heatmap, carry) and outside a marked sub-folder (a flight log's)
is a user's, and so is a file of the manifest whose content changed since: the folder is refused,
naming them.  Anything refused is refused before any work, with nothing touched.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from typing import Optional

from aac_jax.errors import BadInput

MARKER = ".aac-jax-output"
"""The file that says a folder was written by aac-jax (and so may be replaced by ``--overwrite``)."""
MARKER_TEXT = "written by aac-jax; --overwrite may replace this folder\n"


def manifest(folder: str) -> dict | None:
    """The files the marker of ``folder`` records, ``{relative path: SHA-256}`` (None as the hash of
    a file recorded by name only, by a marker from before hashes), or None: no marker, a folder
    still in flight, or a marker from before manifests (its files are all taken as ours)."""
    try:
        with open(os.path.join(folder, MARKER)) as f:
            text = f.read()
        files = json.loads(text.split("\n", 1)[1])["files"]
    except (OSError, IndexError, ValueError, KeyError, TypeError):
        return None
    return dict(files) if isinstance(files, dict) else dict.fromkeys(files)


def sha256(path: str) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def files_under(folder: str) -> list[str]:
    found = []
    for where, dirs, names in os.walk(folder):
        dirs.sort()
        found += [os.path.relpath(os.path.join(where, n), folder) for n in sorted(names)]
    return found


def foreign_files(folder: str) -> list[str]:
    """Files in one of our folders that aac-jax did not write, or that it wrote and someone edited
    since (named "NAME (edited)"); see the module docstring."""
    from aac_jax.files import is_our_file

    listed = manifest(folder)
    if listed is None:
        return []
    foreign = []
    for rel in files_under(folder):
        if rel == MARKER:
            continue
        parts = rel.split(os.sep)
        marked = any(
            os.path.isfile(os.path.join(folder, *parts[:i], MARKER)) for i in range(1, len(parts))
        )  # inside a marked sub-folder (a flight log of ours)
        path = os.path.join(folder, rel)
        if rel in listed:
            if listed[rel] is not None and sha256(path) != listed[rel]:
                foreign.append(f"{rel} (edited)")
        elif not marked and not is_our_file(path):
            foreign.append(rel)
    return foreign


def changed_since_published(path: str) -> Optional[list[str]]:
    """The files under ``path`` (a folder inside a published output of ours) that its manifest holds
    with another hash, or lacks: a damaged or edited checkpoint is found so, before a library reads
    it.  None where nothing is known (no marked folder above, or a manifest without hashes)."""
    path = os.path.abspath(path)
    folder = path
    while not os.path.isfile(os.path.join(folder, MARKER)):
        if os.path.dirname(folder) == folder:
            return None
        folder = os.path.dirname(folder)
    listed = manifest(folder)
    if not listed or any(h is None for h in listed.values()):
        return None
    return changed_files(path, listed, folder)


def changed_files(path: str, listed: dict, folder: Optional[str] = None) -> list[str]:
    """The files under ``path`` that ``listed`` (``{path relative to folder: sha256}``, ``folder``
    defaulting to ``path``) holds with another hash or lacks, and those it does not list."""
    folder = os.path.abspath(folder or path)
    path = os.path.abspath(path)
    prefix = os.path.relpath(path, folder)
    prefix = "" if prefix == "." else prefix + os.sep
    wanted = {rel: h for rel, h in listed.items() if rel.startswith(prefix)}
    changed = [rel for rel, h in wanted.items() if not os.path.isfile(os.path.join(folder, rel))
               or sha256(os.path.join(folder, rel)) != h]  # fmt: skip
    present = {os.path.join(prefix, rel) for rel in files_under(path)} if os.path.isdir(path) else set()
    return sorted(changed + [rel for rel in present if rel not in wanted])


def _write_manifest(folder: str, files: dict) -> None:
    with open(os.path.join(folder, MARKER), "w") as f:
        f.write(MARKER_TEXT + json.dumps({"files": dict(sorted(files.items()))}, indent=0) + "\n")


def add_to_manifest(path: str) -> None:
    """Record a file aac-jax adds to a published folder of ours later (``actors.msgpack``, say), with
    its hash, in the manifest of the nearest marked folder above it; nothing when there is none."""
    path = os.path.abspath(path)
    folder = os.path.dirname(path)
    while not os.path.isfile(os.path.join(folder, MARKER)):
        if os.path.dirname(folder) == folder:
            return
        folder = os.path.dirname(folder)
    listed = manifest(folder)
    if listed is None:
        return
    _write_manifest(folder, {**listed, os.path.relpath(path, folder): sha256(path)})


def file_hashes(folder: str) -> dict:
    """``{path relative to folder: sha256}`` of every file under ``folder`` but the marker."""
    return {f: sha256(os.path.join(folder, f)) for f in files_under(folder) if f != MARKER}


def record_manifest(folder: str) -> None:
    """Rewrite the marker of ``folder`` with every file now in it and its hash."""
    _write_manifest(folder, file_hashes(folder))


def partial_dir(out_dir: str) -> str:
    """Where the output in flight lives until it is renamed to ``out_dir``."""
    out_dir = os.path.abspath(os.path.expanduser(out_dir))
    return os.path.join(os.path.dirname(out_dir), "." + os.path.basename(out_dir) + ".partial")


def is_ours(folder: str) -> bool:
    """True when ``folder`` holds the marker that aac-jax writes first into every output folder."""
    return os.path.isfile(os.path.join(folder, MARKER))


def protected_reason(folder: str) -> str | None:
    """Why ``folder`` may never be replaced (the working directory, a parent of it, home, the
    root, a repository root), or None."""
    real = os.path.realpath(folder)
    cwd = os.path.realpath(os.getcwd())
    if real == cwd:
        return "it is the working directory"
    if cwd.startswith(real.rstrip(os.sep) + os.sep) or real == os.sep:
        return "it holds the working directory"
    if real == os.path.realpath(os.path.expanduser("~")):
        return "it is the home directory"
    if os.path.exists(os.path.join(real, ".git")):
        return "it is a repository root"
    return None


def check_replaceable(folder: str, what: str = "output directory") -> None:
    """Refuse to remove ``folder`` unless it is empty or one of our own outputs, and never a protected folder."""
    folder = os.path.abspath(folder)
    if not os.path.lexists(folder):
        return
    if os.path.islink(folder) or not os.path.isdir(folder):
        raise BadInput(f"{what} {folder!r} exists and is not a directory; nothing was changed")
    reason = protected_reason(folder)
    if reason:
        raise BadInput(f"refusing to replace {what} {folder!r}: {reason}; pass another --out")
    if os.listdir(folder) and not is_ours(folder):
        raise BadInput(
            f"refusing to replace {what} {folder!r}: it is not empty and was not written by aac-jax "
            f"(no {MARKER} in it); pass another --out, nothing was changed"
        )
    foreign = foreign_files(folder)
    if foreign:
        shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
        raise BadInput(
            f"refusing to replace {what} {folder!r}: it holds files aac-jax did not write, or wrote and "
            f"were edited since ({shown}); move them out or pass another --out, nothing was changed"
        )


def check_target(out_dir: str, overwrite: bool) -> None:
    """Refuse, before any work, an ``out_dir`` that is a file, a protected folder, or a non-empty
    folder (unless ``overwrite`` and it may be replaced: see :func:`check_replaceable`).  ``~`` is
    expanded, as a shell would (a quoted ``'~'`` otherwise becomes a folder named ``~``)."""
    out_dir = os.path.abspath(os.path.expanduser(out_dir))
    reason = protected_reason(out_dir)
    if reason:  # the output replaces the folder at the end, so even an empty one is refused
        raise BadInput(f"refusing to write output directory {out_dir!r}: {reason}; pass another --out")
    if os.path.lexists(out_dir):
        if os.path.islink(out_dir):
            raise BadInput(
                f"output path {out_dir!r} is a symbolic link (to {os.path.realpath(out_dir)!r}); an output folder "
                "is replaced as a whole, so pass the folder itself, not a link to it"
            )
        if not os.path.isdir(out_dir):
            raise BadInput(f"output path {out_dir!r} exists and is a file, not a folder")
        if os.listdir(out_dir):
            if not overwrite:
                if not is_ours(out_dir):  # --overwrite would be refused too: say so, not suggest it
                    raise BadInput(
                        f"output directory {out_dir!r} is not empty and was not written by aac-jax; pass another "
                        "--out (nothing was changed)"
                    )
                raise BadInput(f"output directory {out_dir!r} is not empty (pass --overwrite to replace it)")
            check_replaceable(out_dir)
    _check_parent_writable(out_dir)


def _check_parent_writable(out_dir: str) -> None:
    """The folder the output lands in can be created and written (its nearest existing folder writable)."""
    from aac_jax.files import check_writable

    existing = os.path.dirname(out_dir)
    while not os.path.isdir(existing):
        if os.path.lexists(existing):
            raise BadInput(f"output directory {out_dir!r}: {existing!r} is a file, not a folder; pass another --out")
        existing = os.path.dirname(existing)
    check_writable(existing, f"output directory {out_dir!r}")


def mark(folder: str) -> None:
    """Create ``folder`` (if needed) and write the marker into it first."""
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, MARKER), "w") as f:
        f.write(MARKER_TEXT)


LIVE = "LIVE.json"
"""In a partial folder while a process writes it: that process's id and host, so that a second
command given the same --out is refused instead of removing the folder under it."""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive
        return True
    return True


def check_not_live(partial: str) -> None:
    """Refuse, in one line, a partial folder that another live process on this host is writing (a
    lock left by a killed process, or written on another host, does not count)."""
    import json
    import socket

    try:
        with open(os.path.join(partial, LIVE)) as f:
            holder = json.load(f)
        pid, host = int(holder["pid"]), str(holder["host"])
    except (OSError, ValueError, KeyError, TypeError):
        return
    if pid != os.getpid() and host == socket.gethostname() and _alive(pid):
        raise BadInput(
            f"{partial} is being written by a command in progress (pid {pid}): wait for it to finish, or stop it "
            "(Ctrl-C keeps what it can resume) before you run again with this --out"
        )


def claim(partial: str) -> None:
    """Mark ``partial`` as written by this process (:data:`LIVE`), after :func:`check_not_live`."""
    import json
    import socket

    check_not_live(partial)
    with open(os.path.join(partial, LIVE), "w") as f:
        json.dump({"pid": os.getpid(), "host": socket.gethostname()}, f)


def release(partial: str) -> None:
    """This process no longer writes ``partial`` (kept to resume, or about to be published)."""
    try:
        os.remove(os.path.join(partial, LIVE))
    except OSError:
        pass


def begin(out_dir: str, overwrite: bool = False, first_files=None) -> str:
    """Check ``out_dir`` and return a fresh partial folder for it, marked and claimed by this
    process (:func:`claim`), after ``first_files(partial)`` has written what must be there from the
    start (a run's identity). An earlier partial folder of ours is removed, unless a live command
    is writing it. A stop or failure before this returns leaves no folder: a signal can land just
    after the folder is made, and a folder without its first files could be neither resumed nor
    told apart from one that can."""
    check_target(out_dir, overwrite)
    partial = partial_dir(out_dir)
    check_replaceable(partial, "partial output folder")
    check_not_live(partial)
    shutil.rmtree(partial, ignore_errors=True)
    try:
        os.makedirs(partial)
    except OSError as err:
        raise BadInput(f"cannot write output directory {os.path.abspath(out_dir)!r}: {err.strerror or err}") from None
    try:
        mark(partial)
        claim(partial)
        if first_files is not None:
            first_files(partial)
    except BaseException as err:
        shutil.rmtree(partial, ignore_errors=True)
        if isinstance(err, OSError):
            raise BadInput(
                f"cannot write output directory {os.path.abspath(out_dir)!r}: {err.strerror or err}"
            ) from None
        raise
    return partial


def publish(partial: str, out_dir: str) -> str:
    """Rename the finished ``partial`` to ``out_dir`` (replacing what was there, checked again) and return its path."""
    out_dir = os.path.abspath(os.path.expanduser(out_dir))
    release(partial)
    record_manifest(partial)
    if os.path.isdir(out_dir):
        check_replaceable(out_dir)  # something may have been put there while we worked
        shutil.rmtree(out_dir)
    os.replace(partial, out_dir)
    return out_dir


def discard(partial: str) -> None:
    """Remove the partial folder of a command that failed (only if it is ours)."""
    if os.path.isdir(partial) and (is_ours(partial) or not os.listdir(partial)):
        shutil.rmtree(partial, ignore_errors=True)
