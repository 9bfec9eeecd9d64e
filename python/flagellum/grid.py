"""Design grids: a base model, a mode, and axes whose Cartesian product (with optional zipped
groups) gives one design point per row.

A grid is described in TOML::

    base = "thesis-flex"              # a preset or a model TOML file
    mode = "steady"                   # steady | simulate | rft | lighthill
    dof  = 0
    chunk_size = 1024                 # points per Parquet shard (optional; default by mode:
                                      # 32 for simulate, 4096 for steady, rft and lighthill)
    threads = 4                       # optional: default thread count of a sweep of this grid
    description = "what the grid asks" # optional: kept in _grid.json, the manifest and read()
    [overrides]                       # fixed changes to the base model
    "solver.revolutions" = 12
    [axes]                            # the Cartesian product of these
    "drive.omega" = { start = 6.283, stop = 21.99, num = 8 }        # linspace (inclusive)
    "tail.n_links" = [8, 12, 16]
    "fluid.viscosity" = { start = 1e-3, stop = 1e-1, num = 3, scale = "log" }
    "tail.taper" = { start = -0.5, stop = 0.5, num = 11 }           # -0.5, -0.4, ..., 0.5
    "crank.tilt" = { start = 0, stop = 0.5, num = 3, scale = "pi" } # 0, pi/4, pi/2 (rad)
    [[zip]]                           # axes that vary together (one group per [[zip]])
    "fluid.viscosity" = [1e-3, 0.299]
    "fluid.density"   = [1000, 875]

Axis values are exactly as written: a ``{start, stop, num}`` table gives, for each point, the
double nearest to the exact ``start + i·(stop − start)/(num − 1)`` with ``start`` and ``stop``
read as the decimals they are written as (so ``0.1``, never ``0.09999999999999998``; see
:func:`axis_range`); ``scale = "log"`` spaces them geometrically, and ``scale = "pi"`` makes
them multiples of π (each ``m * math.pi`` for the linear value ``m``). Lists are kept as given.

Axis paths are model fields (``flagellum.Model.paths()``) or the derived axis
``tail.slenderness`` (L_i/a: sets ``tail.filament_radius`` from the link length). Points are
generated lazily, so a grid of a million points costs no memory until it is run.

Sizes are bounded before anything is allocated: at most ``MAX_AXIS_VALUES`` values per axis or
zip, ``MAX_POINTS`` points, ``MAX_CHUNK_SIZE`` points per shard and ``MAX_CHUNKS`` shards. A field
named twice (``"drive.omega"`` and ``[axes.drive] omega``, or in ``[overrides]`` and ``[axes]``)
and a NaN or infinite axis value are refused, naming the field.
"""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from decimal import Decimal, localcontext
from pathlib import Path
from typing import Any

from flagellum import _core
from flagellum import fields as _fields
from flagellum.errors import InvalidParameterError
from flagellum.model import Model, _walk, preset_names, set_paths

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "Grid",
    "MODES",
    "DERIVED_AXES",
    "MAX_AXIS_VALUES",
    "MAX_CHUNKS",
    "MAX_CHUNK_SIZE",
    "MAX_POINTS",
    "MAX_THREADS",
    "SCALES",
    "axis_range",
    "default_grid_path",
]

MODE_DOFS: dict[str, tuple[int, ...]] = {m: tuple(d) for m, d in _core.point_modes()}
"""What each point computes, with the body freedoms each mode accepts (the core's table)."""
MODES = tuple(MODE_DOFS)

DERIVED_AXES = {
    "tail.slenderness": "L_i/a [-]: sets tail.filament_radius = (Λ/N)/slenderness",
}
"""Axes that are not model fields but set one from a design rule."""

#: Points per shard when the grid does not say: a shard of about a tenth of a second to a few
#: seconds of work, so that per-shard costs (thread pool, Parquet write) stay small and an
#: interrupted sweep loses little.
DEFAULT_CHUNK_SIZE = {"simulate": 32, "steady": 4096, "rft": 4096, "lighthill": 4096}

