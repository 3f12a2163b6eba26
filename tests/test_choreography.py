"""Choreography: the repetition and take measures, the floor keeper, the noise of a song's time,
and the best-of-K variety loss of the dance recipe."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from danceanyway.metrics.choreography import (floor_speed, lag_repetition, max_travel, random_pair_distance, roam,
                                              take_distance)
from danceanyway.floor import (FLOOR_RADIUS, FLOOR_SOFT_RADIUS, HOME_RADIUS, feet_travel, stay_on_floor, take_turns,
                               turn_on_floor)
from danceanyway.metrics.grounding import heading_spread, time_near_farthest

FPS = 10


def random_dance(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    joints = rng.normal(size=(n, 24, 3)) * 0.3
    joints[:, 0] = 0.0
    return joints


def test_a_loop_repeats_at_its_period_and_random_motion_does_not():
    period = random_dance(50, 0)
    loop = np.concatenate([period] * 6)  # 30 s that come back every 5 s
    assert lag_repetition(loop, fps=FPS, lag=5.0) == pytest.approx(0.0, abs=1e-12)
    assert lag_repetition(loop, fps=FPS, lag=2.5) > 0.9
    assert 0.9 < lag_repetition(random_dance(300, 1), fps=FPS, lag=5.0) < 1.1


def test_take_distance_is_zero_for_the_same_dance_and_about_one_for_unrelated_ones():
    a, b = random_dance(300, 2), random_dance(300, 3)
    assert take_distance(a, a) == pytest.approx(0.0, abs=1e-12)
    assert 0.9 < take_distance(a, b) < 1.1
    # The pelvis position does not count: a dance carried across the floor is the same take.
    moved = a + np.array([2.0, 0.0, -1.0])
    assert take_distance(a, moved) == pytest.approx(0.0, abs=1e-12)
    assert random_pair_distance(a) > 0


def test_floor_speed_and_travel():
    joints = np.zeros((101, 24, 3))
    joints[:, :, 0] = np.arange(101)[:, None] * 0.05  # 0.5 m/s along x at 10 fps
    assert floor_speed(joints, fps=FPS) == pytest.approx(0.5)
    assert max_travel(joints) == pytest.approx(5.0)
    assert roam(joints) == pytest.approx(2.5)  # the mean of 0 .. 5 m
    # a dancer stepping back and forth on the spot roams little, whatever its speed
    rocking = np.zeros((101, 24, 3))
    rocking[:, :, 2] = 0.3 * np.sin(np.arange(101) / 2.0)[:, None]
    assert roam(rocking) < 0.25 and floor_speed(rocking, fps=FPS) > 0.5


def straight_walk(n: int, speed: float = 0.04) -> tuple[np.ndarray, np.ndarray]:
    """A dancer walking straight ahead (+z) at ``speed`` m per frame: rest-like bones and its path."""
    from danceanyway.skeleton import REST_OFFSETS

    bones = np.broadcast_to(REST_OFFSETS[1:] / np.linalg.norm(REST_OFFSETS[1:], axis=-1, keepdims=True), (n, 23, 3))
    root = np.zeros((n, 3))
    root[:, 2] = np.arange(n) * speed
    root[:, 1] = 0.9
    return np.array(bones), root


def test_turn_on_floor_turns_the_body_with_its_path_and_back_before_the_edge():
    """A straight walk (the networks' common drift: every no-genre dance walked off one way) turns
    back before the floor's edge instead of pressing against it, at its own speed, the body turning
    with its steps; the first frame is as it was."""
    n = 3000  # 5 minutes at 10 fps, 0.4 m/s
    bones, root = straight_walk(n)
    turned, path = turn_on_floor(bones, root, np.zeros(n), fps=FPS)
    steps = np.linalg.norm(np.diff(path[:, [0, 2]], axis=0), axis=-1)
    np.testing.assert_allclose(steps, 0.04, atol=1e-9)
    np.testing.assert_array_equal(path[:, 1], root[:, 1])
    np.testing.assert_array_equal(turned[0], bones[0])
    distance = np.linalg.norm(path[:, [0, 2]] - path[0, [0, 2]], axis=-1)
    assert HOME_RADIUS < distance.max() < FLOOR_SOFT_RADIUS + 0.5
    assert time_near_farthest(path[:, None]) < 0.3  # it comes back, again and again
    # the body faces where it goes: the pelvis' left-right axis stays across the step
    across = turned[1:, 0] - turned[1:, 1]  # left hip minus right hip directions
    step = np.diff(path, axis=0)
    cosine = np.abs(np.sum(across[:, [0, 2]] * step[:, [0, 2]], axis=-1)) / (
        np.linalg.norm(across[:, [0, 2]], axis=-1) * np.linalg.norm(step[:, [0, 2]], axis=-1))
    assert np.median(cosine) < 0.1
    lengths = np.linalg.norm(turned, axis=-1)
    np.testing.assert_allclose(lengths, 1.0, atol=1e-12)


def test_a_dancer_circling_along_the_edge_comes_back_across_the_floor():
    """Steps that circle the start 2 m out never lead outward, so turning back only outward
    steps let a dancer orbit near its farthest distance for the whole song; steps that lead
    more than HOME_CONE away from the way back turn towards the start, so it crosses the floor."""
    out = np.linspace(0.0, 2.0, 51)
    angle = np.arange(1, 2950) * 0.04 / 2.0  # 0.4 m/s around a circle of 2 m at 10 fps
    root = np.zeros((len(out) + len(angle), 3))
    root[:len(out), 2] = out
    root[len(out):, 0], root[len(out):, 2] = 2.0 * np.sin(angle), 2.0 * np.cos(angle)
    bones = straight_walk(len(root))[0]
    assert time_near_farthest(root[:, None]) > 0.9  # as danced: the orbit
    path = turn_on_floor(bones, root, np.zeros(len(root)), fps=FPS)[1]
    distance = np.linalg.norm(path[:, [0, 2]] - path[0, [0, 2]], axis=-1)
    assert distance.max() < FLOOR_SOFT_RADIUS + 0.5
    assert time_near_farthest(path[:, None]) < 0.5  # its own curve still loops 1.5-2 m out
    assert np.mean(distance < 1.0) > 0.1  # it comes back to the middle, again and again


def test_takes_turn_their_own_ways():
    """The same drift, danced as eight takes (their own turns), heads every way."""
    n = 600
    bones, root = straight_walk(n)
    paths = [turn_on_floor(bones, root, take_turns([seed, 7, 2**42], frames=n, fps=FPS), fps=FPS)[1]
             for seed in range(8)]
    assert heading_spread([p[:, None] for p in paths]) <= 0.6
    turns = take_turns([0, 7, 2**42], frames=n, fps=FPS)
    np.testing.assert_array_equal(turns, take_turns([0, 7, 2**42], frames=n, fps=FPS))  # a take's own
    assert 0.1 < turns.std() < 0.4  # rad/s: a slow turn, not a spin


def test_stay_on_floor_bounds_a_straight_walk_at_its_own_speed():
    n = 6000  # 10 minutes at 10 fps, walking straight at 0.4 m/s: 240 m unbounded
    root = np.zeros((n, 3))
    root[:, 0] = np.arange(n) * 0.04
    root[:, 1] = 0.9 + 0.01 * np.sin(np.arange(n))
    kept = stay_on_floor(root)
    steps = np.linalg.norm(np.diff(kept[:, [0, 2]], axis=0), axis=-1)
    np.testing.assert_allclose(steps, 0.04, atol=1e-9)  # the speed is the dancer's own
    np.testing.assert_array_equal(kept[:, 1], root[:, 1])  # heights untouched
    reach = np.linalg.norm(kept[:, [0, 2]] - kept[0, [0, 2]], axis=-1)
    assert reach.max() <= FLOOR_RADIUS + 0.04 + 1e-9
    assert reach.max() > FLOOR_SOFT_RADIUS  # it does use the floor
    # Inside the soft radius nothing changes.
    short = root[:50]
    np.testing.assert_array_equal(stay_on_floor(short), short)


def _walking_bones(n: int, *, stance: str, theta: np.ndarray | None = None) -> np.ndarray:
    """The idle pose with the ``stance`` leg swinging back about the hip and the other knee bent up."""
    from danceanyway.seeds import idle_seed
    from danceanyway.skeleton import JOINT_INDEX

    bones = np.repeat(idle_seed(seed_frames=1).bones[:1], n, axis=0).astype(np.float64)
    lifted = "right" if stance == "left" else "left"
    bones[:, JOINT_INDEX[f"{lifted}_ankle"] - 1] = [0.0, 0.0, -1.0]  # shin horizontal: foot up
    if theta is None:
        theta = np.linspace(0.0, 0.6, n)  # the stance leg swings back 0.6 rad
    c, s = np.cos(theta), np.sin(theta)
    rot = np.zeros((n, 3, 3))
    rot[:, 0, 0] = 1.0
    rot[:, 1, 1], rot[:, 1, 2], rot[:, 2, 1], rot[:, 2, 2] = c, -s, s, c
    for joint in ("knee", "ankle", "foot"):
        k = JOINT_INDEX[f"{stance}_{joint}"] - 1
        bones[:, k] = np.einsum("tij,tj->ti", rot, bones[:, k])
    return bones


@pytest.mark.parametrize("stance", ["left", "right"])
def test_feet_travel_keeps_the_stance_foot_planted(stance):
    from danceanyway.skeleton import JOINT_INDEX, bones_to_joints

    bones = _walking_bones(30, stance=stance)
    path = feet_travel(bones, start=np.array([1.0, 2.0]), smoothing=0, glide=1.0)
    root = np.zeros((30, 3))
    root[:, [0, 2]] = path
    joints = bones_to_joints(bones, root)
    foot = joints[:, [JOINT_INDEX[f"{stance}_ankle"], JOINT_INDEX[f"{stance}_foot"]]].mean(axis=1)
    np.testing.assert_allclose(foot[:, [0, 2]], foot[:1, [0, 2]].repeat(30, axis=0), atol=1e-6)
    np.testing.assert_allclose(path[0], [1.0, 2.0])
    assert np.linalg.norm(path[-1] - path[0]) > 0.2  # the swing carried the body forward
    # Standing still goes nowhere.
    still = np.repeat(bones[:1], 10, axis=0)
    np.testing.assert_allclose(feet_travel(still), 0.0, atol=1e-12)


def test_feet_travel_smoothing_removes_jitter_and_keeps_the_walk():
    def length(path):
        return np.linalg.norm(np.diff(path, axis=0), axis=-1).sum()

    steady = _walking_bones(60, stance="left")
    assert length(feet_travel(steady)) > 0.9 * length(feet_travel(steady, smoothing=0))
    swing = np.linspace(0.0, 0.6, 60) + np.random.default_rng(0).normal(scale=0.05, size=60)
    shaky = _walking_bones(60, stance="left", theta=swing)  # the leg trembles around the same walk
    assert length(feet_travel(shaky)) < 0.6 * length(feet_travel(shaky, smoothing=0))
    np.testing.assert_allclose(feet_travel(shaky)[0], 0.0)


def test_feet_travel_glide_doubles_the_slow_travel_not_the_steps():
    def reach(path):
        return np.linalg.norm(path - path[0], axis=-1)

    walk = _walking_bones(80, stance="left")
    glided, planted = feet_travel(walk), feet_travel(walk, glide=1.0)
    assert 1.6 < reach(glided)[40] / reach(planted)[40] < 2.05  # twice as far along the walk
    rocking = _walking_bones(80, stance="left", theta=0.3 + 0.3 * np.sin(np.arange(80) * 2.0))
    # rocking on the spot stays on the spot: no travel that grows over the 8 s
    assert reach(feet_travel(rocking)).max() < 0.15 < 0.5 * reach(glided)[40]
    np.testing.assert_allclose(feet_travel(walk, start=np.array([1.0, 2.0]))[0], [1.0, 2.0])
    np.testing.assert_allclose(feet_travel(np.repeat(walk[:1], 10, axis=0)), 0.0, atol=1e-12)


def test_song_noise_is_set_by_the_song_time_not_the_window():
    from danceanyway.windows import song_noise

    whole = song_noise(3, first=0, frames=300, dim=10)
    assert whole.shape == (300, 10) and whole.dtype == np.float32
    np.testing.assert_array_equal(song_noise(3, first=130, frames=70, dim=10), whole[130:200])
    np.testing.assert_array_equal(song_noise(3, first=25, frames=250, dim=10), whole[25:275])
    assert not np.allclose(song_noise(4, first=0, frames=300, dim=10), whole)
    assert abs(float(whole.std()) - 1.0) < 0.1
    # the seed-alone take draws as it always did (the protocol's cached dances stay valid)
    np.testing.assert_array_equal(whole[:100],
                                  np.random.default_rng([3, 0]).standard_normal((100, 10), dtype=np.float32))
    # with the song: still set by the song time, and not the seed-bank draw's stream [seed, song]
    keyed = song_noise(3, first=0, frames=300, dim=10, song_key=77)
    np.testing.assert_array_equal(song_noise(3, first=130, frames=70, dim=10, song_key=77), keyed[130:200])
    assert not np.allclose(keyed, whole)
    assert not np.allclose(keyed[:100], np.random.default_rng([3, 77]).standard_normal((100, 10), dtype=np.float32))


def test_seed_phase_picks_a_place_on_the_song_position_clock():
    from danceanyway.windows import seed_phase

    assert seed_phase(7, period=0) == 0  # a model with window positions: no clock
    phases = [seed_phase(s, period=3000) for s in range(50)]
    assert all(0 <= p < 3000 for p in phases) and len(set(phases)) > 45
    assert seed_phase(7, period=3000) == seed_phase(7, period=3000)
    assert seed_phase(7, period=3000) == int(np.random.default_rng([7, 2**40]).integers(3000))  # as before
