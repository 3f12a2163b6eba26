"""Stick-figure video: duration = dance duration, audio muxed when given, atomic, checked inputs."""

from __future__ import annotations

import re
import subprocess

import imageio_ffmpeg
import numpy as np
import pytest

from danceanyway.data.synth import write_example_song
from danceanyway.data.synth_dance import generate_dance
from danceanyway.errors import AudioError, ConfigError, MotionFormatError, OutputExistsError
from danceanyway.export.video import render_filmstrip, render_video
from danceanyway.skeleton import forward_kinematics

FPS = 30
SIZE = (160, 128)


@pytest.fixture(scope="module")
def joints() -> np.ndarray:
    d = generate_dance(beat_times=0.2 + 0.5 * np.arange(4), n_frames=FPS, genre="gMH",
                       rng=np.random.default_rng(0), fps=FPS)
    return forward_kinematics(d.poses, d.pelvis)  # 1 s of dance


def _probe(path) -> str:
    """ffmpeg's description of a file's streams (it exits 1 for lack of an output; fine)."""
    return subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)],
                          capture_output=True, text=True).stderr


def _container_seconds(info: str) -> float:
    h, m, s = re.search(r"Duration: (\d+):(\d+):([\d.]+)", info).groups()
    return int(h) * 3600 + int(m) * 60 + float(s)


def test_video_without_audio(tmp_path, joints):
    out = render_video(tmp_path / "dance.mp4", joints=joints, fps=FPS, size=SIZE, title="t")
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == FPS and abs(seconds - 1.0) < 1e-6
    info = _probe(out)
    assert "Video: h264" in info and "Audio:" not in info and f"{SIZE[0]}x{SIZE[1]}" in info
    assert [p.name for p in tmp_path.iterdir()] == ["dance.mp4"]  # no temp file left behind


def test_video_with_longer_audio_is_cut_to_the_dance(tmp_path, joints):
    song = write_example_song(tmp_path / "song.wav", seconds=3, seed=0)
    out = render_video(tmp_path / "dance.mp4", joints=joints, fps=FPS, audio_path=song,
                       audio_start=0.5, size=SIZE)
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(out))
    info = _probe(out)
    assert frames == FPS and "Audio: aac" in info
    assert abs(_container_seconds(info) - 1.0) < 0.1


def test_frame_draws_left_and_right_colours(tmp_path, joints):
    from matplotlib.image import imread

    # A filmstrip of one frame: the frame the video starts with, losslessly, in the last SIZE[0] columns.
    strip = render_filmstrip(tmp_path / "f.png", [("", joints)], fps=FPS, times=[0.0], size=SIZE)
    img = np.round(imread(strip)[:, -SIZE[0]:, :3] * 255).astype(int)
    assert img.shape == (SIZE[1], SIZE[0], 3)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    blue = (b - r > 80) & (b - g > 30)  # the left limbs
    red = (r - b > 80) & (r - g > 80)  # the right limbs
    assert blue.sum() > 20 and red.sum() > 20
    # The dancer is drawn in the picture's upper part only above the floor: background dominates.
    assert np.mean(img.min(axis=-1) > 240) > 0.5


def test_video_input_errors(tmp_path, joints):
    path = tmp_path / "x.mp4"
    with pytest.raises(MotionFormatError, match=r"shape \(n>0, 24, 3\)"):
        render_video(path, joints=joints[:, :10], fps=FPS)
    bad = joints.copy()
    bad[3, 4, 1] = np.nan
    with pytest.raises(MotionFormatError, match="NaN"):
        render_video(path, joints=bad, fps=FPS)
    with pytest.raises(ConfigError, match="fps must be > 0"):
        render_video(path, joints=joints, fps=0)
    with pytest.raises(ConfigError, match="size must be two even ints"):
        render_video(path, joints=joints, fps=FPS, size=(161, 128))
    with pytest.raises(AudioError, match="missing.wav: audio file not found"):
        render_video(path, joints=joints, fps=FPS, audio_path=tmp_path / "missing.wav")
    with pytest.raises(ConfigError, match="audio_start"):
        render_video(path, joints=joints, fps=FPS, audio_start=-1.0)
    path.write_bytes(b"old")
    with pytest.raises(OutputExistsError, match="already exists"):
        render_video(path, joints=joints, fps=FPS)
    assert path.read_bytes() == b"old"
    not_audio = tmp_path / "not_audio.wav"
    not_audio.write_text("this is not audio")
    with pytest.raises(AudioError, match="ffmpeg could not encode"):
        render_video(tmp_path / "y.mp4", joints=joints[:3], fps=FPS, audio_path=not_audio, size=SIZE)
    assert not (tmp_path / "y.mp4").exists()


def test_the_camera_frames_a_standing_dancer_wherever_it_is_on_the_floor():
    """The rest pose standing 3 m from the origin: its feet on the lower edge's band, its head in
    the upper third, centred across (the camera follows the pelvis), left limbs blue on one side
    and right red on the other; and the frame is the same wherever the dancer stands."""
    from danceanyway.export.video import _StickFigure
    from danceanyway.skeleton import rest_positions

    rest = rest_positions()
    standing = rest - [0.0, rest[:, 1].min(), 0.0]
    scene = _StickFigure(size=(320, 240), title=None)
    frames = []
    for offset in ([0.0, 0.0, 0.0], [3.0, 0.0, -2.0]):
        joints = standing + offset
        frames.append(np.frombuffer(scene.frame(joints, joints[0, [0, 2]], 0.0), dtype=np.uint8).reshape(240, 320, 3))
    moved = np.abs(frames[0][:200].astype(int) - frames[1][:200].astype(int)).max(axis=-1)  # above the time
    assert np.mean(moved > 30) < 0.005  # the same picture, but for the rounding of a few edge pixels
    img = frames[0].astype(int)
    figure = (img.max(axis=-1) - img.min(axis=-1) > 60) | (img.max(axis=-1) < 100)  # coloured or dark: bones, head
    rows, cols = np.nonzero(figure[:220])
    assert 0.15 * 240 < rows.min() < 0.35 * 240  # the head
    assert rows.max() > 0.85 * 240  # the feet
    assert abs(np.median(cols) - 160) < 25
    blue = (img[..., 2] - img[..., 0] > 80)
    red = (img[..., 0] - img[..., 2] > 80)
    assert blue.sum() > 20 and red.sum() > 20
