"""Model rate -> output rate: slerp of the bone directions, cubic or linear root, checked rates."""

from __future__ import annotations

import numpy as np
import pytest

from danceanyway.errors import ConfigError
from danceanyway.skeleton import REST_BONE_LENGTHS, bones_to_joints

from fixtures.motion import bone_lengths, rest_pose


def _spinning_bones(n: int, *, step: float) -> np.ndarray:
    """Every bone, laid horizontal, turns about y at ``step`` radians per frame: a great circle."""
    from danceanyway.skeleton import REST_OFFSETS

    rest = REST_OFFSETS[1:] * np.array([1.0, 0.0, 1.0])
    rest /= np.linalg.norm(rest, axis=-1, keepdims=True)
    angles = np.arange(n) * step
    c, s = np.cos(angles), np.sin(angles)
    rot = np.zeros((n, 3, 3))
    rot[:, 0, 0], rot[:, 0, 2], rot[:, 1, 1], rot[:, 2, 0], rot[:, 2, 2] = c, s, 1, -s, c
    return np.einsum("nij,kj->nki", rot, rest)


@pytest.mark.parametrize("factor", [3, 6])
def test_upsample_bones_is_slerp_and_keeps_lengths(factor):
    from danceanyway.upsample import upsample_bones, upsample_root

    bones = _spinning_bones(8, step=0.3)
    up = upsample_bones(bones, factor=factor)
    assert up.shape == (8 * factor, 23, 3)
    np.testing.assert_array_equal(up[::factor], bones)  # model frames pass through
    # Constant angular speed: slerp lands exactly on the intermediate angles.
    expected = _spinning_bones(7 * factor + 1, step=0.3 / factor)
    np.testing.assert_allclose(up[: 7 * factor + 1], expected, atol=1e-9)
    np.testing.assert_allclose(up[7 * factor + 1:], np.repeat(bones[-1:], factor - 1, 0))
    root = np.linspace([0, 1, 0], [0.7, 1.1, -0.35], 8)
    joints = bones_to_joints(up, upsample_root(root, factor=factor))
    np.testing.assert_allclose(bone_lengths(joints), np.broadcast_to(REST_BONE_LENGTHS, (8 * factor, 23)), atol=1e-6)


@pytest.mark.parametrize("method", ["cubic", "linear"])
def test_upsample_root_passes_through_and_is_exact_on_lines(method):
    from danceanyway.upsample import upsample_root

    root = np.linspace([0.0, 0.9, 0.0], [1.0, 0.9, 2.0], 10)
    up = upsample_root(root, factor=3, method=method)
    np.testing.assert_array_equal(up[::3], root)
    np.testing.assert_allclose(up[:28], np.linspace(root[0], root[-1], 28), atol=1e-12)
    wiggly = np.random.default_rng(0).normal(size=(12, 3))
    np.testing.assert_array_equal(upsample_root(wiggly, factor=6, method=method)[::6], wiggly)


def test_upsample_rejects_bad_rates():
    from danceanyway.upsample import upsample_factor, upsample_root

    assert upsample_factor(model_fps=10, fps=60) == 6
    with pytest.raises(ConfigError, match="fps=25: expected a positive multiple of the model rate 10"):
        upsample_factor(model_fps=10, fps=25)
    with pytest.raises(ConfigError, match="method='quintic'"):
        upsample_root(np.zeros((3, 3)), factor=3, method="quintic")


def test_output_motion_slice_by_slice_is_the_same(monkeypatch):
    """The per-frame steps go a slice at a time (issue 20: an hour of dance at 30 fps cost 1 GB
    of temporaries), with the frames of the one-piece computation."""
    import danceanyway.upsample as upsample
    from danceanyway.skeleton import joints_to_bones

    rng = np.random.default_rng(0)
    joints = np.cumsum(rng.normal(0, 0.01, (40, 24, 3)), axis=0) + rest_pose() + np.array([0.0, 0.95, 0.0])
    bones, root = joints_to_bones(joints)
    whole = upsample.output_motion(bones, root, factor=3, model_fps=10)
    monkeypatch.setattr(upsample, "FRAME_CHUNK", 7)
    sliced = upsample.output_motion(bones, root, factor=3, model_fps=10)
    for a, b in zip(whole, sliced):
        assert a.shape == b.shape and np.allclose(a, b, atol=1e-12)


def test_the_output_rates_divide_the_smpl_rate_and_are_multiples_of_the_model_rate():
    """config.OUTPUT_FPS (where a command's parser reads them without scipy) against the skeleton's rate."""
    from danceanyway.config import OUTPUT_FPS, AudioConfig
    from danceanyway.skeleton import SMPL_FPS

    assert SMPL_FPS in OUTPUT_FPS
    assert all(SMPL_FPS % fps == 0 and fps % AudioConfig().fps == 0 for fps in OUTPUT_FPS)
