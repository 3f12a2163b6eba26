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


DOCS_MAX_LINES = 400


def _doc_pages():
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def test_no_docs_page_is_over_400_lines():
    long = [f"{p.relative_to(ROOT)} ({n})" for p in _doc_pages()
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > DOCS_MAX_LINES]
    assert long == []


def test_every_relative_link_in_the_docs_names_a_file_that_exists():
    """Pages were split (results, benchmarks, reliability): a link into a moved section must follow it."""
    import re

    broken = []
    for page in _doc_pages():
        text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)  # not code blocks
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"^(https?:|mailto:|#)", target):
                continue
            if not (page.parent / target.split("#")[0]).exists():
                broken.append(f"{page.relative_to(ROOT)} -> {target}")
    assert broken == []
