"""The structure docs/design.md ("Architecture") promises: short functions, one motion type, one
pickle reader, formats that are one module each."""

from __future__ import annotations

import ast
import pickle
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import danceanyway
from danceanyway.motion import formats as formats_pkg
from danceanyway.motion import read_motion, writable_formats, write_motion
from danceanyway.motion.formats import registry

PACKAGE = Path(danceanyway.__file__).parent
MAX_BODY_LINES = 60


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        yield path, ast.parse(path.read_text(encoding="utf-8"))


def _body_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    body = node.body
    first = body[0]
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
        first = body[1] if len(body) > 1 else first  # the docstring does not count
    return node.end_lineno - first.lineno + 1


def test_no_function_body_is_over_60_lines():
    long = [f"{path.relative_to(PACKAGE)}:{node.lineno} {node.name} ({_body_lines(node)} lines)"
            for path, tree in _modules() for node in ast.walk(tree)
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and _body_lines(node) > MAX_BODY_LINES]
    assert long == []


def test_one_motion_type_and_one_pickle_reader():
    motions = [f"{path.relative_to(PACKAGE)}" for path, tree in _modules() for node in ast.walk(tree)
               if isinstance(node, ast.ClassDef) and node.name == "Motion"]
    assert motions == ["motion/core.py"]
    readers = set()
    for path, tree in _modules():
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "pickle" \
                    and node.attr in ("load", "loads", "Unpickler"):
                readers.add(str(path.relative_to(PACKAGE)))
    assert readers == {"motion/safe_pickle.py"}


def test_every_format_module_registers_itself():
    modules = {p.stem for p in Path(formats_pkg.__file__).parent.glob("*.py") if p.stem != "__init__"}
    assert {f.name for f in registry().values()} == modules == {"bvh", "dwm", "html", "mp4", "npz", "pkl"}


class _Evil:
    def __reduce__(self):
        return (print, ("code ran",))


def test_the_metrics_reader_refuses_code_in_pickles(tmp_path, capsys):
    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps({"pred_position": _Evil()}))
    with pytest.raises(danceanyway.errors.MotionFormatError, match="evil.pkl: .*refusing to load builtins.print"):
        read_motion(path, fps=60)
    assert "code ran" not in capsys.readouterr().out


def test_a_new_format_is_one_module(tmp_path, monkeypatch):
    """A plain-text joints format, dropped into motion/formats, is read and written everywhere."""
    plugin_dir = tmp_path / "plugins"
    plugin_dir.mkdir()
    (plugin_dir / "txtj.py").write_text(textwrap.dedent('''
        import numpy as np
        from danceanyway.motion.core import Motion
        from danceanyway.motion.formats import MotionFormat

        def read(path, fps):
            return Motion(name=path.stem, fps=float(fps or 30),
                          positions=np.loadtxt(path, ndmin=2).reshape(-1, 24, 3), path=path)

        def write(path, dance):
            np.savetxt(path, np.asarray(dance.joints).reshape(len(dance.joints), -1))

        FORMAT = MotionFormat(name="txtj", suffixes=(".txtj",), read=read, write=write,
                              describe="a .txtj of joints")
    '''))
    monkeypatch.setattr(formats_pkg, "__path__", [*formats_pkg.__path__, str(plugin_dir)])
    registry.cache_clear()
    try:
        assert "txtj" in writable_formats()

        class Dance:
            joints = np.random.default_rng(0).normal(size=(5, 24, 3))

        out = write_motion(tmp_path / "d.txtj", Dance())
        motion = read_motion(out, fps=30)
        np.testing.assert_allclose(motion.joints, Dance.joints)
        assert motion.kind == "txtj"
    finally:
        registry.cache_clear()
        sys.modules.pop("danceanyway.motion.formats.txtj", None)
