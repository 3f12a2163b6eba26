"""The grounding step (issue 32) on synthetic motions whose contacts are known, and on real clips."""

from pathlib import Path

import numpy as np
import pytest

from danceanyway import ground
from danceanyway.metrics import grounding as gm
from danceanyway.skeleton import (JOINT_INDEX, PARENTS, REST_BONE_LENGTHS, bones_to_joints, forward_kinematics,
                                  joints_to_bones)

FPS = 30
LEFT_TOE, RIGHT_TOE = JOINT_INDEX["left_foot"], JOINT_INDEX["right_foot"]
SHARED = Path(__file__).resolve().parents[2] / "shared" / "datasets"


def motion(poses: np.ndarray, root: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    bones, _ = joints_to_bones(forward_kinematics(poses, np.zeros_like(root)))
    return bones, np.asarray(root, dtype=np.float64)


def standing(n: int, *, height: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The rest pose, knees a little bent, pelvis where the feet touch the floor, plus ``height``."""
    poses = np.zeros((n, 24, 3))
    for side in ("left", "right"):
        poses[:, JOINT_INDEX[f"{side}_hip"], 0] = -0.25
        poses[:, JOINT_INDEX[f"{side}_knee"], 0] = 0.5
        poses[:, JOINT_INDEX[f"{side}_ankle"], 0] = -0.25
    rel = forward_kinematics(poses[:1], np.zeros((1, 3)))
    root = np.zeros((n, 3))
    root[:, 1] = -rel[0, :, 1].min() + height
    return poses, root


def grounded_joints(bones: np.ndarray, root: np.ndarray) -> np.ndarray:
    b, r = ground.ground_motion(bones, root, fps=FPS)
    return bones_to_joints(b, r)


def toe_speed(joints: np.ndarray, toe: int) -> np.ndarray:
    return np.linalg.norm(np.diff(joints[:, toe, [0, 2]], axis=0), axis=-1) * FPS


def test_a_floating_dance_lands_on_the_floor_and_stops_rising():
    n = 7 * FPS
    poses, root = standing(n)
    root[:, 1] += 0.05 + 0.1 * (np.arange(n) % (5 * FPS)) / (5 * FPS)  # floats 5-15 cm, a sawtooth
    bones, root = motion(poses, root)
    joints = grounded_joints(bones, root)
    assert gm.on_floor_share(joints) == 1.0
    assert np.abs(gm.lowest_foot(joints)[0]).max() < 1e-9


def test_a_planted_foot_holds_while_the_body_turns():
    n = 2 * FPS
    poses, root = standing(n)
    poses[:, 0, 1] = np.linspace(0.0, np.pi / 3, n)  # the whole body turns 60 degrees in 2 s on the spot
    bones, root = motion(poses, root)
    before = bones_to_joints(bones, root)
    assert np.median(toe_speed(before, LEFT_TOE)) > 0.05  # the feet swing round the pelvis
    joints = grounded_joints(bones, root)
    toes = {"left": before[:, LEFT_TOE], "right": before[:, RIGHT_TOE]}
    plants = ground.plants(toes, ground.foot_contacts(before, fps=FPS), fps=FPS)["left"]
    assert plants and sum(b - a for a, b, _ in plants) > n // 2
    for a, b, _ in plants:
        held = joints[a:b, LEFT_TOE]
        assert np.abs(held - held[0]).max() < 1e-6  # not a millimetre of slide while planted
        assert abs(held[0, 1]) < 1e-9
    assert np.median(toe_speed(joints, LEFT_TOE)) < 0.02


def test_a_jump_is_kept():
    n = 3 * FPS
    poses, root = standing(n)
    t = np.arange(n) / FPS
    air = (t >= 1.0) & (t < 1.5)
    root[air, 1] += 4.9 * (t[air] - 1.0) * (1.5 - t[air]) * 4.0  # 30 cm, 0.5 s of flight
    bones, root = motion(poses, root)
    joints = grounded_joints(bones, root)
    height, _ = gm.lowest_foot(joints)
    assert height[air].max() > 0.2
    assert np.abs(height[~air]).max() < 0.01


def test_legs_tucked_under_a_level_pelvis_are_not_a_flight():
    n = 3 * FPS
    poses, root = standing(n)
    t = np.arange(n) / FPS
    tuck = (t >= 1.0) & (t < 1.5)
    for side in ("left", "right"):
        poses[tuck, JOINT_INDEX[f"{side}_hip"], 0] = -0.9
        poses[tuck, JOINT_INDEX[f"{side}_knee"], 0] = 1.6
    bones, root = motion(poses, root)  # the pelvis stays level: the feet rise 20-30 cm
    assert gm.lowest_foot(bones_to_joints(bones, root))[0][tuck].max() > 0.15
    height, _ = gm.lowest_foot(grounded_joints(bones, root))
    assert np.abs(height).max() < 0.01  # the dancer crouches instead of hovering


def test_a_slide_step_arrives_by_steps_while_the_stance_foot_holds():
    """The left foot slides out 0.45 m along the floor at 1 m/s (the networks' planted feet slide
    at 0.2-1.5 m/s, so a slide cannot be told from an error by its speed): it gets where it was
    going by a step (it holds, then is lifted at most STEP_MAX_LIFT and set down where its own
    path is); the right foot stays put, and one foot is always on the floor."""
    n = 2 * FPS
    poses, root = standing(n)
    t = np.arange(n) / FPS
    out = np.clip((t - 0.5) / 0.45, 0.0, 1.0) * 0.45
    root[:, 0] = out / 2  # the pelvis goes half way, over the stance foot and the sliding one
    bones, root = motion(poses, root)
    before = bones_to_joints(bones, root)
    slid = ground.leg_ik(bones, root, {"left": before[:, LEFT_TOE] + np.stack([out / 2, 0 * t, 0 * t], axis=-1),
                                       "right": before[:, RIGHT_TOE] - np.stack([out / 2, 0 * t, 0 * t], axis=-1)})
    joints = grounded_joints(slid, root)
    assert joints[-1, LEFT_TOE, 0] - joints[0, LEFT_TOE, 0] == pytest.approx(0.45, abs=0.02)
    assert abs(joints[-1, RIGHT_TOE, 0] - joints[0, RIGHT_TOE, 0]) < 1e-6
    assert 0.02 < joints[:, LEFT_TOE, 1].max() <= ground.STEP_MAX_LIFT + 0.01  # + its own path's height
    jumps = np.abs(np.diff(joints[:, LEFT_TOE, 0]))
    assert np.count_nonzero(jumps > 1e-6) < n  # it rests between steps
    assert gm.on_floor_share(joints) == 1.0  # one foot always on the floor


def test_ik_keeps_every_bone_length_exactly_on_random_motion():
    rng = np.random.default_rng(0)
    n = 4 * FPS
    poses, root = standing(n, height=0.1)
    poses += 0.3 * np.cumsum(rng.normal(size=(n, 24, 3)), axis=0) / np.sqrt(n)
    root[:, [0, 2]] = np.cumsum(rng.normal(scale=0.02, size=(n, 2)), axis=0)
    bones, root = motion(poses, root)
    joints = grounded_joints(bones, root)
    lengths = np.linalg.norm(joints[:, 1:] - joints[:, list(PARENTS[1:])], axis=-1)
    np.testing.assert_allclose(lengths, np.broadcast_to(REST_BONE_LENGTHS, lengths.shape), atol=1e-6)
    assert np.isfinite(joints).all()
    assert gm.lowest_foot(joints)[0].min() > -1e-9  # nothing below the floor


def test_grounding_is_deterministic_and_keeps_the_shape():
    poses, root = standing(50, height=0.2)
    bones, root = motion(poses, root)
    a = ground.ground_motion(bones, root, fps=FPS)
    b = ground.ground_motion(bones, root, fps=FPS)
    assert a[0].shape == bones.shape and a[1].shape == root.shape
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


@pytest.mark.skipif(not (SHARED / "aist-motionmind" / "clips").is_dir(), reason="the shared AIST++ clips are not here")
def test_contacts_on_real_street_clips():
    """Real dancers stand on a foot most of the time: contacts are found in most frames, and a
    grounded real clip keeps a foot on the floor nearly as often as it was (their pinned hips
    make their feet slide, so a few steps are taken that lift a foot while the other is up)."""
    from danceanyway.motion import read_motion, resample_joints

    clips = sorted((SHARED / "aist-motionmind" / "clips").glob("g[HJL]*_sBM_*.t2.json"))[:3]
    assert clips
    for clip in clips:
        m = read_motion(clip)
        joints = resample_joints(np.asarray(m.joints, dtype=np.float64), src_fps=m.fps, dst_fps=FPS)[: 20 * FPS]
        joints[..., 1] -= gm.lowest_foot(joints)[0].min()
        contacts = ground.foot_contacts(joints, fps=FPS)
        assert (contacts["left"] | contacts["right"]).mean() > 0.5, clip.name
        bones, root = joints_to_bones(joints)
        after = grounded_joints(bones, root)
        assert gm.on_floor_share(after) >= min(0.95, gm.on_floor_share(joints) - 0.02), clip.name


def test_a_retargeted_character_stands_on_the_floor_in_blender(tmp_path):
    """The bundled model's grounded dance on a Mixamo-named character (centimetre armature, its
    own proportions, a sole 3 cm under its toe joints), imported by Blender's glTF importer: its
    mesh's lowest vertex is within 2 cm of the floor in at least 80 % of frames (issue 32)."""
    import json
    import shutil
    import subprocess
    import sys

    import danceanyway

    blender = shutil.which("blender")
    if blender is None:
        pytest.skip("needs Debian's blender (apt install blender python3-numpy)")
    sys.path.insert(0, str(Path(__file__).parent))
    from fixtures.characters import MIXAMO, make_character

    character = make_character(tmp_path / "mixamo.glb", names=MIXAMO, prefix="mixamorig:", armature_scale=0.01,
                               soles=True)
    song = Path(danceanyway.__file__).parent / "assets" / "example.wav"
    dance = danceanyway.generate(song, seed=0, fps=30, end=10.0, genre="house")
    out = danceanyway.retarget(dance, onto=character, out=tmp_path / "dancing.glb")
    report = tmp_path / "lowest.json"
    done = subprocess.run([blender, "-b", "--factory-startup", "--python",
                           str(Path(__file__).parent / "blender" / "lowest_vertex.py"), "--", str(out), "30",
                           str(report), "danceanyway"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and report.exists(), done.stderr[-2000:]
    lowest = np.asarray(json.loads(report.read_text())["lowest"])
    assert len(lowest) >= 290
    assert np.mean(np.abs(lowest) <= 0.02) >= 0.8, np.percentile(lowest, [5, 50, 95])


@pytest.mark.parametrize("genre", ["street-jazz", "krump"])
def test_the_grounded_feet_move_smoothly_between_the_model_frames(genre):
    """At 60 fps (6 output frames per model frame) a free foot moves as smoothly as the
    networks' own: the model frames once had a rule of their own for a free foot under a
    lowered pelvis, and every 6th frame popped (the toes' velocity about the pelvis reversed
    in 15 % of frames, at 4 m/s)."""
    import danceanyway

    song = Path(danceanyway.__file__).parent / "assets" / "example.wav"
    dance = danceanyway.generate(song, seed=0, fps=60, end=12.0, genre=genre)
    joints = dance.joints.astype(np.float64)
    for side in ("left", "right"):
        toe = joints[:, JOINT_INDEX[f"{side}_foot"]] - joints[:, 0]
        v = np.diff(toe, axis=0)
        speed = np.linalg.norm(v, axis=-1)
        moving = (speed[1:] > 1e-4) & (speed[:-1] > 1e-4)
        cosine = np.sum(v[1:] * v[:-1], axis=-1)[moving] / (speed[1:] * speed[:-1])[moving]
        assert np.mean(cosine < -0.5) < 0.02, (side, np.mean(cosine < -0.5))
