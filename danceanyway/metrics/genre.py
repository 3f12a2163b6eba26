"""Genre accuracy: a motion genre classifier, trained on real dances, that names a dance's genre.

As the field measures genre control (a classifier trained on the real training clips; its
accuracy on the real held-out clips is the ceiling a generator is measured against):

- **Samples**: every 5 s window of a motion (60 fps, SMPL-24 joints in metres, y up), stepped
  by 2.5 s, so long dances and short clips both give several.
- **Features** of a window (:func:`genre_features`): the protocol's kinetic (72) and geometric
  (33) features of the root-zeroed window, and the posture: the mean and standard deviation of
  every joint's height above the pelvis and of its horizontal distance from the pelvis (96).
  None depends on where the dancer stands or which way it faces.
- **Classifier** (:class:`GenreClassifier`): multinomial logistic regression on standardised
  features with an L2 penalty, fitted by L-BFGS (scipy); a motion's genre is the class of the
  highest mean log-probability over its windows. It is saved as a plain ``.npz`` (no pickle).
- **Genre accuracy** (``metrics``, ``evaluate``): the share of motions that the classifier
  (:func:`bundled_classifier` by default) names as their genre: the genre a dance was asked for
  (its metadata's ``genre``) or a real clip's own (``metrics.evaluate.motion_genre``).
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import ConfigError, MotionFormatError
from ..skeleton import SMPL_FPS
from .geometric import geometric_features
from .kinetic import kinetic_features

#: The classifier the package ships: fitted on the real training clips of Dance with Melody and
#: the AIST++ MotionMind export (``scripts/genre_classifier.py``; 0.76 on their held-out clips).
BUNDLED_CLASSIFIER = Path(__file__).resolve().parents[1] / "assets" / "genre_classifier.npz"

WINDOW_SECONDS = 5.0
STEP_SECONDS = 2.5
L2 = 1e-2
FORMAT = "danceanyway-genre-classifier"


def windows(joints: np.ndarray, *, fps: float = SMPL_FPS) -> list[np.ndarray]:
    """The 5 s windows of a motion, 2.5 s apart (one window, the whole, if it is shorter)."""
    size, step = int(round(WINDOW_SECONDS * fps)), int(round(STEP_SECONDS * fps))
    if len(joints) <= size:
        return [joints]
    return [joints[i:i + size] for i in range(0, len(joints) - size + 1, step)]


def genre_features(window: np.ndarray, *, fps: float = SMPL_FPS) -> np.ndarray:
    """The feature vector of one window (module docstring), float64 (201,)."""
    if window.ndim != 3 or window.shape[1:] != (24, 3) or len(window) < 3:
        raise MotionFormatError(f"genre_features: expected joints (T >= 3, 24, 3), got {window.shape}")
    rel = window - window[:, :1]
    height = rel[..., 1]
    reach = np.linalg.norm(rel[..., [0, 2]], axis=-1)
    posture = np.concatenate([height.mean(0), height.std(0), reach.mean(0), reach.std(0)])
    return np.concatenate([kinetic_features(rel, fps=fps), geometric_features(window, fps=fps), posture])


@dataclass
class GenreClassifier:
    """A fitted classifier (module docstring): its classes, feature scaling and weights."""

    classes: tuple[str, ...]
    mean: np.ndarray
    scale: np.ndarray
    weights: np.ndarray  # (features + 1, classes): the last row is the bias

    @classmethod
    def fit(cls, motions: Sequence[np.ndarray], genres: Sequence[str], *, fps: float = SMPL_FPS,
            l2: float = L2) -> "GenreClassifier":
        """Fit on ``motions`` (each (T, 24, 3) at ``fps``) labelled ``genres``."""
        if len(motions) != len(genres) or not motions:
            raise ConfigError(f"GenreClassifier.fit: {len(motions)} motions for {len(genres)} genres")
        x, labels = [], []
        for motion, genre in zip(motions, genres):
            for window in windows(motion, fps=fps):
                x.append(genre_features(window, fps=fps))
                labels.append(genre)
        return cls.fit_features(np.asarray(x), labels, l2=l2)

    @classmethod
    def fit_features(cls, x: np.ndarray, labels: Sequence[str], *, l2: float = L2) -> "GenreClassifier":
        """Fit on feature rows ``x`` (samples, features) labelled ``labels`` (the regression of
        :meth:`fit`, for features of another kind: the music of the ballroom diagnostic of docs/findings/motion-diversity.md)."""
        from scipy.optimize import minimize

        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or len(x) != len(labels):
            raise ConfigError(f"GenreClassifier.fit_features: {x.shape} feature rows for {len(labels)} labels")
        classes = tuple(sorted(set(labels)))
        if len(classes) < 2:
            raise ConfigError(f"GenreClassifier.fit: needs at least two genres, got {classes}")
        y = np.asarray([classes.index(label) for label in labels])
        mean, scale = x.mean(0), x.std(0)
        scale = np.where(scale > 1e-12, scale, 1.0)
        xs = np.hstack([(x - mean) / scale, np.ones((len(x), 1))])
        onehot = np.eye(len(classes))[y]

        def loss(flat: np.ndarray) -> tuple[float, np.ndarray]:
            w = flat.reshape(xs.shape[1], len(classes))
            logits = xs @ w
            logits -= logits.max(1, keepdims=True)
            logp = logits - np.log(np.exp(logits).sum(1, keepdims=True))
            penalty = 0.5 * l2 * np.sum(w[:-1] ** 2)
            grad = xs.T @ (np.exp(logp) - onehot) / len(xs)
            grad[:-1] += l2 * w[:-1]
            return float(-(onehot * logp).sum() / len(xs) + penalty), grad.reshape(-1)

        start = np.zeros(xs.shape[1] * len(classes))
        result = minimize(loss, start, jac=True, method="L-BFGS-B", options={"maxiter": 2000})
        return cls(classes=classes, mean=mean, scale=scale,
                   weights=result.x.reshape(xs.shape[1], len(classes)))

    def window_log_probabilities(self, joints: np.ndarray, *, fps: float = SMPL_FPS) -> np.ndarray:
        """Log-probability of every class in each of the motion's windows, (windows, classes)."""
        return self.feature_log_probabilities(np.asarray([genre_features(w, fps=fps) for w in windows(joints, fps=fps)]))

    def feature_log_probabilities(self, x: np.ndarray) -> np.ndarray:
        """Log-probability of every class for each feature row of ``x``, (samples, classes)."""
        logits = np.hstack([(x - self.mean) / self.scale, np.ones((len(x), 1))]) @ self.weights
        logits -= logits.max(1, keepdims=True)
        return logits - np.log(np.exp(logits).sum(1, keepdims=True))

    def log_probabilities(self, joints: np.ndarray, *, fps: float = SMPL_FPS) -> np.ndarray:
        """Mean log-probability of every class over the motion's windows, (classes,)."""
        return self.window_log_probabilities(joints, fps=fps).mean(0)

    def predict(self, joints: np.ndarray, *, fps: float = SMPL_FPS) -> str:
        """The genre of one motion."""
        return self.classes[int(np.argmax(self.log_probabilities(joints, fps=fps)))]

    def save(self, path: str | os.PathLike) -> Path:
        """The classifier as a plain ``.npz`` (atomically)."""
        from ..io import atomic_path

        path = Path(path)
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, format=np.array(FORMAT), classes=np.array(self.classes), mean=self.mean,
                         scale=self.scale, weights=self.weights)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "GenreClassifier":
        """A classifier written by :meth:`save`; MotionFormatError naming the file otherwise."""
        try:
            with np.load(path, allow_pickle=False) as data:
                if str(data["format"]) != FORMAT:
                    raise KeyError("format")
                return cls(classes=tuple(str(c) for c in data["classes"]), mean=data["mean"],
                           scale=data["scale"], weights=data["weights"])
        except (OSError, KeyError, ValueError) as exc:
            raise MotionFormatError(f"{path}: not a danceanyway genre classifier ({exc})") from None


