"""Audio loading, motion-rate features and beat slots, checked against analytic answers."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from danceanyway.audio import (
    AudioFeatures,
    clip_beats,
    extract_features,
    grid_beats,
    load_audio,
    load_features,
    sample_at_frames,
)
from danceanyway.config import AudioConfig, ClipConfig
from danceanyway.errors import AudioError

from fixtures.audio import click_bursts

CFG = AudioConfig()
SR = CFG.sample_rate  # 15360
HOP = CFG.hop_length  # 1536
CLIP = ClipConfig()  # T = 70, T_S = 20, |B| = 20, |B_S| = 3


def tone(duration: float, *, sr: int = SR, freq: float = 440.0, amp: float = 0.3) -> np.ndarray:
    t = np.arange(int(round(duration * sr))) / sr
    return (amp * np.sin(2 * np.pi * freq * t)).astype(np.float32)


def dominant_frequency(y: np.ndarray, sr: int) -> float:
    spectrum = np.abs(np.fft.rfft(y * np.hanning(y.size)))
    return float(np.argmax(spectrum) * sr / y.size)


def ffmpeg_encode(src: Path, dst: Path, *args: str) -> Path:
    import imageio_ffmpeg

    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-nostdin", "-loglevel", "error", "-y", "-i", str(src), *args, str(dst)]
    subprocess.run(cmd, check=True, capture_output=True)
    return dst


# --------------------------------------------------------------------------------------------
# Beats and features


def test_click_track_at_120_bpm_has_a_beat_every_five_frames():
    feats = extract_features(click_bursts(10.0), config=CFG)
    beats = feats.beats
    assert beats.dtype == np.int64
    assert np.all(np.diff(beats) > 0)
    assert beats.size >= 15  # 20 clicks; the tracker may trim a weak first/last one
    assert abs(np.median(np.diff(beats)) - 5) <= 1
    # Clicks at 0.2 + 0.5 k s = frames 2 + 5 k at 10 fps.
    offset = (beats - 2) % 5
    dist = np.minimum(offset, 5 - offset)  # frames to the nearest click
    assert np.mean(dist <= 1) >= 0.9
    assert feats.tempo == pytest.approx(120.0, abs=6.0)


@pytest.mark.parametrize("amplitude", [0.0, 1e-6])
def test_silence_gives_no_beats_and_finite_features(amplitude):
    y = (amplitude * np.random.default_rng(0).standard_normal(3 * SR)).astype(np.float32)
    feats = extract_features(y, config=CFG)
    assert feats.beats.shape == (0,) and feats.beats.dtype == np.int64
    assert feats.tempo == 0.0
    for arr in (feats.mfcc, feats.chroma, feats.onset):
        assert arr.shape[0] == 30
        assert np.isfinite(arr).all()


@pytest.mark.parametrize("n", [HOP, HOP + 1, 2 * HOP - 1, 7 * HOP + 777])
def test_every_feature_has_exactly_n_over_hop_frames(n):
    y = click_bursts(n / SR + 1e-9)[:n]
    y = np.concatenate([y, np.zeros(n - y.size, np.float32)])
    feats = extract_features(y, config=CFG)
    T = n // HOP
    assert feats.n_frames == T
    assert feats.mfcc.shape == (T, 3 * CFG.n_mfcc) == (T, 60)
    assert feats.chroma.shape == (T, 12)
    assert feats.onset.shape == (T,)
    assert feats.mfcc.dtype == feats.chroma.dtype == feats.onset.dtype == np.float32
    assert feats.fps == 10 and feats.duration == pytest.approx(T / 10)
    assert np.all((feats.beats >= 0) & (feats.beats < T))


def test_mfcc_deltas_are_taken_along_time_not_coefficients():
    # Two partials with a whole number of cycles per hop: every interior frame is identical.
    y = tone(3.0, freq=220.0) + tone(3.0, freq=660.0, amp=0.2)
    mfcc = extract_features(y, config=CFG).mfcc[5:-5]
    static, delta, delta2 = mfcc[:, :20], mfcc[:, 20:40], mfcc[:, 40:]
    assert np.ptp(static, axis=0).max() < 1e-3  # constant over time ...
    assert static.std(axis=1).min() > 1.0  # ... while the coefficients differ
    assert np.abs(delta).max() < 1e-3 and np.abs(delta2).max() < 1e-3
    # The authors' bug (derivative across coefficients) would not vanish here.
    across = np.gradient(static, axis=1)
    assert np.abs(across).max() > 1.0


def test_mfcc_delta_of_an_exponential_ramp_is_its_slope_per_frame():
    # Amplitude rising 1 dB per frame raises every mel band by 1 dB per frame, so the 0th
    # (orthonormal DCT) coefficient rises by sqrt(n_mels) = sqrt(128) per frame; ΔΔ vanishes.
    n = 4 * SR
    rate = np.log(10 ** (1 / 20)) * CFG.fps  # 1 dB per 1/fps seconds, in nepers per second
    envelope = np.exp(rate * np.arange(n) / SR)
    y = (0.01 * np.random.default_rng(1).standard_normal(n) * envelope).astype(np.float32)
    mfcc = extract_features(y, config=CFG).mfcc[5:-5]
    slope = np.sqrt(128.0)
    assert np.mean(mfcc[:, 20]) == pytest.approx(slope, rel=0.05)
    assert np.all(np.abs(mfcc[:, 20] - slope) < 0.15 * slope)
    assert abs(np.mean(mfcc[:, 40])) < 0.05 * slope


def test_extract_features_rejects_bad_signals():
    with pytest.raises(AudioError, match=r"too short: 1535 samples, fewer than one hop \(1536"):
        extract_features(np.zeros(HOP - 1, np.float32), config=CFG)
    with pytest.raises(AudioError, match=r"must be 1-D mono \(n,\), got shape \(2, 4000\)"):
        extract_features(np.zeros((2, 4000), np.float32), config=CFG)
    y = np.zeros(2 * HOP, np.float32)
    y[10] = np.nan
    with pytest.raises(AudioError, match="contains 1 non-finite"):
        extract_features(y, config=CFG)
    with pytest.raises(AudioError, match="must be real-valued, got dtype complex"):
        extract_features(np.zeros(2 * HOP, np.complex64), config=CFG)


def test_frame_count_mismatch_names_both_counts(monkeypatch):
    """librosa's frame counts are fitted to n // hop: cropped, edge-padded, or refused when off by
    more than a couple of frames (librosa's own functions are stood in for to make them so)."""
    import librosa

    def onsets(n):
        return lambda **kw: np.arange(float(n))

    silence = np.zeros(12 * HOP, np.float32)  # 12 frames; silence: the beat tracker never runs
    monkeypatch.setattr(librosa.onset, "onset_strength", onsets(13))
    np.testing.assert_array_equal(extract_features(silence, config=CFG).onset, np.arange(12))
    monkeypatch.setattr(librosa.onset, "onset_strength", onsets(11))
    np.testing.assert_array_equal(extract_features(silence, config=CFG).onset, [*range(11), 10])
    monkeypatch.setattr(librosa.feature, "chroma_cens", lambda **kw: np.zeros((12, 9)))
    with pytest.raises(AudioError, match="chroma has 9 frames but the signal has 12 frames"):
        extract_features(silence, config=CFG)
    with pytest.raises(AudioError, match=r"AudioFeatures.onset has 3 frames, expected n_frames = 4"):
        AudioFeatures(mfcc=np.zeros((4, 60)), chroma=np.zeros((4, 12)), onset=np.zeros(3),
                      beats=np.zeros(0, np.int64), tempo=0.0, fps=10, n_frames=4)


# --------------------------------------------------------------------------------------------
# Loading


def test_stereo_is_the_mean_of_its_channels(tmp_path):
    left, right = tone(1.0, freq=440.0), tone(1.0, freq=660.0, amp=0.1)
    sf.write(tmp_path / "st.wav", np.stack([left, right], axis=1), SR, subtype="FLOAT")
    sf.write(tmp_path / "mono.wav", left, SR, subtype="FLOAT")
    y = load_audio(tmp_path / "st.wav", sample_rate=SR)
    assert y.dtype == np.float32 and y.shape == (SR,)
    np.testing.assert_allclose(y, (left + right) / 2, atol=1e-7)
    np.testing.assert_allclose(load_audio(tmp_path / "mono.wav", sample_rate=SR), left, atol=1e-7)


def test_any_sample_rate_gives_the_same_frames(tmp_path):
    sf.write(tmp_path / "a44.wav", click_bursts(3.0, sr=44100), 44100, subtype="FLOAT")
    sf.write(tmp_path / "a15.wav", click_bursts(3.0, sr=SR), SR, subtype="FLOAT")
    f44 = load_features(tmp_path / "a44.wav", config=CFG)
    f15 = load_features(tmp_path / "a15.wav", config=CFG)
    assert f44.n_frames == f15.n_frames == 30
    assert np.corrcoef(f44.onset, f15.onset)[0, 1] > 0.95
    y44 = load_audio(tmp_path / "a44.wav", sample_rate=SR)
    assert y44.shape == (3 * SR,)


@pytest.mark.parametrize("ext, args", [
    ("flac", ()),
    ("ogg", ("-c:a", "libvorbis")),
    ("mp3", ("-c:a", "libmp3lame", "-b:a", "128k")),  # soundfile (libsndfile >= 1.1)
    ("m4a", ("-c:a", "aac", "-b:a", "128k")),  # not soundfile: the ffmpeg fallback
])
def test_compressed_formats_decode_to_the_same_tone(tmp_path, ext, args):
    src = tmp_path / "src.wav"
    sf.write(src, np.stack([tone(2.0, sr=44100)] * 2, axis=1), 44100, subtype="PCM_16")
    dst = ffmpeg_encode(src, tmp_path / f"tone.{ext}", *args)
    y = load_audio(dst, sample_rate=SR)
    assert y.dtype == np.float32 and y.ndim == 1
    assert abs(y.size - 2 * SR) < 0.1 * SR  # codec padding only
    assert dominant_frequency(y, SR) == pytest.approx(440.0, abs=2.0)
    assert np.sqrt(np.mean(y[SR // 4 : -SR // 4] ** 2)) == pytest.approx(0.3 / np.sqrt(2), rel=0.05)


def test_load_audio_errors_name_the_file(tmp_path):
    with pytest.raises(AudioError, match=r"nope\.wav: audio file not found"):
        load_audio(tmp_path / "nope.wav", sample_rate=SR)
    with pytest.raises(AudioError, match="not a file"):
        load_audio(tmp_path, sample_rate=SR)
    text = tmp_path / "notes.wav"
    text.write_text("this is not audio\n")
    with pytest.raises(AudioError, match=r"notes\.wav: not a readable audio file \(soundfile: .+; ffmpeg: .+\)$"):
        load_audio(text, sample_rate=SR)
    (tmp_path / "zero.wav").write_bytes(b"")
    with pytest.raises(AudioError, match=r"zero\.wav: not a readable audio file"):
        load_audio(tmp_path / "zero.wav", sample_rate=SR)
    sf.write(tmp_path / "empty.wav", np.zeros((0, 1), np.float32), SR)
    with pytest.raises(AudioError, match=r"empty\.wav: audio file contains no samples"):
        load_audio(tmp_path / "empty.wav", sample_rate=SR)
    y = tone(0.5)
    y[100:103] = [np.nan, np.inf, -np.inf]
    sf.write(tmp_path / "nan.wav", y, SR, subtype="FLOAT")
    with pytest.raises(AudioError, match=r"nan\.wav: audio contains 3 non-finite"):
        load_audio(tmp_path / "nan.wav", sample_rate=SR)
    with pytest.raises(AudioError, match="sample_rate must be a positive int, got 0"):
        load_audio(tmp_path / "nan.wav", sample_rate=0)
    # One line naming the file once, so the CLI can print it as is.
    with pytest.raises(AudioError) as info:
        load_audio(text, sample_rate=SR)
    assert "\n" not in str(info.value) and str(info.value).count("notes.wav") == 1


def test_load_features_span_equals_features_of_the_cut(tmp_path):
    y = click_bursts(4.0)
    sf.write(tmp_path / "c.wav", y, SR, subtype="FLOAT")
    part = load_features(tmp_path / "c.wav", config=CFG, start=1.0, end=3.0)
    ref = extract_features(y[SR : 3 * SR], config=CFG)
    assert part.n_frames == 20
    np.testing.assert_allclose(part.mfcc, ref.mfcc, atol=1e-4)
    np.testing.assert_array_equal(part.beats, ref.beats)
    assert load_features(tmp_path / "c.wav", config=CFG, start=2.5).n_frames == 15
    assert load_features(tmp_path / "c.wav", config=CFG, end=1.0).n_frames == 10


def test_load_features_errors(tmp_path):
    sf.write(tmp_path / "c.wav", click_bursts(2.0), SR, subtype="FLOAT")
    path = tmp_path / "c.wav"
    for start, end in [(-1.0, 1.0), (1.0, 1.0), (1.5, 0.5), (0.0, 2.5)]:
        with pytest.raises(AudioError, match=r"c\.wav: start=.* s, end=.* s do not select a part of the "
                                             r"song; expected 0 <= start < end <= 2\.000 s"):
            load_features(path, config=CFG, start=start, end=end)
    with pytest.raises(AudioError, match=r"c\.wav: start must be a number of seconds, got '1'"):
        load_features(path, config=CFG, start="1")
    with pytest.raises(AudioError, match=r"c\.wav: end must be finite, got nan"):
        load_features(path, config=CFG, end=float("nan"))
    with pytest.raises(AudioError, match=r"c\.wav: audio span \[1\.95, 2\) s is too short: 768 samples"):
        load_features(path, config=CFG, start=1.95)
    sf.write(tmp_path / "short.wav", np.zeros(HOP // 2, np.float32), SR)
    with pytest.raises(AudioError, match=r"short\.wav: audio span .* too short: 768 samples, fewer than one hop"):
        load_features(tmp_path / "short.wav", config=CFG)


# --------------------------------------------------------------------------------------------
# Beat slots


def _slots(out, mask_key="beat_mask"):
    return out["beat_frames"][out[mask_key]].tolist()


def test_clip_beats_keeps_the_last_seed_beats_and_the_following_ones():
    beats = np.arange(2, 200, 5)  # 2, 7, 12, 17 | 22 ... 67 in the first window
    out = clip_beats(beats, start=0, clip=CLIP)
    assert out["beat_frames"].dtype == np.int64 and out["beat_frames"].shape == (20,)
    assert out["beat_mask"].dtype == np.bool_ and out["seed_beat_mask"].dtype == np.bool_
    np.testing.assert_array_equal(out["beat_frames"][:3], [7, 12, 17])  # 2 is not among the last 3
    assert out["seed_beat_mask"].tolist() == [True] * 3 + [False] * 17
    np.testing.assert_array_equal(out["beat_frames"][3:13], np.arange(22, 70, 5))
    assert out["beat_mask"].tolist() == [True] * 13 + [False] * 7
    np.testing.assert_array_equal(out["beat_frames"][13:], 0)


def test_clip_beats_relative_to_start_with_window_edges():
    # Window [100, 170): 99 is before it, 170 after it, 120 is the first non-seed frame.
    beats = np.array([99, 100, 119, 120, 169, 170])
    out = clip_beats(beats, start=100, clip=CLIP)
    np.testing.assert_array_equal(out["beat_frames"][:5], [0, 19, 0, 20, 69])
    assert out["beat_mask"][:5].tolist() == [True, True, False, True, True]
    assert out["seed_beat_mask"][:5].tolist() == [True, True, False, False, False]
    assert out["beat_mask"].sum() == 4


def test_clip_beats_fewer_seed_beats_are_masked():
    out = clip_beats(np.array([15, 30, 45]), start=0, clip=CLIP)
    assert out["beat_frames"][:5].tolist() == [15, 0, 0, 30, 45]
    assert out["beat_mask"][:5].tolist() == [True, False, False, True, True]
    assert _slots(out, "seed_beat_mask") == [15]
    none = clip_beats(np.array([], dtype=np.int64), start=0, clip=CLIP)
    assert not none["beat_mask"].any() and not none["seed_beat_mask"].any()
    assert not none["beat_frames"].any()


def test_clip_beats_overflow_drops_the_latest_and_ignores_order_and_duplicates():
    beats = np.arange(0, 100)[::-1].copy()
    beats = np.concatenate([beats, beats[:10]])
    out = clip_beats(beats, start=10, clip=CLIP)
    assert out["beat_frames"].tolist() == [17, 18, 19] + list(range(20, 37))
    assert out["beat_mask"].all()
    assert np.all(out["seed_beat_mask"] <= out["beat_mask"])


def test_clip_beats_errors():
    with pytest.raises(AudioError, match="start must be a non-negative int frame, got -1"):
        clip_beats(np.array([1, 2]), start=-1, clip=CLIP)
    with pytest.raises(AudioError, match="start must be a non-negative int frame, got 2.0"):
        clip_beats(np.array([1, 2]), start=2.0, clip=CLIP)
    with pytest.raises(AudioError, match="beats must hold integer frame indices, got dtype float64"):
        clip_beats(np.array([1.0, 2.0]), start=0, clip=CLIP)
    with pytest.raises(AudioError, match=r"beats must be a 1-D array of frame indices, got shape \(2, 1\)"):
        clip_beats(np.array([[1], [2]]), start=0, clip=CLIP)


def test_sample_at_frames_picks_rows():
    feats = np.arange(12 * 3, dtype=np.float32).reshape(12, 3)
    out = sample_at_frames(feats, np.array([0, 5, 11, 0]))
    np.testing.assert_array_equal(out, feats[[0, 5, 11, 0]])
    bones = np.random.default_rng(0).standard_normal((12, 23, 3))
    assert sample_at_frames(bones, np.array([3, 4])).shape == (2, 23, 3)
    with pytest.raises(AudioError, match=r"frames must lie in \[0, 12\), got \[0, 12\]"):
        sample_at_frames(feats, np.array([0, 12]))
    with pytest.raises(AudioError, match="frames must hold integer frame indices"):
        sample_at_frames(feats, np.array([0.5]))
    with pytest.raises(AudioError, match="features must have a frame axis"):
        sample_at_frames(np.float32(1.0), np.array([0]))


def test_grid_beats_is_the_rounded_tempo_grid():
    np.testing.assert_array_equal(grid_beats(50, fps=10), np.arange(0, 50, 5))
    assert grid_beats(50, fps=10).dtype == np.int64
    # 90 BPM at 10 fps: a beat every 6.67 frames, rounded.
    assert grid_beats(50, fps=10, bpm=90.0).tolist() == [0, 7, 13, 20, 27, 33, 40, 47]
    assert grid_beats(0, fps=10).size == 0
    # Faster than one beat per frame: one beat per frame, never duplicates.
    np.testing.assert_array_equal(grid_beats(8, fps=10, bpm=1200.0), np.arange(8))
    with pytest.raises(AudioError, match="n_frames must be a non-negative int, got -1"):
        grid_beats(-1, fps=10)
    with pytest.raises(AudioError, match="bpm must be a positive finite number, got 0"):
        grid_beats(10, fps=10, bpm=0)
    with pytest.raises(AudioError, match="fps must be a positive finite number, got inf"):
        grid_beats(10, fps=float("inf"))


def test_song_span_allows_half_a_sample_past_the_end():
    from danceanyway.audio import song_span

    assert song_span(100, 10, start=None, end=None, path="s.wav") == (0, 100)
    assert song_span(100, 10, start=2.0, end=10.04, path="s.wav") == (20, 100)
    with pytest.raises(AudioError, match=r"s\.wav: start=0 s, end=10\.06 s do not select"):
        song_span(100, 10, start=0.0, end=10.06, path="s.wav")


@pytest.mark.parametrize("name", ["text.mp3", "text.wav", "text.flac"])
def test_a_file_that_is_not_audio_is_not_called_missing(tmp_path, name):
    """libsndfile says "File does not exist" of a file it cannot parse: the line must not."""
    from danceanyway.audio import load_audio

    path = tmp_path / name
    path.write_text("hello, not audio")
    with pytest.raises(AudioError, match=rf"{name}: not a readable audio file \(soundfile: "
                                         r"(not a format it reads|Format not recognised)") as err:
        load_audio(path, sample_rate=SR)
    assert "does not exist" not in str(err.value)


@pytest.mark.parametrize("peak", [1e4, 1e30, 3e38])
def test_float_samples_far_beyond_full_scale_are_one_line(tmp_path, peak):
    from danceanyway.audio import load_audio

    y = np.sin(np.linspace(0, 200, SR)).astype(np.float32) * np.float32(peak)
    sf.write(tmp_path / "loud.wav", y, SR, subtype="FLOAT")
    with pytest.raises(AudioError, match=r"loud.wav: samples reach .*far beyond full scale"):
        load_audio(tmp_path / "loud.wav", sample_rate=SR)


def test_float_samples_a_little_over_full_scale_are_read(tmp_path):
    from danceanyway.audio import load_audio

    y = np.sin(np.linspace(0, 200, SR)).astype(np.float32) * 1.5
    sf.write(tmp_path / "hot.wav", y, SR, subtype="FLOAT")
    assert np.abs(load_audio(tmp_path / "hot.wav", sample_rate=SR)).max() == pytest.approx(1.5, rel=1e-3)


@pytest.mark.parametrize("rate, samples", [(1, 12), (100, 3000), (3999, 8000)])
def test_audio_sampled_too_slowly_for_music_is_one_line(tmp_path, rate, samples):
    """Issue 20: a 1 Hz wav of 12 samples was danced with 15 "beats" and no warning."""
    from danceanyway.audio import load_audio

    sf.write(tmp_path / "slow.wav", np.sin(np.arange(samples)).astype(np.float32) * 0.5, rate)
    with pytest.raises(AudioError, match=rf"slow.wav: sampled at {rate} Hz; music needs at least 4000 Hz"):
        load_audio(tmp_path / "slow.wav", sample_rate=SR)


def test_telephone_audio_is_read(tmp_path):
    from danceanyway.audio import load_audio

    sf.write(tmp_path / "phone.wav", np.sin(np.arange(8000)).astype(np.float32) * 0.5, 8000)
    assert len(load_audio(tmp_path / "phone.wav", sample_rate=SR)) == SR


@pytest.mark.parametrize("suffix", [".mp4", ".mkv", ".mov"])
def test_a_video_without_sound_says_so(tmp_path, suffix):
    """Issue 20: an mp4 without audio printed ffmpeg's "Error opening output files"."""
    import imageio_ffmpeg

    from danceanyway.audio import load_audio

    video = tmp_path / f"silent{suffix}"
    subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error", "-f", "lavfi", "-i",
                    "color=c=black:s=32x32:d=1", "-c:v", "mpeg4", str(video)], check=True)
    with pytest.raises(AudioError, match=rf"silent{suffix}: the file has no audio stream \(a video without sound\?\)"):
        load_audio(video, sample_rate=SR)


def test_features_of_a_long_song_are_computed_in_chunks_with_the_same_frames(monkeypatch):
    """Issue 20: a 2-hour song needed 7.5 GB; the frame-local features now go chunk by chunk
    (with context each side), and give the frames of the one-piece computation."""
    import librosa

    import danceanyway.audio as audio

    sr, hop = CFG.sample_rate, CFG.hop_length
    y = click_bursts(30.0, sr=sr).astype(np.float32) + 0.05 * np.random.default_rng(0).normal(size=30 * sr).astype(np.float32)
    features = {
        "mel": lambda part: librosa.power_to_db(librosa.feature.melspectrogram(y=part, sr=sr, hop_length=hop), top_db=None),
        "chroma": lambda part: librosa.feature.chroma_cens(y=part, sr=sr, hop_length=hop, tuning=0.1),
        "onset": lambda part: librosa.onset.onset_strength(y=part, sr=sr, hop_length=hop)[None],
    }
    whole = {name: fn(y) for name, fn in features.items()}
    whole_features = audio.extract_features(y, config=CFG)
    monkeypatch.setattr(audio, "CHUNK_FRAMES", 60)
    monkeypatch.setattr(audio, "MARGIN_FRAMES", 60)
    assert len(audio._chunk_starts(y, hop)) == 6
    for name, fn in features.items():
        chunked = audio._by_chunks(y, hop, fn)
        assert chunked.shape == whole[name].shape and np.abs(chunked - whole[name]).max() < 1e-5, name
    chunked_features = audio.extract_features(y, config=CFG)
    assert np.abs(chunked_features.mfcc - whole_features.mfcc).max() < 1e-3
    assert np.abs(chunked_features.onset - whole_features.onset).max() < 1e-5
    assert np.array_equal(chunked_features.beats, whole_features.beats)
    # The CQT tuning is the median of the chunks' estimates: close to the whole song's.
    assert np.abs(chunked_features.chroma - whole_features.chroma).mean() < 0.02
