"""Metrics: analytic oracles, an independent per-frame loop implementation, stored numbers."""

from __future__ import annotations

import pickle
import sys

import numpy as np
import pytest
import soundfile as sf

from danceanyway.errors import AudioError, ConfigError, DatasetError, MotionFormatError
from danceanyway.metrics import (
    beat_alignment_score,
    diversity,
    evaluate_folders,
    fid,
    find_music,
    geometric_features,
    geometric_frame_features,
    kinetic_features,
    motion_beats,
    music_beats_from_audio,
    normalize,
    pfc,
    plot_beat_alignment,
    protocol_features,
    root_zeroed,
)
from danceanyway.metrics.evaluate import list_motion_files, markdown_table
from danceanyway.metrics.pfc import to_pfc_rate
from danceanyway.skeleton import (
    HIP_WIDTH, HUMERUS_LENGTH, JOINT_INDEX, SHOULDER_WIDTH, SMPL_J0,
)

from fixtures.audio import noise_clicks
from fixtures.motion import random_walk, rest_pose, still


# ----------------------------------------------------------------------------- naive loops
# Deliberately naive per-frame versions written from REFERENCE §4, one joint and one frame at
# a time, to check the vectorised code independently.


def naive_kinetic(p: np.ndarray, dt: float, corrected: bool = False) -> np.ndarray:
    n = len(p)
    out = []
    for j in range(p.shape[1]):
        h = v = e = 0.0
        for i in range(1, n):
            s = np.zeros(3)
            c = 0
            for k in range(i - 2, i + 3):
                if k - 1 < 0 or k >= n:
                    continue
                s += p[k, j] - p[k - 1, j]
                c += 1
            vel = s / (c * dt)
            h += vel[0] ** 2 + vel[2] ** 2
            v += vel[1] ** 2
            a = np.zeros(3)
            c = 0
            for k in range(i - 2, i + 3):
                if k - 1 < 0 or k + 1 >= n:
                    continue
                v2 = (p[k + 1, j] - p[k, j]) / dt
                v1 = (p[k, j] - p[k - 1, j]) / dt if corrected else p[k, j] - p[k - 1, j] / dt
                a += (v2 - v1) / dt
                c += 1
            e += np.linalg.norm(a / c)
        out += [h / (n - 1), v / (n - 1), e / (n - 1)]
    return np.array(out)


