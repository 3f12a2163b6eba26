"""The dataset registry (danceanyway.data.registry): every reader behind one protocol, and a new
dataset is its module (with its name in MODULES) and its test, as a new motion format is."""

from __future__ import annotations

import json
import sys
import textwrap

import pytest

import danceanyway.data as data_pkg
from danceanyway.data import registry as reg
from danceanyway.errors import DatasetError


def test_every_dataset_module_registers_itself():
    kinds = reg.registry()
    assert list(kinds) == ["aist", "dwm", "motionmind"]
    assert {k.name for k in kinds.values() if k.evaluable} == {"aist", "dwm"}
    for kind in kinds.values():
        assert next(iter(kind.options)) == kind.name  # its own folder's option first
    assert list(reg.dataset_options()) == ["aist", "music", "dwm", "motionmind"]
    assert list(reg.dataset_options(evaluable=True)) == ["aist", "music", "dwm"]


def test_a_dataset_is_opened_from_its_options_and_refused_in_one_line(tmp_path):
    with pytest.raises(DatasetError, match=r"^no dataset given: pass a dataset folder \(--aist, --dwm, --motionmind\)$"):
        reg.open_datasets({"music": tmp_path})
    with pytest.raises(DatasetError, match=r"an AIST\+\+ folder needs its music folder \(--music\)$"):
        reg.open_datasets({"aist": tmp_path})
    with pytest.raises(DatasetError, match=r"prepared into a cache only"):
        reg.open_datasets({"motionmind": tmp_path})


@pytest.fixture()
def toy_dataset(tmp_path, monkeypatch):
    """A dataset module dropped beside the others: AIST++-shaped folders under another name."""
    plugins = tmp_path / "plugins"
    plugins.mkdir()
    (plugins / "toy.py").write_text(textwrap.dedent('''
        from pathlib import Path
        from danceanyway.data.aist import AistDataset
        from danceanyway.data.registry import DatasetKind

        class ToyDataset(AistDataset):
            kind = "toy"

            def genre(self, seq):
                return None

        DATASET = DatasetKind(name="toy", title="toy", open=lambda values, opened, out_dir: ToyDataset(
            values["toy"], Path(values["toy"]) / "wav"), options={"toy": "a toy folder"})
    '''))
    monkeypatch.setattr(data_pkg, "__path__", [*data_pkg.__path__, str(plugins)])
    monkeypatch.setattr(reg, "MODULES", (*reg.MODULES, "toy"))
    reg.registry.cache_clear()
    yield
    reg.registry.cache_clear()
    sys.modules.pop("danceanyway.data.toy", None)


def test_a_new_dataset_is_one_module(toy_dataset, tmp_path, capsys):
    from danceanyway.cli import main
    from danceanyway.data.synth import write_synthetic_dataset

    summary = write_synthetic_dataset(tmp_path / "toy", sequences=3, seconds=8, seed=0, progress=False)
    assert "toy" in reg.dataset_options()
    assert main(["prepare", "--toy", str(summary.root), "--out", str(tmp_path / "cache"), "--quiet"]) == 0
    assert capsys.readouterr().out.startswith(f"prepared {tmp_path / 'cache'}: ")
    index = json.loads((tmp_path / "cache" / "index.json").read_text())
    assert sorted(index["sequences"]) == sorted(s for split in index["splits"].values() for s in split)
    assert index["sequences"] and all("genre" not in entry for entry in index["sequences"].values())