def genre_accuracy(classifier: GenreClassifier, motions: Sequence[np.ndarray], genres: Sequence[str], *,
                   fps: float = SMPL_FPS) -> tuple[float, np.ndarray]:
    """The share of ``motions`` classified as their ``genres``, and the confusion matrix
    (rows: the genre asked for, columns: the genre seen; counts, in ``classifier.classes`` order)."""
    if len(motions) != len(genres) or not motions:
        raise ConfigError(f"genre_accuracy: {len(motions)} motions for {len(genres)} genres")
    unknown = sorted(set(genres) - set(classifier.classes))
    if unknown:
        raise ConfigError(f"genre_accuracy: the classifier does not know {', '.join(unknown)}")
    confusion = np.zeros((len(classifier.classes),) * 2, dtype=np.int64)
    for motion, genre in zip(motions, genres):
        confusion[classifier.classes.index(genre), classifier.classes.index(classifier.predict(motion, fps=fps))] += 1
    return float(np.trace(confusion) / confusion.sum()), confusion


def plot_confusion(path: str | os.PathLike, confusion: np.ndarray, classes: Sequence[str], *, title: str) -> Path:
    """The confusion matrix as a PNG (rows normalised: the share of each asked-for genre)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..io import atomic_path

    share = confusion / np.maximum(confusion.sum(1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(1.0 + 0.45 * len(classes), 0.8 + 0.45 * len(classes)), dpi=110)
    ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
    ax.set_xticks(range(len(classes)), classes, rotation=60, ha="right", fontsize=8)
    ax.set_yticks(range(len(classes)), classes, fontsize=8)
    for i in range(len(classes)):
        for j in range(len(classes)):
            if confusion[i, j]:
                ax.text(j, i, str(confusion[i, j]), ha="center", va="center", fontsize=7,
                        color="white" if share[i, j] > 0.5 else "black")
    ax.set_xlabel("classified as")
    ax.set_ylabel("genre")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return path


@functools.lru_cache(maxsize=1)
def bundled_classifier() -> GenreClassifier:
    """The package's classifier (:data:`BUNDLED_CLASSIFIER`), loaded once."""
    return GenreClassifier.load(BUNDLED_CLASSIFIER)
