"""Packages the bench pipeline needs beyond the core install, imported when first used.

``scipy`` (Student-t factors, the synthetic bench's noise filter) and ``ruptures`` (change-point
detection) come with the ``bench`` extra: ``pip install 'flagellum[bench]'``.
"""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["BENCH_INSTALL", "MissingDependencyError", "require"]

BENCH_INSTALL = "pip install 'flagellum[bench]'"
"""The command that installs everything the bench pipeline needs."""


class MissingDependencyError(ImportError):
    """A package the bench pipeline needs is not installed; the message says how to install it."""

    def __init__(self, module: str, purpose: str, missing: str | None = None) -> None:
        top = module.split(".")[0]
        missing = (missing or top).split(".")[0]
        what = (
            "it is not installed"
            if missing == top
            else f"it needs {missing}, which is not installed"
        )
        super().__init__(
            f"the bench pipeline needs {top} for {purpose}, and {what}: install the bench extra "
            f"with `{BENCH_INSTALL}`",
            name=missing,
        )


def require(module: str, purpose: str) -> ModuleType:
    """Import ``module`` or raise :class:`MissingDependencyError` naming the ``bench`` extra."""
    try:
        return importlib.import_module(module)
    except ImportError as err:
        raise MissingDependencyError(module, purpose, err.name) from None
