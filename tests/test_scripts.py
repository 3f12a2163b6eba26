"""Every script in scripts/ keeps working with the package as it is: each builds its command line
and imports every name it uses (``--help``), with the package as installed (no ``sys.path``
edits). The measuring scripts need the datasets to run in full; results_table.py and
run_ablations.sh run in full in test_evaluate.py and test_training.py."""

from __future__ import annotations

import contextlib
import io
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"
BLENDER_ONLY = {"blender_render.py"}  # run by Blender's own Python (bpy)
PYTHON_SCRIPTS = sorted(p.name for p in SCRIPTS.glob("*.py") if p.name not in BLENDER_ONLY)


def test_the_scripts_are_the_ones_listed_here():
    assert len(PYTHON_SCRIPTS) >= 10
    assert {p.name for p in SCRIPTS.iterdir() if p.suffix not in (".py", ".sh")} == set()


@pytest.mark.parametrize("name", PYTHON_SCRIPTS)
def test_every_script_builds_its_command_line(name, monkeypatch):
    source = (SCRIPTS / name).read_text(encoding="utf-8")
    assert "sys.path" not in source, "scripts import the installed package"
    monkeypatch.setattr(sys, "argv", [name, "--help"])
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as done:
        runpy.run_path(str(SCRIPTS / name), run_name="__main__")
    assert done.value.code in (0, None) and "usage:" in out.getvalue()


def test_the_blender_script_compiles_and_the_shell_scripts_parse():
    for name in BLENDER_ONLY:
        compile((SCRIPTS / name).read_text(encoding="utf-8"), name, "exec")
    for shell in sorted(SCRIPTS.glob("*.sh")):
        proc = subprocess.run(["bash", "-n", str(shell)], capture_output=True, text=True)
        assert proc.returncode == 0, f"{shell.name}: {proc.stderr}"
