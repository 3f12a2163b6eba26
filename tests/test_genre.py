"""The genre accuracy metric (metrics/genre.py): a classifier that names a dance's genre."""

from __future__ import annotations

import numpy as np
import pytest

from danceanyway.errors import ConfigError, MotionFormatError
from danceanyway.metrics.genre import GenreClassifier, genre_accuracy, genre_features, plot_confusion, windows
from fixtures.motion import rest_pose


def _dance(style: str, seconds: float, seed: int) -> np.ndarray:
    """A 60 fps dance of one of three styles: bouncing (legs), waving (arms up), swaying (torso)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * 60)) / 60
    joints = np.repeat(rest_pose()[None], len(t), axis=0) + np.array([0.0, 0.95, 0.0])
    phase = rng.uniform(0, 6)
    if style == "bounce":
        joints[:, :, 1] += 0.08 * np.abs(np.sin(2 * np.pi * 1.0 * t + phase))[:, None]
    elif style == "wave":
        joints[:, 16:, 1] += 0.3 + 0.1 * np.sin(2 * np.pi * 2.0 * t + phase)[:, None]
    else:
        joints[:, 3:, 0] += 0.1 * np.sin(2 * np.pi * 0.5 * t + phase)[:, None]
    return joints + rng.normal(0, 0.003, joints.shape)


STYLES = ("bounce", "sway", "wave")


def test_the_classifier_names_the_style_of_held_out_dances():
    train = [(_dance(s, 12, seed), s) for s in STYLES for seed in range(3)]
    held = [(_dance(s, 8, 100 + seed), s) for s in STYLES for seed in range(2)]
    classifier = GenreClassifier.fit([m for m, _ in train], [g for _, g in train])
    assert classifier.classes == STYLES
    accuracy, confusion = genre_accuracy(classifier, [m for m, _ in held], [g for _, g in held])
    assert accuracy == 1.0 and confusion.sum() == 6 and np.trace(confusion) == 6
    # A dance of one style, asked for as another, counts as a miss in its row.
    accuracy, confusion = genre_accuracy(classifier, [held[0][0]], ["wave"])
    assert accuracy == 0.0 and confusion[STYLES.index("wave"), STYLES.index("bounce")] == 1


def test_the_regression_fits_feature_rows_of_any_kind():
    """``fit`` is ``fit_features`` on the motions' window features; rows of another kind (a
    diagnostic's music features) fit and score the same way."""
    train = [(_dance(s, 12, seed), s) for s in STYLES for seed in range(2)]
    rows = [(genre_features(w), g) for m, g in train for w in windows(m)]
    by_rows = GenreClassifier.fit_features(np.asarray([x for x, _ in rows]), [g for _, g in rows])
    by_motions = GenreClassifier.fit([m for m, _ in train], [g for _, g in train])
    assert by_rows.classes == by_motions.classes and np.allclose(by_rows.weights, by_motions.weights)
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal(-2, 0.5, (20, 3)), rng.normal(2, 0.5, (20, 3))])
    labels = ["low"] * 20 + ["high"] * 20
    classifier = GenreClassifier.fit_features(x, labels)
    picks = np.argmax(classifier.feature_log_probabilities(np.array([[-2.0] * 3, [2.0] * 3])), axis=1)
    assert [classifier.classes[i] for i in picks] == ["low", "high"]
    with pytest.raises(ConfigError, match="two genres"):
        GenreClassifier.fit_features(x, ["low"] * 40)
    with pytest.raises(ConfigError, match="39 labels"):
        GenreClassifier.fit_features(x, labels[:-1])


def test_features_do_not_depend_on_where_the_dancer_stands_or_faces():
    dance = _dance("wave", 5, 0)
    turn = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])
    moved = dance @ turn.T + np.array([3.0, 0.0, -2.0])
    assert np.allclose(genre_features(dance), genre_features(moved), atol=1e-6)


def test_windows_cover_long_and_short_dances():
    assert len(windows(np.zeros((60 * 12, 24, 3)))) == 3  # 0-5, 2.5-7.5, 5-10 s; 7.5-12.5 does not fit
    assert len(windows(np.zeros((100, 24, 3)))) == 1


def test_a_saved_classifier_reads_back_and_a_foreign_file_is_one_line(tmp_path):
    train = [(_dance(s, 6, seed), s) for s in STYLES[:2] for seed in range(2)]
    classifier = GenreClassifier.fit([m for m, _ in train], [g for _, g in train])
    back = GenreClassifier.load(classifier.save(tmp_path / "genre.npz"))
    assert back.classes == classifier.classes and np.array_equal(back.weights, classifier.weights)
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(MotionFormatError, match="other.npz: not a danceanyway genre classifier"):
        GenreClassifier.load(tmp_path / "other.npz")
    with pytest.raises(ConfigError, match="does not know krump"):
        genre_accuracy(back, [train[0][0]], ["krump"])
    path = plot_confusion(tmp_path / "confusion.png", np.array([[2, 0], [1, 1]]), back.classes, title="t")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