def naive_geometric(positions: np.ndarray) -> np.ndarray:
    names = {"root": 0, "lhip": 1, "rhip": 2, "belly": 3, "lknee": 4, "rknee": 5, "lankle": 7,
             "rankle": 8, "chest": 9, "ltoes": 10, "rtoes": 11, "neck": 12, "lshoulder": 16,
             "rshoulder": 17, "lelbow": 18, "relbow": 19, "lwrist": 20, "rwrist": 21}
    hl, sw, hw = HUMERUS_LENGTH, SHOULDER_WIDTH, HIP_WIDTH
    dt = 1 / 120.0
    rows = []
    for t in range(1, len(positions)):
        frame, prev = positions[t], positions[t - 1]

        def P(name):
            if name == "zero":
                return np.zeros(3)
            if name == "y_unit":
                return np.array([0.0, 1.0, 0.0])
            if name == "minus_y_unit":
                return np.array([0.0, -1.0, 0.0])
            if name == "y_min":
                return np.array([0.0, min(frame[:, 1]), 0.0])
            return frame[names[name]]

        def Q(name):
            return prev[names[name]]

        def plane(a, b, c, p, th):
            normal = np.cross(P(c) - P(a), P(b) - P(a))
            return np.dot(normal, P(p) - P(a)) / np.linalg.norm(normal) > th

        def nplane(n1, n2, a, p, th):
            normal = P(n2) - P(n1)
            return np.dot(normal, P(p) - P(a)) / np.linalg.norm(normal) > th

        def angle(j1, j2, k1, k2, rng):
            u, w = P(j2) - P(j1), P(k2) - P(k1)
            deg = np.degrees(np.arccos(np.dot(u, w) / (np.linalg.norm(u) * np.linalg.norm(w))))
            return rng[0] < deg < rng[1]

        def move(j1, j2, j3, j4, th):
            vel = (P(j3) - P(j1)) - (Q(j3) - Q(j1))
            d = P(j2) - P(j1)
            return np.dot(vel, d) / np.linalg.norm(d) / dt > th

        def nmove(j1, j2, j3, j4, th):
            vel = (P(j4) - P(j1)) - (Q(j4) - Q(j1))
            d = np.cross(P(j3) - P(j1), P(j2) - P(j1))
            return np.dot(vel, d) / np.linalg.norm(d) / dt > th

        def fast(j, th):
            return np.linalg.norm(P(j) - Q(j)) / dt > th

        rows.append([
            nmove("neck", "rhip", "lhip", "rwrist", 1.8 * hl), nmove("neck", "lhip", "rhip", "lwrist", 1.8 * hl),
            nplane("chest", "neck", "neck", "rwrist", 0.2 * hl), nplane("chest", "neck", "neck", "lwrist", 0.2 * hl),
            move("belly", "chest", "chest", "rwrist", 1.8 * hl), move("belly", "chest", "chest", "lwrist", 1.8 * hl),
            angle("relbow", "rshoulder", "relbow", "rwrist", (0, 110)),
            angle("lelbow", "lshoulder", "lelbow", "lwrist", (0, 110)),
            nplane("lshoulder", "rshoulder", "lwrist", "rwrist", 2.5 * sw),
            move("lwrist", "rwrist", "rwrist", "lwrist", 1.4 * hl),
            move("rwrist", "root", "lwrist", "root", 1.4 * hl), move("lwrist", "root", "rwrist", "root", 1.4 * hl),
            fast("rwrist", 2.5 * hl), fast("lwrist", 2.5 * hl),
            plane("root", "lhip", "ltoes", "rankle", 0.38 * hl), plane("root", "rhip", "rtoes", "lankle", 0.38 * hl),
            nplane("zero", "y_unit", "y_min", "rankle", 1.2 * hl), nplane("zero", "y_unit", "y_min", "lankle", 1.2 * hl),
            nplane("lhip", "rhip", "lankle", "rankle", 2.1 * hw),
            angle("rknee", "rhip", "rknee", "rankle", (0, 110)), angle("lknee", "lhip", "lknee", "lankle", (0, 110)),
            fast("rankle", 2.5 * hl), fast("lankle", 2.5 * hl),
            angle("neck", "root", "rshoulder", "relbow", (25, 180)), angle("neck", "root", "lshoulder", "lelbow", (25, 180)),
            angle("neck", "root", "rhip", "rknee", (50, 180)), angle("neck", "root", "lhip", "lknee", (50, 180)),
            plane("rankle", "neck", "lankle", "root", 0.5 * hl),
            angle("neck", "root", "zero", "y_unit", (70, 110)),
            nplane("zero", "minus_y_unit", "y_min", "rwrist", -1.2 * hl),
            nplane("zero", "minus_y_unit", "y_min", "lwrist", -1.2 * hl),
            fast("root", 2.3 * hl),
        ])
    return np.array(rows, dtype=np.float64).mean(axis=0)


def naive_pfc(p: np.ndarray) -> float:
    p = p[::2]
    score = 0.0
    root_a = []
    for t in range(1, len(p) - 1):
        a = ((p[t + 1, 0] - p[t, 0]) - (p[t, 0] - p[t - 1, 0])) * 30 * 30
        a[1] = max(a[1], 0.0)
        root_a.append(np.linalg.norm(a))
    peak = max(root_a)
    for t in range(1, len(p) - 1):
        sp = [np.hypot(*(p[t + 1, j] - p[t, j])[[0, 2]]) for j in (7, 10, 8, 11)]
        score += min(sp[0], sp[1]) * min(sp[2], sp[3]) * root_a[t - 1] / peak
    return score / (len(p) - 2) * 10000


