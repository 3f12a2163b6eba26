"""The MotionMind reader (AIST++ street dance, ``.t2.json``): the bone map, the left/right
convention, the rate, the floor, and bad files."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from danceanyway.cli import main
from danceanyway.errors import MotionFormatError
from danceanyway.motion import motion_name, read_motion
from danceanyway.motion.formats.motionmind import hinge_check, toes_forward
from danceanyway.skeleton import JOINT_INDEX as J
from fixtures.motionmind import VRM_BONES, quat, write_clip, write_long_clip


def test_a_clip_reads_as_smpl_joints_facing_forward(tmp_path):
    path = write_clip(tmp_path, sway=0.0)
    motion = read_motion(path)
    assert motion.name == "gLO_sBM_cAll_d13_mLO2_ch01" == motion_name(path)
    assert motion.joints.shape == (120, 24, 3) and motion.fps == 60
    rest = motion.joints[0]
    assert rest[J["left_shoulder"], 0] > 0.1 > -0.1 > rest[J["right_shoulder"], 0]  # SMPL's left is +x
    assert rest[J["left_foot"], 2] > rest[J["left_ankle"], 2]  # the toes point forward (+z)
    assert rest[J["head"], 1] > rest[J["pelvis"], 1] > rest[J["left_knee"], 1]
    assert abs(np.percentile(motion.joints[..., 1].min(axis=1), 5)) < 1e-9  # the feet on the floor
    assert np.allclose(motion.joints[:, 0, [0, 2]], 0)  # the root does not travel in this data


def test_left_and_right_hinge_the_human_way(tmp_path):
    # In the file's frame the dancer faces -z with its left along -x: a knee that flexes sends
    # the shin to +z (behind), an upper arm turned -90 degrees about z is raised.
    poses = {"leftLowerLeg": quat([1, 0, 0], -0.8), "rightLowerLeg": quat([1, 0, 0], -0.8),
             "leftUpperArm": quat([0, 0, 1], -np.pi / 2)}
    joints = read_motion(write_clip(tmp_path, sway=0.0, poses=poses)).joints
    frame = joints[10]
    for side in ("left", "right"):
        assert frame[J[f"{side}_ankle"], 2] < frame[J[f"{side}_knee"], 2] - 0.1  # the shin goes back
    assert frame[J["left_elbow"], 1] > frame[J["left_shoulder"], 1] + 0.2  # the left arm is up
    assert abs(frame[J["left_elbow"], 0] - frame[J["left_shoulder"], 0]) < 0.02
    assert frame[J["right_elbow"], 0] < frame[J["right_shoulder"], 0] - 0.2  # the right one is out
    assert hinge_check(joints) == {"left": 1.0, "right": 1.0}
    assert toes_forward(joints) > 0.9


def test_doubled_frames_read_at_30_fps(tmp_path):
    path = write_clip(tmp_path, frames=121, doubled=True)
    motion = read_motion(path)
    assert motion.fps == 30 and len(motion.joints) == 61
    assert not np.allclose(motion.joints[1], motion.joints[2])


def test_convert_and_view_read_a_clip(tmp_path):
    path = write_clip(tmp_path / "clips")
    assert main(["convert", str(path), "-o", str(tmp_path / "out"), "--format", "npz,glb", "--quiet"]) == 0
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "gLO_sBM_cAll_d13_mLO2_ch01.glb", "gLO_sBM_cAll_d13_mLO2_ch01.npz"]
    assert main(["view", str(path), "-o", str(tmp_path / "v.html"), "--quiet"]) == 0


def _corrupt(data: dict, case: str):
    if case == "not JSON":
        return "{not json"
    if case == "missing bone":
        del data["bones"]["leftFoot"]
    elif case == "short bone":
        data["bones"]["head"] = data["bones"]["head"][:-4]
    elif case == "NaN":
        data["hips"][3] = float("nan")
    elif case == "text in numbers":
        data["bones"]["spine"][0] = "x"
    elif case == "bad n":
        data["n"] = "ten"
    elif case == "bad fps":
        data["fps"] = 0
    elif case == "zero quaternion":
        data["bones"]["neck"][:4] = [0, 0, 0, 0]
    elif case == "not an object":
        return "[1, 2, 3]"
    elif case == "quaternion 1e308":  # issue 33: RuntimeWarnings, then the output was named
        data["bones"]["neck"][:4] = [1e308, 1e308, 0, 0]
    elif case == "hips 1e300":
        data["hips"][3] = 1e300
    return json.dumps(data)


@pytest.mark.parametrize("case", ["not JSON", "missing bone", "short bone", "NaN", "text in numbers", "bad n",
                                  "bad fps", "zero quaternion", "not an object", "quaternion 1e308", "hips 1e300"])
def test_bad_clips_are_one_line_naming_the_file(tmp_path, case, recwarn):
    path = write_clip(tmp_path, frames=10)
    path.write_text(_corrupt(json.loads(path.read_text()), case))
    with pytest.raises(MotionFormatError) as err:
        read_motion(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value), str(err.value)
    assert [str(w.message) for w in recwarn] == []  # no numpy RuntimeWarning reaches the user


def test_a_huge_clip_is_refused_before_it_is_read(tmp_path):
    path = tmp_path / "gBR_sBM_cAll_d04_mBR1_ch02.t2.json"
    with open(path, "wb") as fh:
        fh.truncate(129 << 20)  # just over the cap (300 MB before it was lowered)
    with pytest.raises(MotionFormatError, match="MiB"):
        read_motion(path)


@pytest.mark.parametrize("compact", [False, True])
def test_a_clip_costs_a_few_times_its_numbers_in_memory(tmp_path, compact):
    """Issue 33: a clip took about 50 times its size (32 MB -> 1.8 GB), Python's json building an
    object for every number. The lists of numbers are now read straight into arrays: reading
    peaks under 3 times the numbers' float64 bytes, the joints under 5 (both were about 14 on a
    33 MB clip); the compact layout (two bytes a number) is the most numbers a byte can hold."""
    import tracemalloc

    from danceanyway.motion.formats.motionmind import read_clip

    read_motion(write_clip(tmp_path / "warm", frames=10))  # what a first read imports is not the clip's
    path = tmp_path / "gBR_sBM_cAll_d04_mBR1_ch02.t2.json"
    numbers = write_long_clip(path, frames=12_000, compact=compact) * 8
    tracemalloc.start()
    try:
        quats, hips, _ = read_clip(path)
        clip_peak = tracemalloc.get_traced_memory()[1]
        del quats, hips
        tracemalloc.reset_peak()
        joints = read_motion(path).joints
        motion_peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    frames = 6_000 if compact else 12_000  # the compact clip repeats every frame: read at 30 fps
    assert joints.shape == (frames, 24, 3) and np.isfinite(joints).all()
    assert clip_peak < 3 * numbers, (clip_peak / numbers, path.stat().st_size)
    assert motion_peak < 5 * numbers, (motion_peak / numbers, path.stat().st_size)


def _reference_clip(path) -> tuple[np.ndarray, np.ndarray]:
    """Quaternions (w, x, y, z, normalised) and hips, as Python's json reads the file."""
    data = json.loads(path.read_text())
    q = np.stack([np.reshape(data["bones"][b], (-1, 4)) for b in VRM_BONES], axis=1)
    q = np.concatenate([q[..., 3:], q[..., :3]], axis=-1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True), np.reshape(data["hips"], (-1, 3))


