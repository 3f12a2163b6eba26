"""Tiny datasets in the exact Dance-with-Melody layout, made from procedural dances.

    DIR/DANCE_<G>_<N>/audio.mp3       a synthesised song (mono mp3), the dance starting 1 s in
    DIR/DANCE_<G>_<N>/config.json     {"start_position": 25, "end_position": 25 + n + 3}
    DIR/DANCE_<G>_<N>/skeletons.json  {"length": n, "center": ..., "skeletons": ...} in cm

The 23 markers are placed on a procedural SMPL dance by :func:`joints_to_markers`, the inverse
of the reader's mapping (measured markers on their joints, the rest where the capture puts them).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import soundfile as sf

FPS = 25
START = 25  # 1 s of song before the dance
MUSIC_RATE = 22050


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def joints_to_markers(joints: np.ndarray) -> np.ndarray:
    """(n, 24, 3) SMPL joints, metres -> (n, 23, 3) Dance-with-Melody markers, metres."""
    from danceanyway.skeleton import JOINT_INDEX as J

    j = lambda name: joints[:, J[name]]  # noqa: E731
    m = np.zeros((joints.shape[0], 23, 3))
    lateral = _unit(j("left_shoulder") - j("right_shoulder"))
    m[:, 0] = j("head") - 0.055 * lateral
    m[:, 1] = j("head") + 0.055 * lateral
    hip_mid = 0.5 * (j("left_hip") + j("right_hip"))
    m[:, 2] = hip_mid + 0.12 * _unit(j("pelvis") - hip_mid)
    for side, base in (("right", 3), ("left", 12)):
        m[:, base] = j(f"{side}_shoulder")
        m[:, base + 1] = j(f"{side}_elbow")
        m[:, base + 2] = 0.5 * (j(f"{side}_elbow") + j(f"{side}_wrist"))
        m[:, base + 3] = j(f"{side}_wrist")
    m[:, 22], m[:, 21] = j("right_hand"), j("left_hand")
    for side, base in (("right", 7), ("left", 16)):
        m[:, base] = j(f"{side}_hip")
        m[:, base + 1] = j(f"{side}_knee")
        m[:, base + 2] = j(f"{side}_ankle")
        foot = _unit(j(f"{side}_foot") - j(f"{side}_ankle"))
        m[:, base + 3] = j(f"{side}_ankle") - 0.06 * foot  # heel
        m[:, base + 4] = j(f"{side}_foot")  # toe
    return m


def procedural_joints(*, seconds: float, seed: int, genre: str = "gBR") -> tuple[np.ndarray, object]:
    """A procedural dance at 25 fps and its song (the dance starts START frames into it)."""
    from danceanyway.data.synth_dance import generate_dance
    from danceanyway.data.synth_music import synthesize_song
    from danceanyway.skeleton import forward_kinematics

    rng = np.random.default_rng(seed)
    song = synthesize_song(bpm=100.0 + 5 * seed, seconds=seconds + START / FPS + 2.0,
                           sample_rate=MUSIC_RATE, rng=rng)
    n = int(seconds * FPS)
    beats = song.beat_times - START / FPS
    dance = generate_dance(beat_times=beats[beats > -1.0], n_frames=n, genre=genre, rng=rng, fps=FPS)
    return forward_kinematics(dance.poses, dance.pelvis), song


def write_sequence(folder: Path, *, seconds: float = 8.0, seed: int = 0) -> dict:
    """One sequence folder; returns its joints, markers and frame count."""
    joints, song = procedural_joints(seconds=seconds, seed=seed)
    markers = joints_to_markers(joints)
    folder.mkdir(parents=True, exist_ok=True)
    sf.write(folder / "audio.mp3", song.waveform, MUSIC_RATE, format="MP3")
    n = markers.shape[0]
    (folder / "config.json").write_text(json.dumps({"start_position": START, "end_position": START + n + 3}))
    cm = markers * 100.0
    center = cm[:, 2].copy()
    center[:, 1] = 0.0  # the published center is a ground-plane point, not a marker
    (folder / "skeletons.json").write_text(json.dumps({
        "length": n, "center": np.round(center, 2).tolist(),
        "skeletons": np.round(cm - center[:, None], 2).tolist()}))
    return {"joints": joints, "markers": markers, "frames": n}


def write_dataset(root: Path, names: tuple[str, ...] = ("DANCE_C_1", "DANCE_C_2", "DANCE_W_1",
                                                        "DANCE_W_2", "DANCE_W_3"),
                  seconds: float = 8.0) -> dict[str, dict]:
    """A dataset folder of several sequences (two genres)."""
    return {name: write_sequence(root / name, seconds=seconds, seed=i) for i, name in enumerate(names)}