# ----------------------------------------------------------------------------- kinetic


def test_kinetic_hand_computed_tiny_case():
    # x = 0, 1, 3, 6, 10, 15 at 2 fps (dt = 0.5): one-step differences 1..5; windowed means
    # 2, 2.5, 3, 3.5, 4 -> v = 2 x that -> mean v^2 = 4 * 9.5 = 38.
    # corrected a_k = 2 * (d[k+1] - d[k]) / 0.5 = 4 everywhere.
    # quirk v1 = p[k] - 2 p[k-1] -> a_1..a_4 = 6, 10, 16, 24; windowed means 32/3, 14, 14,
    # 50/3, 20 -> mean 226/15.
    p = np.zeros((6, 1, 3))
    p[:, 0, 0] = [0, 1, 3, 6, 10, 15]
    np.testing.assert_allclose(kinetic_features(p, fps=2), [38.0, 0.0, 226 / 15], rtol=1e-12)
    np.testing.assert_allclose(kinetic_features(p, fps=2, corrected=True), [38.0, 0.0, 4.0], rtol=1e-12)


def test_kinetic_static_skeleton():
    k = kinetic_features(still(), fps=60)
    assert k.shape == (72,)
    np.testing.assert_array_equal(k.reshape(24, 3)[:, :2], 0.0)
    np.testing.assert_allclose(kinetic_features(still(), corrected=True), 0.0, atol=1e-12)
    # the reference's precedence slip: v1 = p - p/dt = -59 p, v2 = 0 -> |a| = 59 * 60 |p|
    p0 = still()[0]
    np.testing.assert_allclose(kinetic_features(still()).reshape(24, 3)[:, 2],
                               59 * 60 * np.linalg.norm(p0, axis=1), rtol=1e-12)


def test_kinetic_constant_velocity():
    v = np.array([0.3, -0.2, 0.4])  # m/s
    t = np.arange(50) / 60.0
    p = rest_pose()[None] + t[:, None, None] * v
    k = kinetic_features(p, fps=60, corrected=True).reshape(24, 3)
    np.testing.assert_allclose(k[:, 0], v[0] ** 2 + v[2] ** 2, rtol=1e-9)
    np.testing.assert_allclose(k[:, 1], v[1] ** 2, rtol=1e-9)
    np.testing.assert_allclose(k[:, 2], 0.0, atol=1e-6)
    # z-up: the vertical axis is z, horizontal x and y
    kz = kinetic_features(p, fps=60, up="z").reshape(24, 3)
    np.testing.assert_allclose(kz[:, 1], v[2] ** 2, rtol=1e-9)


def test_kinetic_matches_naive_loop():
    p = root_zeroed(random_walk(25, seed=1))
    np.testing.assert_allclose(kinetic_features(p), naive_kinetic(p, 1 / 60), rtol=1e-10)
    np.testing.assert_allclose(kinetic_features(p, corrected=True),
                               naive_kinetic(p, 1 / 60, corrected=True), rtol=1e-10, atol=1e-12)


# ----------------------------------------------------------------------------- geometric


def test_geometric_matches_naive_loop():
    for seed in (2, 3):
        p = random_walk(40, seed=seed, step=0.02)
        np.testing.assert_array_equal(geometric_features(p), naive_geometric(p))


def test_geometric_elbow_angle_straight_and_bent():
    tpose = still(3)
    f = geometric_frame_features(tpose)
    assert f.shape == (2, 32)
    assert not f[:, 6].any() and not f[:, 7].any()  # T-pose arms straight: angle ~175 deg
    bent = tpose.copy()
    re, rw = JOINT_INDEX["right_elbow"], JOINT_INDEX["right_wrist"]
    bent[:, rw] = bent[:, re] + np.array([0.0, 0.25, 0.0])  # forearm up: 90 deg at the elbow
    f = geometric_frame_features(bent)
    assert f[:, 6].all() and not f[:, 7].any()