@pytest.mark.parametrize("layout", ["compact", "indented", "exponents", "strings that look like lists"])
def test_the_array_reader_reads_what_json_reads(tmp_path, layout):
    """The lists of numbers are read by a pattern, the rest by json: every layout JSON allows
    reads as Python's json reads it, and a list inside a string stays text."""
    from danceanyway.motion.formats.motionmind import read_clip

    path = write_clip(tmp_path, frames=30, seed=3)
    data = json.loads(path.read_text())
    if layout == "exponents":  # 1.2340E-01, 12.34e-2, -0, 0 and 1E+0: every number JSON allows
        forms = ("{:.4E}", "{:.2f}e-2", "{:.4e}")
        data["bones"] = {b: [forms[k % 3].format(v * (100 if k % 3 == 1 else 1)) for k, v in enumerate(q)]
                         for b, q in data["bones"].items()}
        data["hips"] = ["-0" if k % 3 == 0 else "1E+0" if k % 3 == 1 else "0" for k in range(len(data["hips"]))]
    if layout == "strings that look like lists":
        data["clip"] = 'a "quoted" [1, 2, 3] \\" [4]'
        data["names"] = {b: f"[{k}]" for k, b in enumerate(VRM_BONES)}
    text = {"compact": lambda d: json.dumps(d, separators=(",", ":")), "indented": lambda d: json.dumps(d, indent=3)}
    written = text.get(layout, json.dumps)(data)
    path.write_text(re.sub(r'"(-?[0-9][0-9.eE+-]*)"', r"\1", written) if layout == "exponents" else written)
    quats, hips, fps = read_clip(path)
    want_q, want_hips = _reference_clip(path)
    assert fps == 60 and np.array_equal(hips, want_hips)
    np.testing.assert_allclose(quats, want_q, rtol=0, atol=1e-15)


