"""Checkpoint files (danceanyway/checkpoint.py): plain dicts of tensors, stamped with their format,
read with ``weights_only`` and refused, naming the file, when they are not a danceanyway checkpoint.

A model file's contents are tested in test_models.py; the refusals seen from ``generate`` in
test_faults.py.
"""

from __future__ import annotations

import pickle

import pytest
import torch

import danceanyway
from danceanyway.checkpoint import FORMAT_VERSION, load_checkpoint, save_checkpoint
from danceanyway.errors import CheckpointError

from fixtures.pickles import RunsCode


def test_round_trip_adds_the_format_stamp(tmp_path):
    weights = {"w": torch.arange(6.0).reshape(2, 3)}
    path = save_checkpoint(tmp_path / "c.pt", {"kind": "model", "state_dict": weights, "stages": ["bps"]})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.pt"]  # no temporary file left
    payload = load_checkpoint(path, require=("state_dict",))
    assert payload["format"] == "danceanyway" and payload["format_version"] == FORMAT_VERSION
    assert payload["package_version"] == danceanyway.__version__
    assert payload["stages"] == ["bps"] and torch.equal(payload["state_dict"]["w"], weights["w"])
    assert torch.load(path, weights_only=True)["kind"] == "model"  # plain data: any torch reads it


def test_files_that_are_not_danceanyway_checkpoints_are_refused(tmp_path):
    with pytest.raises(CheckpointError, match="none.pt: checkpoint not found"):
        load_checkpoint(tmp_path / "none.pt")
    (tmp_path / "text.pt").write_text("not torch")
    with pytest.raises(CheckpointError, match="text.pt: not a readable checkpoint"):
        load_checkpoint(tmp_path / "text.pt")
    torch.save({"state_dict": {}}, tmp_path / "foreign.pt")
    with pytest.raises(CheckpointError, match="foreign.pt: not a danceanyway checkpoint"):
        load_checkpoint(tmp_path / "foreign.pt")
    for name, version, message in (("newer.pt", FORMAT_VERSION + 1, f"{FORMAT_VERSION + 1} is newer than this"),
                                   ("string.pt", "1", "'1' is not a positive integer")):
        torch.save({"format": "danceanyway", "format_version": version}, tmp_path / name)
        with pytest.raises(CheckpointError, match=f"{name}: checkpoint format version {message}"):
            load_checkpoint(tmp_path / name)
    path = save_checkpoint(tmp_path / "c.pt", {"kind": "model"})
    with pytest.raises(CheckpointError, match=r"c.pt: checkpoint lacks \['state_dict'\]"):
        load_checkpoint(path, require=("kind", "state_dict"))


def test_a_pickled_object_is_never_run(tmp_path, capsys):
    path = tmp_path / "evil.pt"
    torch.save({"format": "danceanyway", "format_version": 1, "x": RunsCode(print, "code ran")}, path,
               pickle_module=pickle)
    with pytest.raises(CheckpointError, match="evil.pt: not a readable checkpoint"):
        load_checkpoint(path)
    assert "code ran" not in capsys.readouterr().out


@pytest.mark.parametrize("kind, extra", [("model", "junk"), ("model", "weights"), ("train", "extra_tensor"),
                                         ("train", "payload")])
def test_an_unknown_entry_is_refused_by_name(tmp_path, kind, extra):
    """A crafted file cannot bring an entry its kind does not have (issue 20: an unknown 3 GB
    tensor was accepted); the file is memory-mapped, so the refused entry is never read."""
    big = torch.zeros(4 << 20, dtype=torch.uint8)  # 4 MiB: stands in for gigabytes
    path = save_checkpoint(tmp_path / "c.pt", {"kind": kind, "model_config": {}, extra: big})
    with pytest.raises(CheckpointError, match=rf"c.pt: unknown entries \['{extra}'\]; the file was not written"):
        load_checkpoint(path)


def test_the_bundled_model_has_only_known_entries():
    """(Training checkpoints are read through the same check by every resume test.)"""
    from danceanyway.checkpoint import KNOWN_KEYS
    from danceanyway.model_file import BUNDLED_CHECKPOINT

    assert set(load_checkpoint(BUNDLED_CHECKPOINT)) <= KNOWN_KEYS["model"]