def test_geometric_still_upright_body():
    g = geometric_features(still())
    for i in (0, 1, 4, 5, 9, 10, 11, 12, 13, 21, 22, 31):  # every velocity feature
        assert g[i] == 0.0, i
    assert g[28] == 0.0  # upright spine: 180 deg from y_unit, outside (70, 110)
    lying = still() @ np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], dtype=float).T  # 90 deg about x
    assert geometric_features(lying)[28] == 1.0


def test_geometric_fast_uses_dt_120_at_any_fps():
    p = still(4)
    p[:, 0, 0] += np.arange(4) * 0.006  # 0.006 m/frame * 120 = 0.72 m/s > 2.3 hl = 0.59
    assert geometric_features(p, fps=60)[31] == 1.0
    assert geometric_features(p, fps=30)[31] == 1.0
    p[:, 0, 0] = np.arange(4) * 0.004  # 0.48 m/s < 0.59
    assert geometric_features(p)[31] == 0.0


# ----------------------------------------------------------------------------- stored numbers
# Computed with this implementation after the naive-loop tests above agreed with it.


def test_stored_kinetic_and_geometric_numbers():
    p = root_zeroed(random_walk(30, seed=0, step=0.02))
    k = kinetic_features(p)
    np.testing.assert_allclose(k[:6], STORED_KINETIC, rtol=1e-9)
    np.testing.assert_allclose(geometric_features(p)[:8], STORED_GEOMETRIC, atol=1e-12)


STORED_KINETIC = [0.5594563820314719, 0.31791311483762363, 230.10330237621932,
                  0.3984485731808739, 0.5164444143673752, 553.805079680642]
STORED_GEOMETRIC = [v / 29 for v in (13, 10, 14, 6, 17, 17, 18, 7)]  # 29 evaluated frames


# ----------------------------------------------------------------------------- stats


def test_fid_and_diversity_oracles():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(30, 5))
    assert abs(fid(x, x)) < 1e-6
    assert diversity(np.repeat(x[:1], 4, axis=0)) == 0.0
    # two points at distance 5, plus the pair mean over 3 collinear points 0, 3, 4
    assert diversity(np.array([[0.0, 0.0], [3.0, 4.0]])) == pytest.approx(5.0)
    assert diversity(np.array([[0.0], [3.0], [4.0]])) == pytest.approx((3 + 4 + 1) / 3)
    # shifted copy: FID = |shift|^2 (same covariance)
    shift = np.array([1.0, 2.0, 0.0, 0.0, -2.0])
    assert fid(x, x + shift) == pytest.approx(9.0, rel=1e-6)
    # rank-deficient covariances (more channels than samples) still give a finite number
    y = rng.normal(size=(4, 10))
    assert np.isfinite(fid(y, y[::-1] * 2.0))


def test_fid_matches_closed_form_for_diagonal_gaussians():
    # diagonal covariances: FID = |dmu|^2 + sum (s1 + s2 - 2 sqrt(s1 s2))
    a = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 2.0], [0.0, -2.0]])
    b = a * np.array([3.0, 0.5]) + 1.0
    s1 = np.var(a, axis=0, ddof=1)
    s2 = np.var(b, axis=0, ddof=1)
    expected = 2.0 + np.sum(s1 + s2 - 2 * np.sqrt(s1 * s2))
    assert fid(a, b) == pytest.approx(expected, rel=1e-9)


def test_normalize_uses_gt_statistics_only():
    gt = np.array([[0.0, 10.0], [2.0, 10.0]])
    pred = np.array([[4.0, 11.0]])
    g, p = normalize(gt, pred)
    np.testing.assert_allclose(g, [[-1.0, 0.0], [1.0, 0.0]], atol=1e-9)
    np.testing.assert_allclose(p, [[3.0, 1.0 / 1e-10]], rtol=1e-9)


