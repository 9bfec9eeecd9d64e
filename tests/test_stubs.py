"""The hand-kept stub python/flagellum/_core.pyi lists exactly what the extension exports.

`make lint` runs `python -m mypy.stubtest flagellum._core`, which also checks signatures and types
but skips private names and is not part of `make test`; this fast name check runs with every test
run and covers the private exports too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import flagellum._core as core

STUB = Path(__file__).parents[1] / "python" / "flagellum" / "_core.pyi"


def test_stub_and_module_agree() -> None:
    tree = ast.parse(STUB.read_text())
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    names.discard("_F")
    exported = {n for n in dir(core) if not (n.startswith("__") and n.endswith("__"))} | {
        "__version__"
    }
    exported -= {"_core"}
    assert names == exported, (sorted(names - exported), sorted(exported - names))
