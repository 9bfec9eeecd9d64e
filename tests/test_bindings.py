"""The boundary between Python and the Rust core."""

from __future__ import annotations

import subprocess
import sys

import pytest

import flagellum
from flagellum import _core


def test_a_panic_in_the_core_is_an_ordinary_exception() -> None:
    with pytest.raises(flagellum.InternalError, match="deliberate test panic"):
        _core._panic_for_tests()
    # the interpreter is still alive and the core still works
    assert flagellum.rft(1.0).propulsive_force[0] > 0


def test_exception_hierarchy() -> None:
    assert issubclass(flagellum.InvalidParameterError, ValueError)
    assert issubclass(flagellum.ModelValidityError, ValueError)
    assert issubclass(flagellum.SolverError, RuntimeError)
    assert not issubclass(flagellum.InternalError, BaseException) or issubclass(
        flagellum.InternalError, Exception
    )


def test_import_does_not_import_click() -> None:
    code = "import sys, flagellum; print('click' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
