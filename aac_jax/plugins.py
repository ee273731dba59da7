"""One plug-in mechanism for every registry of aac-jax: envs, agents and adviser kinds.

Each registry (:mod:`aac_jax.envs.registry`, :mod:`aac_jax.agents`,
:mod:`aac_jax.advising.registry`) is a :class:`Registry`: a name maps to its object, given
either as the object itself or as the text ``module:Name`` (or ``path/to/file.py:Name``),
imported on first use.  The registry's own protocol check runs once, when the object is first
resolved, and a broken plug-in is one :class:`~aac_jax.errors.BadInput` line naming what it
lacks.

Plug-ins reach every command three ways:

* **installed**: a distribution declares entry points in the group of the registry, named by
  the name they register under (Python's entry-points mechanism, as pytest and Gymnasium use)::

      [project.entry-points."aac_jax.agents"]
      fixed_sac = "my_package.agent:FixedSAC"
      [project.entry-points."aac_jax.envs"]
      toy_line = "my_package.env:ToyLine"
      [project.entry-points."aac_jax.adviser_kinds"]
      leaky = "my_package.kind:KIND"

  They are listed (without importing them) the first time a registry is asked for a name it
  does not know or for all its names;
* **named**: ``--plugin MODULE`` (or ``--plugin path/file.py``) on any command, or the
  ``AAC_JAX_PLUGINS`` variable (comma-separated), imports the module first; its own
  ``register(...)`` calls do the rest.  From Python: :func:`load`;
* **called**: ``register(...)`` on the registry, from any script.

Nothing here runs at import, and nothing touches the process beyond importing the modules asked for.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import sys
from typing import Any, Callable, NamedTuple, Optional

from aac_jax.errors import BadInput, first_line

ENV_VAR = "AAC_JAX_PLUGINS"
"""The variable the CLI reads for plug-in modules to import first (comma-separated), beside --plugin."""


class Entry(NamedTuple):
    """One registered name: its object or the ``module:Name`` text that gives it, and where it came from."""

    target: Any
    origin: str
    """``aac-jax`` (shipped), ``register()``, or ``entry point of DIST``."""
    options: tuple
    """Registry-specific extras as ((key, value), ...) (an env's config class and variants, say)."""


def is_reference(value) -> bool:
    """Whether ``value`` is the text ``module:Name`` or ``file.py:Name`` (not an object)."""
    return isinstance(value, str) and ":" in value


def _module_from_file(path: str, given: str, name: Optional[str] = None):
    """The module of the Python file ``path``, imported once per path: as ``name``, or by default
    under a name derived from the path (so two files of one name in different folders are two
    modules)."""
    if name is None:
        tag = hashlib.sha256(path.encode()).hexdigest()[:8]
        name = f"aac_jax_plugin_{os.path.splitext(os.path.basename(path))[0]}_{tag}"
    module = sys.modules.get(name)
    if module is not None and getattr(module, "__file__", None) == path:
        return module
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up while a class is made
    try:
        spec.loader.exec_module(module)
    except Exception as err:  # the user's file: a syntax error, or anything it raises at import
        del sys.modules[name]
        where = f" (line {err.lineno})" if isinstance(err, SyntaxError) and err.lineno else ""
        text = str(err).splitlines()[0] if str(err) else ""
        raise BadInput(f"{given} failed to import{where}: {type(err).__name__}: {text}") from None
    return module


def import_module(where: str, given: Optional[str] = None, as_name: Optional[str] = None):
    """The module ``where``: a dotted module name, or the path of a ``.py`` file; BadInput when it
    cannot be imported, or raises at import (``given`` names it in the message).  The one loader of
    user files: plug-ins, ``--import``'s Gymnasium modules and ``FILE.py:NAME`` policies.
    ``as_name``: the name a file is imported as (default one derived from its path), for a file that
    others import by its own name, as a Gymnasium registration's ``module:Class`` does."""
    given = given or repr(where)
    if where.endswith(".py"):
        path = os.path.abspath(where)
        if not os.path.isfile(path):
            raise BadInput(f"{given}: no file {where!r}")
        return _module_from_file(path, given, as_name)
    try:
        return importlib.import_module(where)
    except ImportError as err:
        raise BadInput(f"{given}: cannot import module {where!r} ({type(err).__name__}: {err})") from None
    except Exception as err:  # the module itself raised at import
        raise BadInput(f"{given} failed to import: {type(err).__name__}: {first_line(err)}") from None
    except Exception as err:  # the module raised while importing
        raise BadInput(f"{given}: module {where!r} failed to import: {type(err).__name__}: {err}") from None


def resolve(reference: str, what: str):
    """The object named by ``module:Name`` or ``path/file.py:Name``; BadInput naming ``what`` otherwise."""
    where, _, attr = reference.rpartition(":")
    if not where or not attr:
        raise BadInput(f"{what} {reference!r}: expected module:Name or path/file.py:Name")
    module = import_module(where, f"{what} {reference!r}")
    if not hasattr(module, attr):
        raise BadInput(f"{what} {reference!r}: module {where!r} has no {attr!r}")
    return getattr(module, attr)


_LOADED: list = []
"""What :func:`load` imported in this process, in order (a worker process it starts loads the same)."""


def load(modules, source: str = "") -> list:
    """Import each plug-in module (dotted name or ``file.py``) for the ``register`` calls it makes;
    the modules, in order.  What ``--plugin`` and ``AAC_JAX_PLUGINS`` do; ``source`` says where
    the names came from, in a refusal (e.g. "from AAC_JAX_PLUGINS")."""
    out = []
    for name in (str(m).strip() for m in modules):
        if name:
            out.append(import_module(name, f"plug-in {name!r}{' ' + source if source else ''}"))
            where = os.path.abspath(name) if name.endswith(".py") else name
            if where not in _LOADED:
                _LOADED.append(where)
    return out


def loaded() -> tuple[str, ...]:
    """The plug-in modules :func:`load` imported in this process (files by absolute path)."""
    return tuple(_LOADED)


def from_environment(environ) -> list[str]:
    """The plug-in modules the ``AAC_JAX_PLUGINS`` entry of ``environ`` names (read, never written)."""
    return [m.strip() for m in environ.get(ENV_VAR, "").split(",") if m.strip()]


def _entry_points(group: str) -> list:
    from importlib.metadata import entry_points

    return list(entry_points(group=group))


class Registry:
    """Names -> objects of one kind, resolved lazily and checked once.

    ``check(name, obj, options) -> obj`` is the registry's protocol check: it returns what the
    registry hands out (the object itself, or a record made from it) or raises BadInput."""

    def __init__(self, what: str, group: str, check: Callable[[str, Any, dict], Any]):
        self.what = what
        """How messages name one entry ("env", "agent", "adviser kind")."""
        self.group = group
        """The entry-points group installed plug-ins declare themselves in."""
        self._check = check
        self._entries: dict[str, Entry] = {}
        self._resolved: dict[str, Any] = {}
        self._discovered = False

    def register(self, name: str, target, *, replace: bool = False, origin: str = "register()", **options) -> None:
        """Add ``name``: ``target`` is the object, or ``module:Name`` text imported on first use.  An
        object is checked now; a name registered with another target is refused unless ``replace``."""
        entry = Entry(target, origin, tuple(sorted(options.items())))
        old = self._entries.get(name)
        if old is not None and (old.target, old.options) == (entry.target, entry.options):
            return  # the same again (an entry point's module registering itself, say): kept as it was
        if old is not None and not replace:
            raise BadInput(
                f"{self.what} {name!r} is already registered ({old.origin}); pass replace=True to replace it"
            )
        resolved = None if is_reference(target) else self._check(name, target, dict(entry.options))
        self._entries[name] = entry
        self._resolved.pop(name, None)
        if resolved is not None:
            self._resolved[name] = resolved

    def unregister(self, name: str) -> None:
        """Remove ``name`` (a test's own registration, say); unknown names are ignored."""
        self._entries.pop(name, None)
        self._resolved.pop(name, None)

    def discover(self) -> None:
        """Register, by reference, every installed entry point of this registry's group whose name
        is not registered yet (once per process; nothing is imported)."""
        if self._discovered:
            return
        self._discovered = True
        for point in _entry_points(self.group):
            if point.name not in self._entries:
                dist = getattr(getattr(point, "dist", None), "name", None) or "an installed package"
                self._entries[point.name] = Entry(point.value, f"entry point of {dist}", ())

    def __contains__(self, name) -> bool:
        if name not in self._entries:
            self.discover()
        return name in self._entries

    def names(self) -> tuple[str, ...]:
        """Every registered name, installed plug-ins included, in registration order."""
        self.discover()
        return tuple(self._entries)

    def entry(self, name: str) -> Optional[Entry]:
        """The entry of ``name`` (None if unknown), without resolving it."""
        return self._entries.get(name) if name in self else None

    def get(self, name: str):
        """The checked object of ``name``, importing it on first use; KeyError if unknown (each
        registry words its own unknown-name message)."""
        if name in self._resolved:
            return self._resolved[name]
        entry = self.entry(name)
        if entry is None:
            raise KeyError(name)
        target = entry.target
        if is_reference(target):
            target = resolve(target, f"{self.what} {name!r} ({entry.origin})")
        resolved = self._check(name, target, dict(entry.options))
        self._resolved[name] = resolved
        return resolved

    def resolved(self) -> dict:
        """Every entry resolved (each imported and checked), name -> object."""
        return {name: self.get(name) for name in self.names()}
