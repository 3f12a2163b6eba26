"""Feature-set statistics of published tables: GT-only normalisation, FID and diversity.

Shape legend: n motions, c feature channels (72 kinetic or 32 geometric).
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy import linalg
from scipy.spatial.distance import pdist

from ..errors import MotionFormatError
from ..motion import check_array

NORM_EPS = 1e-10
FID_RETRY_EPS = 1e-6


def _check_set(features: np.ndarray, name: str, *, min_rows: int = 1) -> np.ndarray:
    return check_array(features, name=name, what="feature set", shape=(None, None), expected="(n, c)",
                       min_rows=min_rows, rows="feature set has {n} rows")


def _check_pair(a: np.ndarray, b: np.ndarray, names: tuple[str, str], min_rows: int) -> tuple[np.ndarray, np.ndarray]:
    a = _check_set(a, names[0], min_rows=min_rows)
    b = _check_set(b, names[1], min_rows=min_rows)
    if a.shape[1] != b.shape[1]:
        raise MotionFormatError(
            f"{names[1]}: feature sets have {a.shape[1]} and {b.shape[1]} channels, expected equal"
        )
    return a, b


def normalize(gt: np.ndarray, pred: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """z-normalise both feature sets with the ground-truth statistics only.

    Parameters
    ----------
    gt : np.ndarray [shape=(n_gt, c)]
    pred : np.ndarray [shape=(n_pred, c)]

    Returns
    -------
    (np.ndarray [shape=(n_gt, c)], np.ndarray [shape=(n_pred, c)])
        ``(x - mean_gt) / (std_gt + 1e-10)``, std with ddof 0.
    """
    gt, pred = _check_pair(gt, pred, ("gt", "pred"), 1)
    mean = gt.mean(axis=0)
    std = gt.std(axis=0) + NORM_EPS
    return (gt - mean) / std, (pred - mean) / std


def fid(gt_features: np.ndarray, pred_features: np.ndarray) -> float:
    """Fréchet distance between two feature sets.

    ``|mu1 - mu2|^2 + Tr S1 + Tr S2 - 2 Tr sqrtm(S1 S2)``, covariances with N-1; if the matrix
    square root is not finite it is retried with 1e-6 I added to both covariances. The real part
    is taken (sqrtm of a product of PSD matrices can carry tiny imaginary round-off).

    Parameters
    ----------
    gt_features : np.ndarray [shape=(n_gt, c)], n_gt >= 2
    pred_features : np.ndarray [shape=(n_pred, c)], n_pred >= 2

    Returns
    -------
    float
    """
    a, b = _check_pair(gt_features, pred_features, ("gt_features", "pred_features"), 2)
    mu1, mu2 = a.mean(axis=0), b.mean(axis=0)
    s1 = np.atleast_2d(np.cov(a, rowvar=False))
    s2 = np.atleast_2d(np.cov(b, rowvar=False))
    # singular covariances (fewer motions than channels) are the normal case here: scipy warns,
    # the retry below and the real part handle them as the reference does
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", linalg.LinAlgWarning)
        covmean = linalg.sqrtm(s1 @ s2)
        if not np.isfinite(covmean).all():
            offset = np.eye(s1.shape[0]) * FID_RETRY_EPS
            covmean = linalg.sqrtm((s1 + offset) @ (s2 + offset))
    covmean = np.real(covmean)
    diff = mu1 - mu2
    return float(diff @ diff + np.trace(s1) + np.trace(s2) - 2.0 * np.trace(covmean))


def diversity(features: np.ndarray) -> float:
    """Mean Euclidean distance over all unordered pairs of rows.

    Parameters
    ----------
    features : np.ndarray [shape=(n, c)], n >= 2

    Returns
    -------
    float
    """
    arr = _check_set(features, "features", min_rows=2)
    return float(pdist(arr, metric="euclidean").mean())
