"""The model fields by dotted path: type, unit, default, valid range (the core's registry).

Every way of changing a model — ``Model.replace``, ``**overrides`` of :func:`flagellum.simulate`,
:func:`flagellum.steady` and :func:`flagellum.continuation`, ``--set PATH=VALUE`` on the command
line and the axes of a sweep grid — names fields by the paths listed here
(``rust/core/src/fields.rs``, also the source of ``docs/fields.md``).

>>> from flagellum import fields
>>> fields.field("tail.taper").range
'a number > -1'
>>> fields.resolve_overrides({"n_links": 12, "tail__taper": -0.3})
{'tail.n_links': 12, 'tail.taper': -0.3}
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from typing import Any

from flagellum import _core
from flagellum.errors import InvalidParameterError

__all__ = [
    "SHORTCUTS",
    "Field",
    "check",
    "field",
    "fields",
    "is_path",
    "paths",
    "resolve_overrides",
]

SHORTCUTS: dict[str, str] = {
    "dof": "dof",
    "omega": "drive.omega",
    "revolutions": "solver.revolutions",
    "n_links": "tail.n_links",
    "drag": "drag.law",
    "application": "drag.application",
    "taper": "tail.taper",
    "hydrodynamics": "hydrodynamics",
}
"""Short names of common fields, the same in Python keywords (``steady(m, n_links=12)``) and on
the command line (``--n-links 12``)."""


@dataclass(frozen=True)
class Field:
    """One model field of the registry.

    ``type`` is ``float``, ``int``, ``bool``, ``choice``, ``float_list``, ``matrix`` or
    ``table_list``; ``unit`` is SI as in the output tables (``N*m/rad``; ``1`` dimensionless);
    ``default`` is the documented default (None: required); ``optional`` fields may be null;
    ``range`` describes the valid values of a scalar (``min``/``max`` its bounds, None where
    unbounded); ``variant`` is (tag path, kind) for a field of one kind of a tagged table;
    ``derived`` fields are not stored but set others (``tail.slenderness``).
    """

    path: str
    type: str
    unit: str
    default: str | None
    required: bool
    optional: bool
    choices: tuple[str, ...]
    range: str | None
    min: float | None
    max: float | None
    variant: tuple[str, str] | None
    doc: str
    derived: bool
    expected: str

    @property
    def scalar(self) -> bool:
        """A number, a boolean or a name (what a sweep axis can vary)."""
        return self.type in ("float", "int", "bool", "choice")


def _record(d: Mapping[str, Any]) -> Field:
    variant = d["variant"]
    return Field(
        path=d["path"],
        type=d["type"],
        unit=d["unit"],
        default=d["default"],
        required=d["required"],
        optional=d["optional"],
        choices=tuple(d["choices"]),
        range=d["range"],
        min=d["min"],
        max=d["max"],
        variant=None if variant is None else (variant[0], variant[1]),
        doc=d["doc"],
        derived=d["derived"],
        expected=d["expected"],
    )


@cache
def _registry() -> tuple[Field, ...]:
    return tuple(_record(d) for d in _core.fields())


@cache
def _tables() -> frozenset[str]:
    out: set[str] = set()
    for f in _registry():
        if f.derived:
            continue
        parts = f.path.split(".")
        out.update(".".join(parts[:i]) for i in range(1, len(parts)))
    return frozenset(out)


def fields() -> list[Field]:
    """Every model field (stored and derived), in the order of ``docs/fields.md``."""
    return list(_registry())


def paths() -> list[str]:
    """The dotted paths of every field."""
    return [f.path for f in _registry()]


def field(path: str) -> Field:
    """The field at ``path``; :class:`InvalidParameterError` naming the closest paths if none."""
    if not isinstance(path, str):
        raise InvalidParameterError(
            f"invalid parameter `path` = {path!r}: expected a dotted path such as 'drive.omega'"
        )
    for f in _registry():
        if f.path == path:
            return f
    return _record(_core.field(path))  # raises, with the closest paths


def is_path(path: str) -> bool:
    """Whether ``path`` is a field (stored or derived) or a table of fields (``container``)."""
    return path in _tables() or any(f.path == path for f in _registry())


def check(path: str, value: Any) -> None:
    """Check ``value`` for the field at ``path`` (type, range, choices) as an override or a sweep
    axis value is checked; :class:`InvalidParameterError` naming the path, the value and what is
    valid. Cross-field checks (link length against the helix) are the model's."""
    _core.check_field(path, value)


def _suggest(key: str) -> str:
    names = list(SHORTCUTS) + [f.path.replace(".", "__") for f in _registry()]
    near = difflib.get_close_matches(key, names, n=1, cutoff=0.5)
    if not near:
        leaf = key.split("__")[-1]
        near = [
            f.path.replace(".", "__") for f in _registry() if f.path.rsplit(".", 1)[-1] == leaf
        ][:1]
    if not near:
        return ""
    best = near[0]
    path = SHORTCUTS.get(best, best.replace("__", "."))
    return f"; did you mean `{best}` ({path}, on the command line --set {path}=...)?"


def resolve_overrides(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Keyword overrides as dotted paths: a shortcut (:data:`SHORTCUTS`, ``n_links``) or a path
    with ``__`` for the dots (``tail__n_links``). An unknown keyword raises
    :class:`InvalidParameterError` suggesting the closest form that works."""
    out: dict[str, Any] = {}
    for key, value in overrides.items():
        path = SHORTCUTS.get(key) or key.replace("__", ".")
        if not is_path(path):
            raise InvalidParameterError(
                f"invalid parameter `{key}` = {value!r}: not a model field or shortcut"
                f"{_suggest(key)} Any field is a keyword by its dotted path with __ for the dots "
                f"(tail__n_links=12); shortcuts: {', '.join(SHORTCUTS)}"
            )
        out[path] = value
    return out
