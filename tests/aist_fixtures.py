"""A tiny dataset in the exact AIST++ layout, for tests.

    aist/motions/<seq>.pkl          smpl_poses (N, 72) f32 (one file (N, 24, 3)), smpl_trans,
                                    smpl_scaling (1,), smpl_loss
    aist/splits/crossmodal_{train,val,test}.txt   (test has no final newline)
    aist/ignore_list.txt            one line with a trailing space
    music/<music id>.wav            click tracks at the AIST tempo of the id, 22050 Hz

Expected model-rate frames T = min(ceil(N / 6), audio seconds * 10) are in ``EXPECTED_FRAMES``.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import soundfile as sf

SCALING = 93.5  # AIST++ stores trans multiplied by a fitted scale of about this size
MUSIC_RATE = 22050

SPLITS = {
    "train": ["gBR_sBM_cAll_d04_mBR0_ch01", "gPO_sFM_cAll_d10_mPO1_ch02", "gHO_sBM_cAll_d19_mHO5_ch03"],
    "val": ["gBR_sBM_cAll_d05_mBR0_ch04"],
    "test": ["gLO_sFM_cAll_d13_mLO2_ch05"],
}
# One ignored sequence is in train, the other in no split (as in AIST++, the list is global).
IGNORED = ["gHO_sBM_cAll_d19_mHO5_ch03", "gWA_sBM_cAll_d25_mWA0_ch01"]
MOTION_FRAMES = {  # at 60 fps
    "gBR_sBM_cAll_d04_mBR0_ch01": 485,  # not a multiple of 6: ceil(485 / 6) = 81
    "gPO_sFM_cAll_d10_mPO1_ch02": 480,  # 80, but its song has only 70 frames
    "gHO_sBM_cAll_d19_mHO5_ch03": 480,
    "gBR_sBM_cAll_d05_mBR0_ch04": 540,  # shares mBR0 with ch01
    "gLO_sFM_cAll_d13_mLO2_ch05": 300,  # 50 frames: shorter than one 70-frame clip
}
MUSIC_SECONDS = {"mBR0": 10.0, "mPO1": 7.0, "mHO5": 8.0, "mLO2": 6.0}
MUSIC_BPM = {"mBR0": 80.0, "mPO1": 90.0, "mHO5": 135.0, "mLO2": 100.0}
EXPECTED_FRAMES = {
    "gBR_sBM_cAll_d04_mBR0_ch01": 81,
    "gPO_sFM_cAll_d10_mPO1_ch02": 70,
    "gHO_sBM_cAll_d19_mHO5_ch03": 80,
    "gBR_sBM_cAll_d05_mBR0_ch04": 90,
    "gLO_sFM_cAll_d13_mLO2_ch05": 50,
}
POSES_AS_24x3 = "gHO_sBM_cAll_d19_mHO5_ch03"


def make_motion(n: int, *, seed: int) -> dict[str, np.ndarray]:
    """A smooth AIST++-style motion dict of ``n`` frames at 60 fps."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 60.0
    phase = rng.uniform(0, 2 * np.pi, size=(24, 3))
    amp = rng.uniform(0.05, 0.4, size=(24, 3))
    poses = amp * np.sin(2 * np.pi * 1.3 * t[:, None, None] + phase)
    metres = np.stack([0.3 * np.sin(t), 0.9 + 0.05 * np.sin(4 * t), 0.1 * t], axis=-1)
    return {
        "smpl_poses": poses.reshape(n, 72).astype(np.float32),
        "smpl_trans": (metres * SCALING).astype(np.float32),
        "smpl_scaling": np.array([SCALING], dtype=np.float32),
        "smpl_loss": np.float64(1.5),
    }


def click_track(seconds: float, *, bpm: float, sample_rate: int = MUSIC_RATE) -> np.ndarray:
    """Decaying noise clicks on every beat over a quiet tone, float32 in [-1, 1]."""
    rng = np.random.default_rng(int(bpm))
    n = int(round(seconds * sample_rate))
    t = np.arange(n) / sample_rate
    y = 0.05 * np.sin(2 * np.pi * 220.0 * t)
    click_len = int(0.03 * sample_rate)
    envelope = np.exp(-np.arange(click_len) / (0.005 * sample_rate))
    for beat in np.arange(0.0, seconds, 60.0 / bpm):
        i = int(round(beat * sample_rate))
        seg = min(click_len, n - i)
        y[i:i + seg] += 0.8 * envelope[:seg] * rng.standard_normal(seg)
    return np.clip(y, -1, 1).astype(np.float32)


def write_tiny_aist(root: Path) -> tuple[Path, Path]:
    """Write the tiny dataset under ``root``; returns (aist_dir, music_dir)."""
    aist, music = Path(root) / "aist", Path(root) / "music"
    (aist / "motions").mkdir(parents=True)
    (aist / "splits").mkdir()
    music.mkdir()
    for i, (seq, n) in enumerate(MOTION_FRAMES.items()):
        data = make_motion(n, seed=i)
        if seq == POSES_AS_24x3:
            data["smpl_poses"] = data["smpl_poses"].reshape(n, 24, 3)
        with open(aist / "motions" / f"{seq}.pkl", "wb") as fh:
            pickle.dump(data, fh)
    for split, names in SPLITS.items():
        text = "\n".join(names)
        if split != "test":  # the test list has no final newline
            text += "\n"
        (aist / "splits" / f"crossmodal_{split}.txt").write_text(text)
    (aist / "ignore_list.txt").write_text(f"{IGNORED[0]} \n{IGNORED[1]}\n\n")
    for music_id, seconds in MUSIC_SECONDS.items():
        sf.write(music / f"{music_id}.wav", click_track(seconds, bpm=MUSIC_BPM[music_id]),
                 MUSIC_RATE, subtype="PCM_16")
    return aist, music