MAX_AXIS_VALUES = 1_000_000
"""Values of one axis or zip group (a ``{start, stop, num}`` table is refused above this before
its values are made)."""
MAX_POINTS = 1_000_000_000
"""Points of a grid (the product of its axis lengths)."""
MAX_CHUNK_SIZE = 100_000
"""Points per shard: one shard's points and results are held in memory at once."""
MAX_CHUNKS = 1_000_000
"""Shards of a grid (one file each): raise ``chunk_size`` for a larger grid."""
MAX_THREADS = 1024
"""Threads per chunk (local) or per Dask worker. ``None`` means all cores; 0 is refused."""

_TOP_KEYS = {
    "base",
    "mode",
    "dof",
    "chunk_size",
    "axes",
    "zip",
    "overrides",
    "description",
    "threads",
}


def default_grid_path() -> Path:
    """The built-in default grid (the thesis's taper question), shipped with the package."""
    return Path(__file__).parent / "data" / "thesis-taper.toml"


def _bad(where: str, value: Any, expected: str) -> InvalidParameterError:
    return InvalidParameterError(f"invalid parameter `{where}` = {value!r}: expected {expected}")


def _axis_values(path: str, spec: Any, where: str | None = None) -> list[Any]:
    where = where or f"axes.{path}"
    if isinstance(spec, Mapping):
        unknown = set(spec) - {"start", "stop", "num", "scale"}
        if unknown:
            raise _bad(
                where,
                dict(spec),
                f"a table with start, stop, num and optional scale (unknown key {sorted(unknown)[0]!r})",
            )
        try:
            start, stop, num = spec["start"], spec["stop"], spec["num"]
        except KeyError as missing:
            raise _bad(
                where, dict(spec), f"a table with start, stop and num (missing {missing})"
            ) from None
        for name, v in (("start", start), ("stop", stop)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise _bad(f"{where}.{name}", v, "a finite number")
        if isinstance(num, bool) or not isinstance(num, int) or not 1 <= num <= MAX_AXIS_VALUES:
            raise _bad(f"{where}.num", num, f"an integer from 1 to {MAX_AXIS_VALUES:,}")
        scale = spec.get("scale", "linear")
        if scale not in SCALES:
            raise _bad(f"{where}.scale", scale, "`linear`, `log` or `pi`")
        if scale == "log" and (start <= 0 or stop <= 0):
            raise _bad(where, dict(spec), "positive start and stop for a log scale")
        return axis_range(start, stop, num, scale)
    if isinstance(spec, list):
        if not spec:
            raise _bad(where, spec, "a non-empty list of values or a {start, stop, num} table")
        for v in spec:
            if isinstance(v, (list, dict)):
                raise _bad(where, v, "scalar values (numbers, strings or booleans)")
            _check_finite(where, v)
        return list(spec)
    raise _bad(where, spec, "a list of values or a {start, stop, num} table")


SCALES = ("linear", "log", "pi")
"""The ``scale`` of a ``{start, stop, num}`` axis table (see :func:`axis_range`)."""


def _exact(x: int | float) -> tuple[int, int]:
    """``(m, e)`` with ``x == m·10^e`` for the shortest decimal that reads back as ``x`` (the
    number as it is written in a TOML file: ``0.1`` is ``(1, -1)``)."""
    sign, digits, exp = Decimal(repr(float(x)) if isinstance(x, float) else int(x)).as_tuple()
    assert isinstance(exp, int)  # finite: checked by the callers
    m = int("".join(map(str, digits)) or "0")
    return (-m if sign else m), exp


def axis_range(start: float, stop: float, num: int, scale: str = "linear") -> list[float]:
    """The values of a ``{start, stop, num, scale}`` axis table, each the double nearest to the
    exact value of the point, with ``start`` and ``stop`` taken as the decimals they are written
    as (their shortest representation):

    * ``linear``: ``start + i·(stop − start)/(num − 1)``, computed exactly in integers and rounded
      once, so ``axis_range(-0.5, 0.5, 11)`` holds ``0.1`` (not ``0.09999999999999998``), every
      value that is a short decimal comes out as that decimal, and both ends are exact;
    * ``log``: ``start·(stop/start)^(i/(num − 1))`` in 50-digit decimal arithmetic (relative error
      below 1e-40), rounded once (``1e-3 … 1e-1`` in 3 values is ``0.001, 0.01, 0.1``);
    * ``pi``: the ``linear`` values as multiples of π, each ``m * math.pi`` (one rounding), so
      ``{ start = 1, stop = 7, num = 7, scale = "pi" }`` is ``math.pi, 2 * math.pi, …, 7 * math.pi``.

    ``num = 1`` gives ``[start]`` (``[start * math.pi]`` for ``pi``). Values are floats, also for
    integer ends.
    """
    if num == 1:
        return [float(start) * math.pi if scale == "pi" else float(start)]
    if scale == "log":
        with localcontext() as ctx:
            ctx.prec = 50  # each product rounds at 1e-50: num ≤ 10⁶ of them stay below 1e-43
            a = Decimal(repr(float(start)))
            ratio = ((Decimal(repr(float(stop))) / a).ln() / (num - 1)).exp()
            out, x = [], a
            for _ in range(num):
                out.append(float(x))
                x *= ratio
            return out
    (ms, es), (mt, et) = _exact(start), _exact(stop)
    e = min(es, et)
    s, t = ms * 10 ** (es - e), mt * 10 ** (et - e)
    n = num - 1
    # value i = (s·n + i·(t − s))·10^e / n: integer numerator and denominator, one correctly
    # rounded true division
    scale_up, den = (10**e, n) if e >= 0 else (1, n * 10 ** (-e))
    values = [(s * n + i * (t - s)) * scale_up / den for i in range(num)]
    return [v * math.pi for v in values] if scale == "pi" else values


def _check_finite(where: str, value: Any) -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise _bad(where, value, "finite numbers (a NaN or an infinity is not a design point)")


def _plain(value: Any) -> Any:
    """A numpy scalar as the Python scalar it holds (axis values may come from numpy)."""
    item = getattr(value, "item", None)
    return item() if callable(item) and not isinstance(value, (list, dict, str)) else value


def _unique(pairs: Iterator[tuple[str, Any]], where: str) -> dict[str, Any]:
    """A dict of (path, value) pairs that refuses a path given twice (e.g. ``"drive.omega"``
    and ``[axes.drive] omega`` in one table)."""
    out: dict[str, Any] = {}
    for path, value in pairs:
        if path in out:
            raise InvalidParameterError(
                f"invalid parameter `{where}.{path}`: the field is given twice (as a dotted key and "
                'in a sub-table, e.g. `"drive.omega" = ...` and `[axes.drive] omega = ...`); keep one'
            )
        out[path] = value
    return out


@dataclass(frozen=True)
class Grid:
    """A design grid: ``base`` model, ``mode``, body ``dof`` and axes.

    ``axes`` maps a dotted path to its values (Cartesian product); ``zips`` is a list of groups,
    each a mapping of paths to equal-length value lists that vary together. ``threads`` is the
    default thread count of a sweep of the grid (``None``: all cores; a count given to
    :func:`flagellum.sweep` wins) and ``description`` a free text kept with the dataset; neither
    changes the data nor the grid's fingerprint.
    """

    base: Model
    mode: str = "steady"
    dof: int | None = None
    axes: dict[str, list[Any]] = field(default_factory=dict)
    zips: list[dict[str, list[Any]]] = field(default_factory=list)
    chunk_size: int | None = None
    """Points per Parquet shard; ``None`` (the default): the mode's, :data:`DEFAULT_CHUNK_SIZE`
    (as in a grid file without ``chunk_size``)."""
    source: str = ""
    """The grid's TOML text (kept in the dataset's metadata)."""
    base_name: str = ""
    threads: int | None = None
    description: str = ""

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise _bad("mode", self.mode, f"one of {', '.join(MODES)}")
        if self.dof is not None and self.dof not in (0, 2, 6):
            raise _bad("dof", self.dof, "0, 2 or 6")
        allowed = MODE_DOFS[self.mode]
        if self.dof is not None and self.dof not in allowed:
            why = (
                " (Lighthill's model gives no fixed-body thrust: use mode rft for 0 DOF)"
                if self.mode == "lighthill" and self.dof == 0
                else ""
            )
            raise _bad(
                "dof", self.dof, f"{' or '.join(map(str, allowed))} for mode {self.mode!r}{why}"
            )
        if self.chunk_size is None:
            object.__setattr__(self, "chunk_size", DEFAULT_CHUNK_SIZE.get(self.mode, 64))
        if (
            isinstance(self.chunk_size, bool)
            or not isinstance(self.chunk_size, int)
            or not 1 <= self.chunk_size <= MAX_CHUNK_SIZE
        ):
            raise _bad(
                "chunk_size",
                self.chunk_size,
                f"an integer from 1 to {MAX_CHUNK_SIZE:,} (points per shard)",
            )
        if self.threads is not None and (
            isinstance(self.threads, bool)
            or not isinstance(self.threads, int)
            or not 1 <= self.threads <= MAX_THREADS
        ):
            raise _bad(
                "threads",
                self.threads,
                f"an integer from 1 to {MAX_THREADS}, or no `threads` key for all cores",
            )
        if not isinstance(self.description, str):
            raise _bad("description", self.description, "a string")
        # an axis may vary any scalar field of the registry (the paths an override accepts),
        # set in the base model or not (`container.radius` with no container yet)
        valid = set(self.base.paths()) | set(DERIVED_AXES)
        valid |= {f.path for f in _fields.fields() if f.scalar}
        seen: set[str] = set()
        # plain lists of Python scalars (numpy arrays and tuples welcome), sizes bounded first
        plain: list[dict[str, list[Any]]] = []
        for gi, group in enumerate([self.axes, *self.zips]):
            if not isinstance(group, Mapping):
                raise _bad(
                    "axes" if gi == 0 else f"zip[{gi - 1}]",
                    group,
                    "a mapping of paths to value lists",
                )
            plain.append({})
            for path, values in group.items():
                where = f"axes.{path}" if gi == 0 else f"zip[{gi - 1}].{path}"
                if isinstance(values, (str, bytes, Mapping)) or not hasattr(values, "__len__"):
                    raise _bad(where, values, "a list of values")
                if len(values) > MAX_AXIS_VALUES:
                    raise _bad(
                        where, f"<{len(values):,} values>", f"at most {MAX_AXIS_VALUES:,} values"
                    )
                plain[-1][path] = [_plain(v) for v in values]
        object.__setattr__(self, "axes", plain[0])
        object.__setattr__(self, "zips", plain[1:])
        groups = [dict((p, v) for p, v in self.axes.items())] + [dict(z) for z in self.zips]
        for gi, group in enumerate(groups):
            for path, values in group.items():
                where = f"axes.{path}" if gi == 0 else f"zip[{gi - 1}].{path}"
                if path not in valid:
                    near = sorted(p for p in valid if p.split(".")[0] == path.split(".")[0])[:12]
                    hint = (
                        f"; fields under `{path.split('.')[0]}`: {', '.join(near)}"
                        if near
                        else f"; top-level fields: {', '.join(sorted({p.split('.')[0] for p in valid}))}"
                    )
                    raise InvalidParameterError(
                        f"invalid parameter `{where}`: unknown model field{hint}"
                    )
                if path in seen:
                    raise InvalidParameterError(
                        f"invalid parameter `{where}`: the field is varied twice (in axes and a zip, or in two zips)"
                    )
                seen.add(path)
                if not values:
                    raise _bad(where, values, "a non-empty list")
                base_value = self.base.get(path)
                for v in values:
                    if isinstance(v, (list, dict)):
                        raise _bad(where, v, "scalar values (numbers, strings or booleans)")
                    _check_finite(where, v)
                    if isinstance(base_value, (int, float)) and not isinstance(base_value, bool):
                        if isinstance(v, bool) or not isinstance(v, (int, float)):
                            raise _bad(where, v, f"a number like the base value {base_value!r}")
                    elif isinstance(base_value, str) and not isinstance(v, str):
                        raise _bad(where, v, f"a string like the base value {base_value!r}")
            if gi > 0:
                lengths = {len(v) for v in group.values()}
                if len(lengths) > 1:
                    raise InvalidParameterError(
                        f"invalid parameter `zip[{gi - 1}]`: its lists have different lengths {sorted(lengths)}; zipped axes vary together and need equal lengths"
                    )
        if len(self) > MAX_POINTS:
            raise _bad(
                "axes",
                len(self),
                f"at most {MAX_POINTS:,} points (the product of the axis lengths)",
            )
        if self.n_chunks > MAX_CHUNKS:
            raise _bad(
                "chunk_size",
                self.chunk_size,
                f"at least {math.ceil(len(self) / MAX_CHUNKS):,} for {len(self):,} points "
                f"(at most {MAX_CHUNKS:,} shards)",
            )

    # construction -------------------------------------------------------------------------
    @classmethod
    def from_toml(cls, path: str | Path) -> Grid:
        """Read a grid file (see the module docs for the format)."""
        p = Path(path)
        try:
            text = p.read_text()
        except FileNotFoundError:
            raise _bad("grid", str(p), "an existing grid TOML file") from None
        except IsADirectoryError:
            raise _bad("grid", str(p), "a grid TOML file, not a directory") from None
        return cls.from_toml_text(text, relative_to=p.parent)

    @classmethod
    def from_toml_text(cls, text: str, relative_to: Path | None = None) -> Grid:
        """Parse grid TOML text."""
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            raise _bad("grid", "<file>", f"valid TOML ({err})") from None
        return cls.from_dict(data, source=text, relative_to=relative_to)

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], source: str = "", relative_to: Path | None = None
    ) -> Grid:
        """Build a grid from the TOML structure."""
        unknown = set(data) - _TOP_KEYS
        if unknown:
            raise _bad(
                sorted(unknown)[0],
                data[sorted(unknown)[0]],
                f"one of the grid keys {', '.join(sorted(_TOP_KEYS))}",
            )
        if "base" not in data:
            raise _bad(
                "base", None, f"a preset name ({', '.join(preset_names())}) or a model TOML file"
            )
        base_name = data["base"]
        if not isinstance(base_name, str):
            raise _bad("base", base_name, "a preset name or a model TOML path (a string)")
        if (
            base_name not in preset_names()
            and relative_to is not None
            and not Path(base_name).is_absolute()
        ):
            candidate = relative_to / base_name
            if candidate.exists():
                base_name = str(candidate)
        base = Model.load(base_name)
        overrides = data.get("overrides", {})
        if not isinstance(overrides, Mapping):
            raise _bad("overrides", overrides, "a table of dotted paths and values")
        if overrides:
            flat = _unique(_walk(overrides), "overrides")
            valid = set(base.paths()) | set(_fields.paths())
            for path in flat:
                if path not in valid and path.split(".")[0] not in {p.split(".")[0] for p in valid}:
                    raise InvalidParameterError(
                        f"invalid parameter `overrides.{path}`: unknown model field"
                    )
            base = base.replace(flat)
        dof = data.get("dof")
        if dof is not None and (isinstance(dof, bool) or not isinstance(dof, int)):
            raise _bad("dof", dof, "0, 2 or 6")
        axes_raw = data.get("axes", {})
        if not isinstance(axes_raw, Mapping):
            raise _bad("axes", axes_raw, "a table of dotted paths")
        axes = {
            path: _axis_values(path, spec)
            for path, spec in _unique(_flatten_axes(axes_raw), "axes").items()
        }
        zips_raw = data.get("zip", [])
        if not isinstance(zips_raw, list):
            raise _bad("zip", zips_raw, "an array of tables ([[zip]])")
        zips = []
        for i, z in enumerate(zips_raw):
            if not isinstance(z, Mapping) or not z:
                raise _bad(f"zip[{i}]", z, "a non-empty table of paths and value lists")
            group = {}
            for path, values in _unique(_flatten_axes(z), f"zip[{i}]").items():
                if not isinstance(values, list):
                    raise _bad(f"zip[{i}].{path}", values, "a list of values")
                group[path] = _axis_values(path, values, f"zip[{i}].{path}")
            zips.append(group)
        if overrides:
            for path in [*axes, *(p for z in zips for p in z)]:
                if path in flat:
                    raise InvalidParameterError(
                        f"invalid parameter `overrides.{path}`: the field is both fixed in [overrides] "
                        "and varied in [axes] or a [[zip]]; keep one"
                    )
        mode = data.get("mode", "steady")
        chunk_size = data.get("chunk_size", DEFAULT_CHUNK_SIZE.get(mode, 64))
        return cls(
            base=base,
            mode=mode,
            dof=dof,
            axes=axes,
            zips=zips,
            chunk_size=chunk_size,
            source=source,
            base_name=str(data["base"]),
            threads=data.get("threads"),
            description=data.get("description", ""),
        )

    @classmethod
    def default(cls) -> Grid:
        """The built-in default: the thesis's taper question (``examples/thesis-taper.toml``)."""
        return cls.from_toml(default_grid_path())

    # expansion ------------------------------------------------------------------------------
    @property
    def varied(self) -> list[str]:
        """Every varied path, axes first then zipped groups."""
        return list(self.axes) + [p for z in self.zips for p in z]

    @functools.cached_property
    def _factor_list(self) -> list[tuple[list[str], list[tuple[Any, ...]]]]:
        factors = [([p], [(v,) for v in vals]) for p, vals in self.axes.items()]
        for z in self.zips:
            paths = list(z)
            factors.append((paths, list(zip(*(z[p] for p in paths)))))
        return factors

    @functools.cached_property
    def _pieces(self) -> list[list[tuple[tuple[str, Any], ...]]]:
        """Each factor's rows as (path, value) pairs to merge into a point."""
        return [[tuple(zip(paths, row)) for row in rows] for paths, rows in self._factors()]

    def _factors(self) -> list[tuple[list[str], list[tuple[Any, ...]]]]:
        return self._factor_list  # built once (the grid is immutable)

    def __len__(self) -> int:
        return math.prod(len(values) for _, values in self._factors())

    def point(self, index: int) -> dict[str, Any]:
        """The axis values of point ``index`` (row-major over the factors, last fastest)."""
        if not 0 <= index < len(self):
            raise IndexError(index)
        out: dict[str, Any] = {}
        for paths, values in reversed(self._factors()):
            index, r = divmod(index, len(values))
            out.update(zip(paths, values[r]))
        return {p: out[p] for p in self.varied}

    def points(self, start: int = 0, stop: int | None = None) -> Iterator[dict[str, Any]]:
        """Points ``start`` … ``stop − 1`` lazily, in the order of :meth:`point`.

        The first point is found by index arithmetic (``start`` in the mixed radix of the factor
        lengths: each axis one digit, each zip group one digit, the last factor fastest), so
        chunk k of a large grid starts in a time that grows with the number of axes, not with k.
        """
        if isinstance(start, bool) or not isinstance(start, int) or start < 0:
            raise _bad("start", start, "a point index >= 0")
        if stop is not None and (isinstance(stop, bool) or not isinstance(stop, int) or stop < 0):
            raise _bad("stop", stop, "a point index >= 0, or None for the end")
        stop = len(self) if stop is None else min(stop, len(self))
        factors = self._factors()
        if not factors:
            if start < stop:
                yield {}
            return
        if start >= stop:
            return
        pieces = self._pieces
        radix = [len(rows) for rows in pieces]
        digits = [0] * len(pieces)
        rest = start
        for j in reversed(range(len(pieces))):
            rest, digits[j] = divmod(rest, radix[j])
        current = [pieces[j][d] for j, d in enumerate(digits)]
        last = len(pieces) - 1
        for _ in range(stop - start):
            out: dict[str, Any] = {}
            for piece in current:
                out.update(piece)
            yield out
            j = last  # the next index: add one to the last digit, carry to the left
            while j >= 0:
                d = digits[j] + 1
                if d < radix[j]:
                    digits[j] = d
                    current[j] = pieces[j][d]
                    break
                digits[j] = 0
                current[j] = pieces[j][0]
                j -= 1

    def overrides_for(self, point: Mapping[str, Any]) -> dict[str, Any]:
        """The dotted-path changes to the base model that make point ``point`` (its axis values,
        ``dof``, and the fields set by derived axes)."""
        changes = {p: v for p, v in point.items() if p not in DERIVED_AXES}
        if self.dof is not None:
            changes["dof"] = self.dof
        if "tail.slenderness" in point:
            s = point["tail.slenderness"]
            if isinstance(s, bool) or not isinstance(s, (int, float)) or s <= 0:
                raise _bad("axes.tail.slenderness", s, "a positive number (L_i/a)")

            def value(path: str) -> Any:
                return changes[path] if path in changes else self.base[path]

            lam_c = math.sqrt(
                value("tail.wavelength") ** 2 + 4 * math.pi**2 * value("tail.amplitude") ** 2
            )
            changes["tail.filament_radius"] = lam_c / value("tail.n_links") / s
        return changes

    def model_for(self, point: Mapping[str, Any]) -> dict[str, Any]:
        """The full model dict of one point (base + :meth:`overrides_for`), not yet validated: the
        changes are made as :meth:`Model.replace` and the core's sweep points make them (a new
        ``kind`` replaces its table, whatever the order)."""
        return set_paths(self.base.to_dict(), self.overrides_for(point))

    @property
    def shard_size(self) -> int:
        """Points per shard: ``chunk_size``, resolved to the mode's default when not given."""
        size = self.chunk_size
        assert size is not None, "resolved in __post_init__"
        return size

    @property
    def n_chunks(self) -> int:
        """Number of shards."""
        return max(1, math.ceil(len(self) / self.shard_size))

    def describe(self) -> dict[str, Any]:
        """A JSON-ready summary (mode, dof, points, axes with their sizes)."""
        return {
            "base": self.base_name,
            "mode": self.mode,
            "dof": self.dof,
            "points": len(self),
            "chunks": self.n_chunks,
            "axes": {p: len(v) for p, v in self.axes.items()},
            "zips": [{p: len(v) for p, v in z.items()} for z in self.zips],
            "threads": self.threads,
            "description": self.description,
        }


def _flatten_axes(data: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    """Flatten nested tables down to axis specs (a list or a {start, stop, num} table)."""
    for k, v in data.items():
        if isinstance(v, Mapping) and not ({"start", "stop", "num"} & set(v)):
            yield from _flatten_axes(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def column_name(path: str) -> str:
    """Parquet column of an axis path: dots become underscores (``drive.omega`` → ``drive_omega``)."""
    return path.replace(".", "_")
