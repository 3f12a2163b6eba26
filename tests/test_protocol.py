"""The evaluation protocol's helpers (danceanyway/protocol.py): splits, per-sequence seeds, the
reference set and report.json. The protocol end to end is in test_evaluate.py."""

from __future__ import annotations

import pytest

from danceanyway.errors import ConfigError, DatasetError
from danceanyway.protocol import parse_splits, read_report, sequence_seed

from fixtures.aist import fake_aist


def test_parse_splits():
    assert parse_splits("test+val") == ("test", "val")
    assert parse_splits("val") == ("val",)
    assert parse_splits(" test + test+train") == ("test", "train")
    with pytest.raises(ConfigError, match="unknown split 'dev'"):
        parse_splits("test+dev")
    with pytest.raises(ConfigError, match="joined by '\\+'"):
        parse_splits("test++val")


def test_sequence_seed_is_a_function_of_seed_and_name():
    a = sequence_seed(0, "gBR_sBM_cAll_d04_mBR0_ch01")
    assert a == sequence_seed(0, "gBR_sBM_cAll_d04_mBR0_ch01")
    assert a != sequence_seed(1, "gBR_sBM_cAll_d04_mBR0_ch01")
    assert a != sequence_seed(0, "gBR_sBM_cAll_d04_mBR0_ch02")
    assert 0 <= a < 2**60


def test_reference_set_is_every_motion_minus_the_ignore_list(tmp_path):
    from danceanyway.data import AistDataset

    names = {"train": ["gBR_sBM_cAll_d04_mBR0_ch01", "gPO_sBM_cAll_d10_mPO1_ch02"],
             "val": ["gHO_sFM_cAll_d20_mHO5_ch13"], "test": ["gJB_sBM_cAll_d07_mJB5_ch03"]}
    root = fake_aist(tmp_path / "aist", names=names, ignore=["gPO_sBM_cAll_d10_mPO1_ch02"],
                     extra=["gKR_sBM_cAll_d28_mKR2_ch04"])  # in no split, like 388 AIST++ motions
    ref = AistDataset(root, root / "music").reference_sequences()
    assert ref == sorted(["gBR_sBM_cAll_d04_mBR0_ch01", "gHO_sFM_cAll_d20_mHO5_ch13",
                          "gJB_sBM_cAll_d07_mJB5_ch03", "gKR_sBM_cAll_d28_mKR2_ch04"])
    (root / "motions" / "notes.pkl").write_bytes(b"")
    with pytest.raises(DatasetError, match="notes.pkl: not an AIST\\+\\+ motion name"):
        AistDataset(root, root / "music").reference_sequences()


def test_read_report_errors(tmp_path):
    with pytest.raises(DatasetError, match="report not found"):
        read_report(tmp_path)
    (tmp_path / "report.json").write_text("{not json")
    with pytest.raises(DatasetError, match="report.json is not valid JSON"):
        read_report(tmp_path)
    (tmp_path / "report.json").write_text('{"pred": {}}')
    with pytest.raises(DatasetError, match="keys pred, gt and protocol"):
        read_report(tmp_path / "report.json")


def test_dwm_window_dances_are_the_dances_generate_makes_of_the_dancers_windows(tmp_path):
    """The choreography scripts' dances: each song from its capture's start (plus a shift), for
    ``seconds``, at 60 fps, exactly what ``generate`` makes of that span with the seed and genre."""
    import numpy as np

    from danceanyway import generate
    from danceanyway.data.dwm import DwmDataset
    from danceanyway.model_file import load_model
    from danceanyway.protocol import dwm_window_dances
    from fixtures.dwm import write_dataset
    from fixtures.models import make_model_file

    write_dataset(tmp_path / "dwm", names=("DANCE_C_1", "DANCE_W_1"), seconds=4.0)
    dataset = DwmDataset(tmp_path / "dwm")
    loaded = load_model(make_model_file(tmp_path / "m.pt"), device="cpu")
    seqs = ["DANCE_C_1", "DANCE_W_1"]
    asked = []
    dances = dwm_window_dances(dataset, seqs, loaded, seconds=2.0, seed=3, shift=0.5,
                               genre=lambda seq: asked.append(seq))
    assert list(dances) == seqs and asked == seqs
    for seq in seqs:
        start = dataset.music_start(seq) + 0.5
        alone = generate(dataset.music_path(seq), model=loaded, start=start, end=start + 2.0, fps=60, seed=3)
        assert dances[seq].shape == (120, 24, 3)
        np.testing.assert_array_equal(dances[seq], alone.joints)
