"""The boundary between Python and the Rust core."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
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


def test_the_typed_model_is_validated_once_and_immutable() -> None:
    m = flagellum.Model.preset("thesis-flex")
    core = m.core
    assert isinstance(core, _core.CoreModel)
    changed = core.with_paths({"drive.omega": 3.0, "dof": 2})
    assert core.get("drive.omega") == m["drive.omega"]  # the original is unchanged
    assert (changed.get("drive.omega"), changed.get("dof")) == (3.0, 2)
    assert changed == _core.CoreModel.from_json(changed.to_json())
    assert hash(changed) == hash(_core.CoreModel.from_json(changed.to_json()))
    assert changed != core
    assert core.replace("tail.n_links", 9).get("tail.n_links") == 9
    # an absent optional field reads as None, never 0
    assert core.get("container.radius") is None
    assert core.get("solver.rtol") is None
    with pytest.raises(flagellum.InvalidParameterError, match="tail.n_links"):
        core.get("tail.nlinks")
    with pytest.raises(flagellum.InvalidParameterError, match="model"):
        _core.CoreModel.from_json("{not json")
    with pytest.raises(flagellum.InvalidParameterError, match="drive.omega"):
        _core.CoreModel.from_json(m.to_json().replace('"omega":6.283185307179586', '"omega":0.0'))


def test_validation_warnings_travel_with_the_typed_model() -> None:
    core = flagellum.Model.preset("thesis-flex").core
    assert core.warnings == []
    thick = core.with_paths({"tail.n_links": 12})
    assert any("Cox drag" in w for w in thick.warnings)


def test_python_values_cross_as_json() -> None:
    core = flagellum.Model.preset("thesis-flex").core
    m = core.with_paths(
        {
            "tail.n_links": np.int64(9),
            "drive.omega": np.float32(3.5),
            "crank.drag": np.bool_(False),
            "tail.link_lengths": np.full(9, 5.5e-4),
            "gravity": (0.0, 0.0, 0.0),
        }
    )
    assert m.get("tail.n_links") == 9 and m.get("drive.omega") == 3.5
    assert m.get("crank.drag") is False
    assert m.get("tail.link_lengths") == [5.5e-4] * 9
    assert m.get("gravity") is None  # [0, 0, 0] is no gravity
    with pytest.raises(flagellum.InvalidParameterError, match=r"tail\.link_lengths\[1\]"):
        core.with_paths({"tail.link_lengths": [1e-3, float("nan")]})
    with pytest.raises(flagellum.InvalidParameterError, match="drive.omega"):
        core.with_paths({"drive.omega": object()})
    with pytest.raises(flagellum.InvalidParameterError, match="tail.n_links"):
        core.with_paths({"tail.n_links": 2**70})
    with pytest.raises(flagellum.InvalidParameterError, match="changes"):
        core.with_paths({3: 1.0})


def test_entry_points_take_the_typed_model_or_json() -> None:
    m = flagellum.Model.preset("thesis-flex")
    with pytest.raises(TypeError, match="CoreModel"):
        _core.steady(42)  # type: ignore[arg-type]
    a = _core.steady_state(m.core)
    b = json.loads(_core.steady(m.to_json()))
    # the dict carries the sensitivities asked for (none here) besides the steady state's JSON
    assert a.keys() - {"sensitivities"} == b.keys() and a["sensitivities"] is None
    assert a["joint_angles"] == b["joint_angles"]


def test_unknown_paths_keep_the_dict_route_messages() -> None:
    m = flagellum.Model.preset("thesis-flex")
    with pytest.raises(flagellum.InvalidParameterError, match="top-level fields"):
        m.replace({"nosuch.field": 1})


def test_models_pickle_as_their_json() -> None:
    import pickle

    m = flagellum.Model.preset("thesis-flex").replace({"tail.n_links": 9})
    back = pickle.loads(pickle.dumps(m))
    assert back == m and back.to_json() == m.to_json()
    core = pickle.loads(pickle.dumps(m.core))
    assert core == m.core