def test_a_clip_with_megabytes_outside_its_numbers_is_refused(tmp_path):
    path = write_clip(tmp_path, frames=10)
    data = json.loads(path.read_text())
    data["names"]["head"] = [["x"] * 10] * 60_000  # 2 MB of lists that are not numbers
    path.write_text(json.dumps(data))
    with pytest.raises(MotionFormatError, match=r"t2\.json: not a MotionMind clip \(\d+ MiB outside its lists of numbers"):
        read_motion(path)


def test_beat_phase_finds_where_the_motion_stops(tmp_path):
    from danceanyway.data.motionmind import beat_phase

    fps, bpm, first = 60, 100.0, 0.21
    period = 60 / bpm
    t = np.arange(600) / fps
    joints = np.zeros((600, 24, 3))
    joints[..., 0] = -0.2 * np.cos(np.pi * (t - first) / period)[:, None]  # speed 0 at first + k * period
    found, score = beat_phase(joints, bpm=bpm, fps=fps)
    assert abs(found - first) <= period / 30 + 1e-9 and score > 0.9


def test_prepare_caches_clips_with_their_own_music(tmp_path):
    from danceanyway.data.cache import prepare_cache, read_cache_index
    from danceanyway.data.motionmind import MotionMindDataset

    names = [f"gLO_sBM_cAll_d13_mLO2_ch0{k}" for k in range(1, 4)] + [f"gHO_sBM_cAll_d19_mHO0_ch0{k}" for k in range(1, 4)]
    for k, name in enumerate(names):
        write_clip(tmp_path / "clips", name, frames=240, seed=k, doubled=True)
    report = prepare_cache(tmp_path / "cache", {"motionmind": tmp_path / "clips"}, progress=False)
    index = read_cache_index(tmp_path / "cache")
    assert sorted(report.written) == sorted(names)
    for genre in ("gLO", "gHO"):  # stratified: one test clip per genre, the rest train
        assert sum(n.startswith(genre) for n in index["splits"]["test"]) == 1
        assert sum(n.startswith(genre) for n in index["splits"]["train"]) == 2
    tracks = sorted(p.name for p in (tmp_path / "cache" / "motionmind_music").iterdir())
    assert tracks == sorted(f"{n}.wav" for n in names)
    dataset = MotionMindDataset(tmp_path / "clips", tmp_path / "cache" / "motionmind_music")
    assert dataset.genre(names[0]) == "lock" and dataset.genre(names[-1]) == "house"
    again = prepare_cache(tmp_path / "cache", {"motionmind": tmp_path / "clips"}, progress=False)
    assert sorted(again.skipped) == sorted(names) and not again.written


def test_a_bad_clip_leaves_no_new_cache_behind(tmp_path):
    """A bad clip after a good one leaves no cache behind (the good clip's track included)."""
    from danceanyway.data.cache import prepare_cache
    from danceanyway.errors import DatasetError

    write_clip(tmp_path / "clips", "gLO_sBM_cAll_d13_mLO2_ch01", frames=240)  # a good clip, read first
    bad = write_clip(tmp_path / "clips", "gLO_sBM_cAll_d13_mLO2_ch02", frames=240)
    bad.write_text("{bad")
    with pytest.raises(DatasetError) as err:
        prepare_cache(tmp_path / "cache", {"motionmind": tmp_path / "clips"}, progress=False)
    assert str(bad) in str(err.value) and "\n" not in str(err.value)
    assert not (tmp_path / "cache").exists()
    (tmp_path / "kept").mkdir()  # a folder that was there (a cache being resumed) stays
    with pytest.raises(DatasetError):
        prepare_cache(tmp_path / "kept", {"motionmind": tmp_path / "clips"}, progress=False)
    assert (tmp_path / "kept").is_dir()


def test_a_clip_with_a_foreign_name_is_refused(tmp_path):
    from danceanyway.data.cache import prepare_cache
    from danceanyway.errors import DatasetError

    write_clip(tmp_path / "clips", "my_dance")
    with pytest.raises(DatasetError, match="my_dance.t2.json: .*not an AIST\\+\\+ sequence name"):
        prepare_cache(tmp_path / "cache", {"motionmind": tmp_path / "clips"}, progress=False)
    assert not (tmp_path / "cache").exists()
