"""The README's two set-up commands are a contract: CI runs the second one verbatim."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _setup_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```(?:bash|sh)\n(.*?)```", text, flags=re.S)
    return [b.strip() for b in blocks[:2]]


def test_readme_opens_with_two_setup_commands():
    first, second = _setup_commands()
    assert "danceanyway demo" in first and "pip install" in first
    assert "pytest" in second and ".[test]" in second
    # the CPU build of torch is installed explicitly before the package
    for cmd in (first, second):
        assert cmd.index("torch==") < cmd.index("-e ")


def test_ci_runs_the_readme_test_command():
    _, second = _setup_commands()
    ci_lines = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert second in ci_lines


def test_every_cli_subcommand_has_help():
    from danceanyway.cli import COMMANDS, main

    import contextlib
    import io

    import pytest

    for name in COMMANDS:
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf), pytest.raises(SystemExit) as exc:
            main([name, "--help"])
        assert exc.value.code == 0, name
        assert "usage: danceanyway" in buf.getvalue() and name in buf.getvalue()
        assert "--" in buf.getvalue(), f"{name} --help lists no options"


def test_usage_mistakes_are_one_line_with_exit_2(capsys):
    import pytest

    from danceanyway.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["generate", "song.wav", "--end", "abc"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("danceanyway generate: error: argument --end: invalid float value: 'abc'")
