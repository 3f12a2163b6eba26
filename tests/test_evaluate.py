"""`danceanyway evaluate`: the Table-1 protocol end to end, and the scores it is built from.

The protocol's own helpers (splits, per-sequence seeds, the reference set, report.json) are
tested in test_protocol.py.

The end-to-end test runs the real command on the procedural dataset with a random-initialised
tiny model: what is tested is the protocol (what is generated, what is scored against what,
which files are written), not the dance quality. Its numbers are checked against an
independent route: `metrics.evaluate_folders` on the written dances and the reference motions.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from danceanyway.errors import CheckpointError, DatasetError, OutputExistsError
from danceanyway.metrics.evaluate import COLUMNS, MotionScores, aggregate_scores, markdown_table, motion_scores
from danceanyway.protocol import sequence_seed

from fixtures.aist import fake_aist
from fixtures.models import make_model_file
from fixtures.motion import STANDING, random_walk, rest_pose

SECONDS = 4.0  # generated per song in the end-to-end test (the songs last 10 s)


# --------------------------------------------------------------------------------------------
# Helpers


def cli(*argv: str) -> int:
    from danceanyway.cli import main

    return main(list(argv))


# --------------------------------------------------------------------------------------------
# Building blocks: the scores of metrics/evaluate.py


def test_motion_scores_of_a_still_body_are_zero():
    joints = np.repeat((rest_pose() + STANDING)[None], 30, axis=0)
    s = motion_scores("still", joints, music_beats=np.array([5, 15]), max_seconds=None)
    # no motion, no kinetic energy (the expenditure channels carry the reference's quirk)
    np.testing.assert_allclose(s.kinetic.reshape(24, 3)[:, :2], 0.0, atol=1e-12)
    assert s.pfc == 0.0
    assert s.bas == 0.0  # beats inside, but a constant velocity has no minimum
    assert s.frames == 30
    assert np.isnan(motion_scores("x", joints, music_beats=None).bas)


def test_aggregate_equals_evaluate_folders(tmp_path):
    """The in-memory route and the folder route of metrics give the same Table-1 numbers."""
    from danceanyway.metrics import evaluate_folders

    gt = {f"gt{i}": random_walk(90 + 10 * i, seed=i) for i in range(4)}
    pred = {f"pr{i}": random_walk(80, seed=10 + i, step=0.02) for i in range(3)}
    for folder, motions in (("gt", gt), ("pred", pred)):
        (tmp_path / folder).mkdir()
        for name, joints in motions.items():
            np.savez(tmp_path / folder / f"{name}.npz", joints=joints)
    expected = evaluate_folders(tmp_path / "gt", tmp_path / "pred", fps=60, max_seconds=1.0)
    got = aggregate_scores([motion_scores(n, j, music_beats=None, max_seconds=1.0) for n, j in gt.items()],
                           [motion_scores(n, j, music_beats=None, max_seconds=1.0) for n, j in pred.items()])
    for row in ("pred", "gt"):
        for key, value in expected[row].items():
            assert got[row][key] == pytest.approx(value, rel=1e-9), (row, key)
    assert got["pred"]["bas"] is None and got["gt"]["bas"] is None  # no music: undefined
    one = got_one = [motion_scores("a", gt["gt0"], music_beats=None)]
    with pytest.raises(DatasetError, match="ground truth set: 1 motion"):
        aggregate_scores(one, got_one * 2)


def test_markdown_table_layout():
    pred = {"fid_k": 17.981, "fid_g": 9.42, "div_k": 10.62, "div_g": 7.51, "bas": 0.3312, "pfc": None}
    gt = {"div_k": 10.61, "div_g": 7.48, "bas": 0.24, "pfc": 0.32}
    lines = markdown_table([("DanceAnyWay", pred)], gt=gt).splitlines()
    assert lines[0] == "| Method | FID_k ↓ | FID_g ↓ | MD_k → | MD_g → | BAS ↑ | PFC ↓ |"
    assert lines[1].count("---") == len(COLUMNS) + 1
    assert lines[2] == "| Ground Truth | – | – | 10.61 | 7.48 | 0.2400 | 0.3200 |"
    assert lines[3] == "| DanceAnyWay | 17.98 | 9.42 | 10.62 | 7.51 | 0.3312 | – |"
    assert len(markdown_table([("a", pred), ("b", pred)]).splitlines()) == 4  # no GT row
    huge = markdown_table([("m", {**pred, "fid_g": 2.6916e17})]).splitlines()[2]
    assert huge.startswith("| m | 17.98 | 2.69e+17 |")
    # genre accuracy gets its column when a row has it
    lines = markdown_table([("m", {**pred, "genre_acc": 0.5})], gt=gt).splitlines()
    assert lines[0].endswith("| PFC ↓ | Genre acc. ↑ |")
    assert lines[2].endswith("| 0.3200 | – |") and lines[3].endswith("| – | 0.50 |")


# --------------------------------------------------------------------------------------------
# Clear one-line errors (no model needed: inputs are checked before anything loads)


def test_cli_errors(tmp_path, capsys):
    ckpt = tmp_path / "model.pt"
    ckpt.write_bytes(b"x")
    root = fake_aist(tmp_path / "aist", names={"train": ["gBR_sBM_cAll_d04_mBR0_ch01"]})
    base = ["evaluate", "--aist", str(root), "--music", str(root / "music"), "--out", str(tmp_path / "r")]

    cases = [
        (["--checkpoint", str(tmp_path / "missing.pt")], "missing.pt: checkpoint not found"),
        (["--checkpoint", str(ckpt), "--aist", str(tmp_path / "nope")], "nope: AIST\\+\\+ folder not found"),
        (["--checkpoint", str(ckpt), "--split", "test"], "split test lists no sequences"),
        (["--checkpoint", str(ckpt), "--split", "tst"], "unknown split 'tst'"),
        (["--checkpoint", str(ckpt), "--seconds", "0"], "--seconds 0.0: expected a positive"),
    ]
    for extra, message in cases:
        assert cli(*base, *extra) == 1
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "danceanyway evaluate: error:" in err
        assert __import__("re").search(message, err), (message, err)


# --------------------------------------------------------------------------------------------
# End to end on the procedural dataset


@pytest.fixture(scope="module")
def run_report(tmp_path_factory):
    from danceanyway.data.synth import write_synthetic_dataset

    root = tmp_path_factory.mktemp("evaluate")
    data = write_synthetic_dataset(root / "aist", sequences=6, seconds=10, seed=0, progress=False)
    model = make_model_file(root / "tiny.pt")
    out = root / "report"
    argv = ["evaluate", "--aist", str(data.root), "--music", str(data.root / "wav"),
            "--checkpoint", str(model), "--out", str(out), "--seconds", str(SECONDS),
            "--device", "cpu", "--quiet"]
    rc = cli(*argv)
    return {"rc": rc, "out": out, "data": data, "model": model, "argv": argv}


def test_end_to_end_report(run_report):
    assert run_report["rc"] == 0
    out, data = run_report["out"], run_report["data"]
    report = json.loads((out / "report.json").read_text())
    # the synthetic AIST++ names carry genres: both rows say how many dances look like theirs
    assert set(report["pred"]) == {"fid_k", "fid_g", "div_k", "div_g", "bas", "pfc", "genre_acc"}
    assert set(report["gt"]) == {"div_k", "div_g", "bas", "pfc", "genre_acc"}
    for row in ("pred", "gt"):
        for key, value in report[row].items():
            assert isinstance(value, float) and np.isfinite(value), (row, key, value)
    assert 0.0 <= report["pred"]["bas"] <= 1.0 and report["pred"]["fid_k"] >= 0.0
    proto = report["protocol"]
    split_seqs = data.splits["test"] + data.splits["val"]
    assert proto["split"] == "test+val" and proto["n_sequences"] == len(split_seqs)
    assert proto["n_reference"] == len(data.sequences) - len(data.ignore)
    assert proto["seconds"] == SECONDS and proto["fps"] == 60 and proto["seed_seconds"] == 2.0
    from danceanyway.io import file_sha256

    assert proto["checkpoint_sha256"] == file_sha256(run_report["model"])
    assert proto["figure_sequence"] == data.splits["test"][0]

    # one dance per sequence, the first SECONDS of the song at 60 fps
    preds = sorted(p.stem for p in (out / "pred").glob("*.npz"))
    assert preds == sorted(split_seqs)
    with np.load(out / "pred" / f"{split_seqs[0]}.npz") as f:
        assert f["joints"].shape[1:] == (24, 3)
        assert abs(f["joints"].shape[0] - SECONDS * 60) <= 6
        meta = json.loads(str(f["metadata"]))
    assert meta["fps"] == 60 and meta["seed_motion"].endswith(f"{split_seqs[0]}.pkl")
    assert meta["evaluate"]["seed"] == sequence_seed(0, split_seqs[0])

    png = (out / "beat_alignment.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    md = (out / "report.md").read_text()
    assert "| Ground Truth |" in md and "| DanceAnyWay |" in md and "FID_k ↓" in md
    assert not list(out.glob(".*"))  # no temporary files left behind


def test_end_to_end_rescores_with_metrics(run_report, tmp_path):
    """`metrics` on REPORT/pred and the reference motions reproduces report.json."""
    from danceanyway.metrics import evaluate_folders

    out, data = run_report["out"], run_report["data"]
    gt = tmp_path / "gt"
    gt.mkdir()
    for name in (out / "reference.txt").read_text().split():
        shutil.copy(data.root / "motions" / f"{name}.pkl", gt)
    again = evaluate_folders(gt, out / "pred", music_dir=data.root / "wav", max_seconds=SECONDS)
    report = json.loads((out / "report.json").read_text())
    for row in ("pred", "gt"):
        for key, value in again[row].items():
            assert report[row][key] == pytest.approx(value, rel=1e-6, abs=1e-9), (row, key)


def test_end_to_end_refuses_and_resumes(run_report, capsys):
    out, argv = run_report["out"], run_report["argv"]
    before = json.loads((out / "report.json").read_text())
    assert cli(*argv) == 1
    assert "report.json: already exists (pass --overwrite" in capsys.readouterr().err

    # An interrupted run leaves dances but no report.json: a rerun reuses the dances.
    (out / "report.json").unlink()
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "pred").glob("*.npz")}
    assert cli(*argv) == 0
    assert {p.name: p.stat().st_mtime_ns for p in (out / "pred").glob("*.npz")} == stamps
    assert json.loads((out / "report.json").read_text())["pred"] == before["pred"]

    # A dance from another seed is not silently mixed in.
    (out / "report.json").unlink()
    i = argv.index("--quiet")
    assert cli(*argv[:i], "--seed", "5", *argv[i:]) == 1
    assert "was not generated with this checkpoint, seed and --seconds" in capsys.readouterr().err
    assert cli(*argv, "--overwrite") == 0  # --overwrite starts over
    assert json.loads((out / "report.json").read_text())["pred"] == pytest.approx(before["pred"])


# --------------------------------------------------------------------------------------------
# scripts/results_table.py (the merge step of scripts/run_ablations.sh)


def _results_table():
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "scripts" / "results_table.py"
    spec = importlib.util.spec_from_file_location("results_table", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _fake_report(folder: Path, *, fid_k: float, seconds: float = 20.0, label: str = "x") -> Path:
    folder.mkdir()
    proto = {"split": "test+val", "seconds": seconds, "fps": 60, "n_sequences": 8, "n_reference": 40,
             "reference": "r", "seed": 0, "label": label}
    report = {"pred": {"fid_k": fid_k, "fid_g": 1.0, "div_k": 2.0, "div_g": 3.0, "bas": 0.25, "pfc": 1.5},
              "gt": {"div_k": 9.0, "div_g": 7.0, "bas": 0.3, "pfc": 0.5}, "protocol": proto}
    (folder / "report.json").write_text(json.dumps(report))
    return folder


def test_results_table_merges_reports(tmp_path, capsys):
    mod = _results_table()
    a = _fake_report(tmp_path / "a", fid_k=12.345, label="Full")
    b = _fake_report(tmp_path / "b", fid_k=20.0)
    lines = mod.build_table([str(a), f"{b}=− BPS"], budget="tiny, 2 epochs").splitlines()
    assert lines[2] == "| Ground Truth | – | – | 9.00 | 7.00 | 0.3000 | 0.5000 |"
    assert lines[3].startswith("| Full | 12.35 |")  # label recorded in the report
    assert lines[4].startswith("| − BPS | 20.00 |")  # label given on the command line
    assert lines[-1] == "Same budget for every row: tiny, 2 epochs."
    c = _fake_report(tmp_path / "c", fid_k=1.0, seconds=10.0)
    assert mod.main([str(a), str(c)]) == 1
    assert "protocol seconds=10.0 differs" in capsys.readouterr().err