def test_stats_errors():
    with pytest.raises(MotionFormatError, match=r"gt: feature set has shape \(3,\), expected \(n, c\)"):
        normalize(np.zeros(3), np.zeros((1, 3)))
    with pytest.raises(MotionFormatError, match="pred_features: feature sets have 3 and 4 channels"):
        fid(np.zeros((3, 3)), np.zeros((3, 4)))
    with pytest.raises(MotionFormatError, match="features: feature set has 1 rows, expected at least 2"):
        diversity(np.zeros((1, 3)))
    with pytest.raises(MotionFormatError, match="gt_features: feature set contains NaN"):
        fid(np.full((3, 2), np.nan), np.zeros((3, 2)))


# ----------------------------------------------------------------------------- beats


def bouncing(n: int, beats: np.ndarray, period: int = 40) -> np.ndarray:
    """A body bobbing vertically whose speed is zero exactly at ``beats[0] + k * period / 2``.

    y[t] = A cos(2 pi (t - b - 1/2) / P) -> y[t+1] - y[t] ∝ sin(2 pi (t - b) / P), zero and
    symmetric at t = b, so the smoothed speed has its strict minima there.
    """
    t = np.arange(n)
    y = 0.1 * np.cos(2 * np.pi * (t - beats[0] - 0.5) / period)
    p = still(n)
    p[..., 1] += y[:, None]
    return p


def test_bas_is_one_on_the_beat_and_decays_off_it():
    beats = np.arange(40, 200, 20)
    p = bouncing(241, beats)
    assert set(beats) <= set(motion_beats(p).tolist())
    assert beat_alignment_score(p, beats) == pytest.approx(1.0)
    assert beat_alignment_score(p, beats + 2) == pytest.approx(np.exp(-4 / 18))
    # beats beyond the motion (frame >= T-1) are ignored
    assert beat_alignment_score(p, np.append(beats, [240, 500])) == pytest.approx(1.0)
    assert np.isnan(beat_alignment_score(p, np.array([300])))
    # a steadily accelerating motion has no velocity minimum at all
    ramp = still(50) + 0.5 * (np.arange(50) ** 2)[:, None, None] * np.array([0.001, 0.0, 0.0])
    assert motion_beats(ramp).size == 0
    assert beat_alignment_score(ramp, np.array([10, 20])) == 0.0


def test_bas_scales_with_fps():
    beats60 = np.arange(40, 200, 20)
    p60 = bouncing(241, beats60)
    p30 = p60[::2]
    assert beat_alignment_score(p30, beats60 // 2, fps=30) == pytest.approx(1.0)


def test_beat_input_errors():
    with pytest.raises(MotionFormatError, match=r"music_beats: shape \(2, 2\)"):
        beat_alignment_score(still(), np.zeros((2, 2)))
    with pytest.raises(MotionFormatError, match="music_beats: expected finite frame numbers"):
        beat_alignment_score(still(), np.array([1.0, np.nan]))


@pytest.fixture(scope="module")
def click_song(tmp_path_factory):
    """4 s of clicks at 120 BPM (every 0.5 s from 0.25 s), 22050 Hz; (path, click times)."""
    y, clicks = noise_clicks(4.0, sr=22050)
    path = tmp_path_factory.mktemp("music") / "mBR0.wav"
    sf.write(path, y, 22050)
    return path, clicks


def test_music_beats_from_click_track(click_song):
    path, clicks = click_song
    beats = music_beats_from_audio(path, fps=60)
    assert beats.dtype == np.int64 and len(beats) >= 5
    np.testing.assert_array_equal(np.diff(beats), 30)  # 120 BPM = every 30 frames at 60 fps
    nearest = np.abs(beats[:, None] - clicks[None] * 60).min(axis=1)
    assert nearest.max() <= 2


def test_music_beats_errors(tmp_path):
    with pytest.raises(AudioError, match="no such audio file"):
        music_beats_from_audio(tmp_path / "missing.wav")
    bad = tmp_path / "bad.wav"
    bad.write_bytes(b"not audio at all")
    with pytest.raises(AudioError, match="bad.wav: not a readable audio file"):
        music_beats_from_audio(bad)
    short = tmp_path / "short.wav"
    sf.write(short, np.zeros(10, dtype=np.float32), 22050)
    with pytest.raises(AudioError, match="short.wav: audio has .* samples"):
        music_beats_from_audio(short)
    nan = tmp_path / "nan.wav"
    sf.write(nan, np.full(30720, np.nan, dtype=np.float32), 30720, subtype="FLOAT")
    with pytest.raises(AudioError, match="nan.wav: audio contains .* non-finite"):
        music_beats_from_audio(nan)


# ----------------------------------------------------------------------------- PFC


def test_pfc_still_body_is_zero():
    assert pfc(still(30)) == 0.0


def test_pfc_matches_naive_loop_and_is_scaled():
    p = random_walk(61, seed=4)
    assert pfc(p) == pytest.approx(naive_pfc(p), rel=1e-10)
    assert pfc(p) > 0
    # z-up input: rotate y-up by +90 deg about x, (x, y, z) -> (x, -z, y)
    pz = np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)
    assert pfc(pz, up="z") == pytest.approx(pfc(p), rel=1e-10)


