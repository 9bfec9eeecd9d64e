"""Every example runs as written, outside the checkout: the README's commands and the hint the
main job prints, the ``flagellum ...`` command blocks of docs/*.md, and every ```python block of
README.md and docs/*.md.

The examples run in one temporary directory (not the checkout, so a path into ``examples/``
fails here as it would for a user), in the order a reader meets them: the README's commands
first (their ``results/`` is what the docs' blocks read), then the blocks. A block fenced as
```python no-run is not meant to run (a fragment, or a path the reader supplies) and is skipped;
one fenced as ```python long runs as written but takes long, so it runs only with
``FLAGELLUM_LONG_EXAMPLES=1``. ``pip install`` lines are the environment the tests run in, and
``make test`` is this suite.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

import flagellum

ROOT = Path(__file__).parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```([^\n`]*)\n(.*?)^```[ \t]*$", re.M | re.S)
TIMEOUT = 300


def blocks(path: Path) -> list[tuple[str, str, int]]:
    """The fenced blocks of a Markdown file: (info string, text, line of the fence)."""
    text = path.read_text(encoding="utf-8")
    return [
        (m.group(1).strip(), m.group(2), text.count("\n", 0, m.start()) + 1)
        for m in FENCE.finditer(text)
    ]


LONG = os.environ.get("FLAGELLUM_LONG_EXAMPLES") == "1"


def python_blocks() -> list[Any]:
    """The runnable ```python blocks as pytest params (``long`` ones skipped unless asked)."""
    out = []
    for path in DOCS:
        for info, body, line in blocks(path):
            words = info.split()
            if words[:1] == ["python"] and "no-run" not in words:
                name = f"{path.relative_to(ROOT)}:{line}"
                marks = (
                    [pytest.mark.skip(reason="a long example: FLAGELLUM_LONG_EXAMPLES=1 runs it")]
                    if "long" in words and not LONG
                    else []
                )
                out.append(pytest.param(name, body, id=name, marks=marks))
    return out


SHELL = ("", "bash", "sh", "console", "shell")


def shell_commands(path: Path) -> list[list[str]]:
    """The ``flagellum ...`` commands of a file's shell blocks (```bash, or a bare ``` fence of
    command lines), comments dropped and ``&&`` split; ```text blocks (help output) are not
    commands."""
    cmds = []
    for info, body, _ in blocks(path):
        if (info.split() or [""])[0] not in SHELL:
            continue
        for line in body.splitlines():
            line = line.split(" #", 1)[0].strip().removeprefix("$ ")
            for part in line.split("&&"):
                words = shlex.split(part)
                if words[:1] == ["flagellum"]:
                    cmds.append(words[1:])
    return cmds


def readme_commands() -> list[list[str]]:
    return shell_commands(ROOT / "README.md")


def env() -> dict[str, str]:
    e = dict(os.environ)
    e.pop("PYTHONPATH", None)  # the installed package, as a user has it
    e["MPLBACKEND"] = "Agg"
    return e


def flagellum_cmd(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "flagellum_cli.main", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        env=env(),
    )


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[str]]:
    """A directory where the README's commands, then the docs' commands, have run, and what
    they printed."""
    cwd = tmp_path_factory.mktemp("reader")
    printed = []
    for args in readme_commands():  # as a user runs them: a new process each
        res = flagellum_cmd(args, cwd)
        assert res.returncode == 0, (args, res.stdout, res.stderr)
        printed.append(res.stdout)
    # the docs' commands in this process (the same entry point, without an interpreter start
    # per command), in the same directory
    from click.testing import CliRunner

    from flagellum_cli.main import main

    here = Path.cwd()
    os.chdir(cwd)
    try:
        for path in DOCS[1:]:
            for args in shell_commands(path):
                result = CliRunner().invoke(main, args)
                assert result.exit_code == 0, (path.name, args, result.output)
    finally:
        os.chdir(here)
    return cwd, printed


def test_the_readme_has_the_main_job_and_a_python_example() -> None:
    assert readme_commands()[0] == ["sweep", "-o", "results/"]
    # the bench pipeline's commands in docs/bench.md are found too
    assert ["bench", "synth", "--output", "RUNS/"] in shell_commands(ROOT / "docs" / "bench.md")
    assert any(p.values[0].startswith("README.md") for p in python_blocks())


def test_commands_run_and_the_printed_hint_works(workdir: tuple[Path, list[str]]) -> None:
    pytest.importorskip("pandas")
    cwd, printed = workdir
    assert (cwd / "results" / "_manifest.json").exists()
    hints = [
        line.removeprefix("read it with: ")
        for out in printed
        for line in out.splitlines()
        if line.startswith("read it with: ")
    ]
    assert hints, printed
    for hint in hints:
        words = shlex.split(hint)
        assert words[0] == "python", hint
        res = subprocess.run(
            [sys.executable, *words[1:]],
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=TIMEOUT,
            env=env(),
        )
        assert res.returncode == 0, (hint, res.stderr)
        rows = len(flagellum.Grid.default())
        assert f"[{rows} rows x " in res.stdout, res.stdout


@pytest.mark.parametrize("name,code", python_blocks())
def test_python_block_runs(workdir: tuple[Path, list[str]], name: str, code: str) -> None:
    cwd, _ = workdir
    if "from flagellum import bench" in code:
        pytest.importorskip("scipy")
        if not (cwd / "RUNS").exists():  # the bench docs' blocks read a synthetic bench
            res = flagellum_cmd(["bench", "synth", "--output", "RUNS/"], cwd)
            assert res.returncode == 0, res.stderr
    if "plots" in code:
        pytest.importorskip("matplotlib")
    res = subprocess.run(
        [sys.executable, "-c", code],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        env=env(),
    )
    assert res.returncode == 0, f"{name} fails as written:\n{res.stderr[-3000:]}"
