"""Exceptions and warnings raised by flagellum.

All of them come from one mapping of the Rust core's error enum:

* :class:`InvalidParameterError` (a :class:`ValueError`): a parameter is outside its valid range;
  the message names the parameter, its value and the valid range.
* :class:`ModelValidityError` (a :class:`ValueError`): valid numbers, but the chosen model does not
  apply (links too short for Cox drag, a wall too close for the far-field correction, ...).
* :class:`SolverError` (a :class:`RuntimeError`): a numerical method failed.
* :class:`InternalError`: a bug in the core (a caught panic); the process survives.

and two warnings: :class:`ValidityWarning` (inputs beyond the edge of a model's validity) and
:class:`DatasetWarning` (a sweep dataset missing points, or a damaged shard set aside).
"""

from __future__ import annotations

from flagellum._core import (
    InternalError,
    InvalidParameterError,
    ModelValidityError,
    SolverError,
)

__all__ = [
    "InternalError",
    "InvalidParameterError",
    "ModelValidityError",
    "SolverError",
    "ValidityWarning",
    "DatasetWarning",
]


class ValidityWarning(UserWarning):
    """An input is near or beyond the edge of a model's validity (e.g. ω above the low-Re limit)."""


class DatasetWarning(UserWarning):
    """A sweep dataset is not what it should be: points missing when it is read (a sweep that was
    killed), or a damaged shard set aside and recomputed on ``resume``."""