def test_pfc_frame_rates():
    p = random_walk(61, seed=5)
    np.testing.assert_array_equal(to_pfc_rate(p, fps=60), p[::2])
    np.testing.assert_array_equal(to_pfc_rate(p, fps=120), p[::4])
    np.testing.assert_array_equal(to_pfc_rate(p[::2], fps=30), p[::2])
    assert to_pfc_rate(p, fps=45).shape[0] == 41  # 60 frames at 45 fps = 1.333 s -> 41 frames
    with pytest.raises(MotionFormatError, match="2 frames at 30 fps after resampling, expected at least 3"):
        pfc(still(4), fps=60)


# ----------------------------------------------------------------------------- validation


def test_folder_errors(tmp_path):
    with pytest.raises(DatasetError, match="nowhere: motion folder does not exist"):
        list_motion_files(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / ".hidden.npz").write_bytes(b"")
    with pytest.raises(DatasetError, match="empty: motion folder is empty"):
        list_motion_files(tmp_path / "empty")


# ----------------------------------------------------------------------------- protocol


def test_protocol_features_crop_and_root_zero():
    p = random_walk(100, seed=9) + np.array([5.0, 0.0, -3.0])
    k, g = protocol_features(p, fps=60, max_seconds=1.0)
    q = root_zeroed(p[:60])
    np.testing.assert_allclose(k, kinetic_features(q), rtol=1e-12)
    np.testing.assert_array_equal(g, geometric_features(q))
    np.testing.assert_allclose(root_zeroed(p)[0, 0], 0.0)


def test_find_music(tmp_path):
    (tmp_path / "mBR0.wav").write_bytes(b"")
    (tmp_path / "song.mp3").write_bytes(b"")
    assert find_music("gBR_sBM_cAll_d04_mBR0_ch01", tmp_path).name == "mBR0.wav"
    assert find_music("song", tmp_path).name == "song.mp3"
    with pytest.raises(DatasetError, match="no music for motion 'other'"):
        find_music("other", tmp_path)


def write_set(folder, seeds, n=80):
    folder.mkdir(parents=True, exist_ok=True)
    for s in seeds:
        np.savez(folder / f"m{s}.npz", joints=random_walk(n, seed=s, step=0.01 + 0.002 * s))
    return folder


def test_evaluate_folders_same_set_has_zero_fid(tmp_path):
    gt = write_set(tmp_path / "gt", range(5))
    result = evaluate_folders(gt, gt, max_seconds=1.0)
    assert set(result) == {"pred", "gt"}
    assert set(result["pred"]) == {"fid_k", "fid_g", "div_k", "div_g", "pfc"}
    assert set(result["gt"]) == {"div_k", "div_g", "pfc"}
    # 5 motions, 72 / 32 channels: singular covariances, where scipy's sqrtm is only accurate
    # to about 1e-5 (the features themselves are z-scores of order 1)
    assert abs(result["pred"]["fid_k"]) < 1e-3 and abs(result["pred"]["fid_g"]) < 1e-3
    assert result["pred"]["div_k"] == pytest.approx(result["gt"]["div_k"])
    assert result["pred"]["pfc"] == pytest.approx(result["gt"]["pfc"])
    table = markdown_table([("Prediction", result["pred"])], gt=result["gt"])
    assert "FID_k" in table and "Ground Truth" in table and "Prediction" in table
    assert table.splitlines()[2].split("|")[2].strip() == "–"  # no FID in the GT row


