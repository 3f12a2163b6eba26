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

from fixtures.pickles import RunsCode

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
                    and node.attr in ("load", "loads", "Unpickler", "_Unpickler"):
                readers.add(str(path.relative_to(PACKAGE)))
    assert readers == {"motion/safe_pickle.py"}


def test_every_format_module_registers_itself():
    """Each module of motion/formats registers one format, named after the module: the registry is
    the only list of formats."""
    modules = {p.stem for p in Path(formats_pkg.__file__).parent.glob("*.py") if p.stem != "__init__"}
    assert modules and {f.name for f in registry().values()} == modules


def test_the_metrics_reader_refuses_code_in_pickles(tmp_path, capsys):
    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps({"pred_position": RunsCode(print, "code ran")}))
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
        # every list of formats comes from the registry: the commands' help and options too
        from danceanyway.cli import build_parser
        from danceanyway.commands.shared import parse_formats

        assert parse_formats("npz,txtj") == ["npz", "txtj"]
        commands = build_parser("generate")._subparsers._group_actions[0].choices
        assert "txtj" in commands["generate"].description and "txtj" in commands["convert"].description
        assert "txtj" in commands["generate"].format_help()  # --format's choices, --seed-motion's sources
    finally:
        registry.cache_clear()
        sys.modules.pop("danceanyway.motion.formats.txtj", None)


# ---------------------------------------------------------------------------------------------
# The layers of docs/design.md, read from its table: the doc is the one list.

DESIGN = Path(__file__).resolve().parents[1] / "docs" / "design.md"


def _layer_table() -> list[tuple[str, list[str]]]:
    """``[(layer, [module or folder/, ...]), ...]`` top first, from the Architecture table."""
    import re

    text = DESIGN.read_text(encoding="utf-8")
    section = text[text.index("## Architecture: the layers"):]
    layers = []
    for line in section.splitlines()[1:]:
        if line.startswith("## "):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 3 or cells[0] in ("layer", "") or set(cells[0]) <= {"-"}:
            continue
        modules = re.sub(r"\([^)]*\)", "", cells[1])  # a folder's listed parts are the folder
        layers.append((cells[0].strip("*"), re.findall(r"`([^`]+)`", modules)))
    return layers


def _layer_of(module: str, table: list[tuple[str, list[str]]]) -> int | None:
    """Index of the layer holding ``module`` ("audio", "motion/core", "commands/generate")."""
    for rank, (_, names) in enumerate(table):
        for name in names:
            if module == name or (name.endswith("/") and module.startswith(name)):
                return rank
    return None


def _package_modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("").as_posix()
        if rel in ("__init__", "__main__"):
            continue  # the package's lazy front door and `python -m`, above every layer
        out[rel.removesuffix("/__init__") + ("/" if rel.endswith("__init__") else "")] = path
    return out


def _imports(path: Path, module: str) -> set[str]:
    """Package modules that ``path`` imports (relative or absolute, at any depth in the file)."""
    package = module.rsplit("/", 1)[0].split("/") if "/" in module.rstrip("/") else []
    if module.endswith("/"):
        package = module.rstrip("/").split("/")
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)] if node.level > 1 else package
                parts = base + (node.module.split(".") if node.module else [])
            elif node.module and node.module.split(".")[0] == "danceanyway":
                parts = node.module.split(".")[1:]
            else:
                continue
            targets = ["/".join(parts + [a.name]) for a in node.names] + ["/".join(parts)]
            found.update(t for t in targets if t)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "danceanyway":
                    found.add("/".join(a.name.split(".")[1:]))
    return found


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The module or package folder a dotted import names (``models/model`` or ``models/``)."""
    if name in modules:
        return name
    if name + "/" in modules:
        return name + "/"
    return None


def test_the_layer_table_places_every_module():
    table = _layer_table()
    names = [n for _, ns in table for n in ns]
    assert "study/" in names and "checkpoint" in names
    unplaced = [m for m in _package_modules() if _layer_of(m, table) is None]
    assert unplaced == [], "add these modules to the layer table of docs/design.md"


def test_no_import_goes_up_a_layer():
    """Each layer imports only its own and the layers above it (docs/design.md's table)."""
    table = _layer_table()
    modules = _package_modules()
    wrong = []
    for module, path in modules.items():
        rank = _layer_of(module, table)
        for name in _imports(path, module):
            target = _resolve(name, modules)
            if target is None or rank is None:
                continue
            target_rank = _layer_of(target, table)
            if target_rank is not None and target_rank > rank:
                wrong.append(f"{module} ({table[rank][0]}) imports {target} ({table[target_rank][0]})")
    assert wrong == []


def test_models_raise_no_user_error_for_their_own_contracts():
    """A tensor of the wrong shape inside the networks is a bug (ValueError, printed as an
    internal error), not a user's error; only a model file's content is the user's
    (CheckpointError)."""
    family = {name for name, obj in vars(danceanyway.errors).items()
              if isinstance(obj, type) and issubclass(obj, danceanyway.errors.DanceAnyWayError)}
    raised = []
    for path in sorted((PACKAGE / "models").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call) \
                    and isinstance(node.exc.func, ast.Name) and node.exc.func.id in family:
                raised.append((path.name, node.exc.func.id))
    assert raised and {cls for _, cls in raised} == {"CheckpointError"}


def test_one_home_for_each_check():
    """The device rule, the output-folder check and the song span are each defined once."""
    defined: dict[str, list[str]] = {}
    for path, tree in _modules():
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef):
                defined.setdefault(node.name, []).append(str(path.relative_to(PACKAGE)))
    assert defined["resolve_device"] == ["devices.py"]
    assert defined["check_out_folder"] == ["io.py"]
    assert defined["song_span"] == ["audio.py"]
    source = "\n".join(p.read_text(encoding="utf-8") for p in PACKAGE.rglob("*.py"))
    assert source.count('"exists and is not a folder"') == 1  # the message, not the docs


def test_the_package_root_lists_its_public_names_and_stays_light():
    """``dir(danceanyway)`` shows what ``__all__`` promises (generate, Dance, retarget and the
    error every failure derives from), and listing them imports no torch."""
    import subprocess
    import sys

    code = ("import sys, danceanyway; names = dir(danceanyway); print('torch' in sys.modules); "
            "print(' '.join(n for n in danceanyway.__all__ if n in names)); "
            "from danceanyway import DanceAnyWayError; from danceanyway.errors import OutputExistsError; "
            "print(issubclass(OutputExistsError, DanceAnyWayError))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split("\n")
    assert out[0] == "False"
    assert set(out[1].split()) == {"__version__", "generate", "Dance", "Dancer", "retarget", "DanceAnyWayError"}
    assert out[2] == "True"


def test_the_version_lives_in_one_place():
    """``danceanyway/version.py`` holds it; ``pyproject.toml`` reads it from there, and the
    modules import it from there, not from the package root (which would point up a layer)."""
    import importlib.metadata
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+

    project = tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text(encoding="utf-8"))
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "danceanyway.version.__version__"}
    assert importlib.metadata.version("danceanyway") == danceanyway.__version__
    from_root = [str(p.relative_to(PACKAGE)) for p, tree in _modules() for node in ast.walk(tree)
                 if isinstance(node, ast.ImportFrom) and node.level and not node.module
                 and any(a.name == "__version__" for a in node.names)]
    assert from_root == []
