"""What a settings dataclass says of its fields: each field's docstring, type and default, as one
help line.  The agents' ``Settings`` and ``Hyper`` and the envs' configs are documented this way
(a string under each field), and the CLI's help lists them from here.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import textwrap


def docstrings(cls) -> dict[str, str]:
    """``{field: its docstring}`` of a dataclass whose fields carry a string under them (read from its
    source; empty where the source cannot be read)."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError, SyntaxError):
        return {}
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    found = {}
    for node, after in zip(body, body[1:]):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            found[node.target.id] = " ".join(after.value.value.split())
    return found


def type_name(field: dataclasses.Field) -> str:
    """The field's type as its annotation writes it, or its default's type where it has none."""
    annotation = field.type
    if isinstance(annotation, str):
        return annotation
    if isinstance(annotation, type):
        return annotation.__name__
    if annotation is not None and annotation is not dataclasses.MISSING:
        return str(annotation).replace("typing.", "")
    return type(field.default).__name__


def describe(cls, ranges: dict | None = None, choices: dict | None = None) -> list[str]:
    """One line per field: ``name (type[, range or choices], default VALUE): docstring``."""
    ranges, choices, docs = ranges or {}, choices or {}, docstrings(cls)
    lines = []
    for field in dataclasses.fields(cls):
        parts = [type_name(field)]
        if field.name in choices:
            parts.append("one of " + "|".join(map(str, choices[field.name])))
        elif field.name in ranges:
            parts.append(getattr(ranges[field.name], "text", str(ranges[field.name])))
        if field.default is not dataclasses.MISSING:
            parts.append(f"default {field.default!r}")
        doc = docs.get(field.name, "").rstrip(".")
        lines.append(f"{field.name} ({', '.join(parts)})" + (f": {doc}" if doc else ""))
    return lines