def test_evaluate_folders_resamples_low_fps_predictions(tmp_path):
    gt = write_set(tmp_path / "gt", range(3), n=61)
    pred = tmp_path / "pred"
    pred.mkdir()
    for f in sorted(gt.iterdir()):
        np.savez(pred / f.name, joints=np.load(f)["joints"][::6], fps=np.array(10.0))
    result = evaluate_folders(gt, pred, max_seconds=None)
    assert np.isfinite(result["pred"]["fid_k"]) and result["pred"]["fid_k"] > 0


def test_evaluate_folders_with_music(tmp_path, click_song):
    music, _ = click_song
    beats = music_beats_from_audio(music)
    gt = tmp_path / "gt"
    gt.mkdir()
    names = ["gBR_sBM_cAll_d04_mBR0_ch01", "gBR_sBM_cAll_d05_mBR0_ch02"]
    # 120 BPM: a beat every 30 frames, so the bounce period is 60 frames; 300 frames keep the
    # last beat (~226) away from the end, where the smoothing's reflection moves minima
    np.savez(gt / f"{names[0]}.npz", joints=bouncing(300, beats, period=60))
    np.savez(gt / f"{names[1]}.npz", joints=bouncing(300, beats + 5, period=60))
    result = evaluate_folders(gt, gt, music_dir=music.parent)
    expected = (1.0 + np.exp(-25 / 18)) / 2
    assert result["gt"]["bas"] == pytest.approx(expected)
    assert result["pred"]["bas"] == pytest.approx(expected)


def test_evaluate_folders_errors(tmp_path):
    gt = write_set(tmp_path / "gt", range(2))
    one = write_set(tmp_path / "one", [7])
    with pytest.raises(DatasetError, match="one: 1 motion, FID and diversity need at least 2"):
        evaluate_folders(gt, one)
    with pytest.raises(ConfigError, match="max_seconds: -1, expected a positive number"):
        evaluate_folders(gt, gt, max_seconds=-1)
    with pytest.raises(DatasetError, match="nomusic: music folder does not exist"):
        evaluate_folders(gt, gt, music_dir=tmp_path / "nomusic")
    with pytest.raises(MotionFormatError, match=r"m0.npz: joints: motion has 1 frames"):
        evaluate_folders(gt, gt, max_seconds=0.01)


def test_plot_beat_alignment(tmp_path):
    beats = np.arange(40, 200, 20)
    out = plot_beat_alignment(tmp_path / "fig" / "beats.png", gt_joints=bouncing(241, beats),
                              pred_joints=random_walk(200, seed=1), music_beats=beats, fps=60)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in out.parent.iterdir()] == ["beats.png"]


def test_metrics_do_not_import_torch():
    import subprocess

    code = "import sys, danceanyway.metrics; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_fid_retries_with_jitter_when_sqrtm_is_not_finite(monkeypatch):
    import danceanyway.metrics.stats as stats

    real_sqrtm = stats.linalg.sqrtm
    calls = []

    def flaky_sqrtm(a):
        calls.append(a.copy())
        return np.full_like(a, np.nan) if len(calls) == 1 else real_sqrtm(a)

    monkeypatch.setattr(stats.linalg, "sqrtm", flaky_sqrtm)
    x = np.random.default_rng(1).normal(size=(10, 3))
    s = np.cov(x, rowvar=False)
    assert abs(fid(x, x)) < 1e-5
    assert len(calls) == 2
    jittered = s + 1e-6 * np.eye(3)
    np.testing.assert_allclose(calls[1], jittered @ jittered, rtol=1e-12)
