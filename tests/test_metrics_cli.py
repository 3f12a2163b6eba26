"""`danceanyway metrics`: table, exact JSON layout, one-line errors."""

from __future__ import annotations

import json

import numpy as np
import soundfile as sf

from danceanyway.cli import main


def write_set(folder, seeds, n=90):
    folder.mkdir(parents=True, exist_ok=True)
    base = np.zeros((24, 3))
    base[:, 1] = np.linspace(0.0, 1.6, 24)
    for s in seeds:
        rng = np.random.default_rng(s)
        joints = base[None] + np.cumsum(rng.normal(0, 0.01 * (1 + s), size=(n, 24, 3)), axis=0)
        np.savez(folder / f"gBR_sBM_cAll_d0{s}_mBR0_ch01.npz", joints=joints)
    return folder


def run(capsys, *argv):
    code = main(["metrics", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_table_and_json(tmp_path, capsys):
    gt = write_set(tmp_path / "gt", [0, 1, 2])
    pred = write_set(tmp_path / "pred", [3, 4])
    code, out, err = run(capsys, "--gt", str(gt), "--pred", str(pred), "--max-seconds", "1")
    assert code == 0, err
    lines = out.strip().splitlines()
    # AIST++ names say each motion's genre (break): the table adds genre accuracy
    assert [c.split()[0] for c in lines[0].strip("|").split("|")] == [
        "Method", "FID_k", "FID_g", "MD_k", "MD_g", "BAS", "PFC", "Genre"]
    assert lines[2].startswith("| Ground Truth |") and lines[3].startswith("| Prediction |")

    code, out, err = run(capsys, "--gt", str(gt), "--pred", str(pred), "--max-seconds", "1", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert list(data) == ["pred", "gt"]
    assert set(data["pred"]) == {"fid_k", "fid_g", "div_k", "div_g", "pfc", "genre_acc"}
    assert set(data["gt"]) == {"div_k", "div_g", "pfc", "genre_acc"}
    assert data["pred"]["fid_k"] > 0 and data["gt"]["div_k"] > 0
    # the table shows the same numbers
    assert f"{data['pred']['fid_k']:.2f}" in lines[3]


def test_json_with_music_has_bas(tmp_path, capsys):
    gt = write_set(tmp_path / "gt", [0, 1])
    music = tmp_path / "music"
    music.mkdir()
    sr = 22050
    y = np.zeros(int(sr * 2.0), dtype=np.float32)
    for c in np.arange(0.25, 2.0, 0.5):
        y[int(c * sr):int(c * sr) + 200] = 0.8
    sf.write(music / "mBR0.wav", y, sr)
    code, out, err = run(capsys, "--gt", str(gt), "--pred", str(gt), "--music", str(music),
                         "--max-seconds", "0", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert set(data["pred"]) == {"fid_k", "fid_g", "div_k", "div_g", "bas", "pfc", "genre_acc"}
    assert set(data["gt"]) == {"div_k", "div_g", "bas", "pfc", "genre_acc"}
    assert 0.0 <= data["gt"]["bas"] <= 1.0 and data["gt"]["bas"] == data["pred"]["bas"]


def test_errors_are_one_line_naming_the_file(tmp_path, capsys):
    gt = write_set(tmp_path / "gt", [0, 1])
    empty = tmp_path / "empty"
    empty.mkdir()
    code, out, err = run(capsys, "--gt", str(gt), "--pred", str(empty))
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and "empty: motion folder is empty" in err

    bad = write_set(tmp_path / "bad", [0])
    (bad / "broken.npz").write_bytes(b"garbage")
    code, _, err = run(capsys, "--gt", str(gt), "--pred", str(bad))
    assert code == 1 and err.count("\n") == 1 and "broken.npz: cannot read npz" in err

    shape = write_set(tmp_path / "shape", [0])
    np.savez(shape / "wrong.npz", joints=np.zeros((10, 17, 3)))
    code, _, err = run(capsys, "--gt", str(gt), "--pred", str(shape))
    assert code == 1 and err.count("\n") == 1
    assert "wrong.npz: joint positions have shape (10, 17, 3), expected (T, 24, 3)" in err

    code, _, err = run(capsys, "--gt", str(gt), "--pred", str(gt), "--music", str(tmp_path / "none"))
    assert code == 1 and "none: music folder does not exist" in err
