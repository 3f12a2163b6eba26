"""Time the character exports of a 3-minute dance: glb, vrma, retarget, and their file sizes.

Usage: python benchmarks/bench_export.py [--seconds 180] [--fps 30] [--repeats 3]
Prints one table (best of --repeats, the whole write: build, pack and the atomic file) and the
machine it ran on. The dance is synthetic (every joint turning, the pelvis circling): the cost
depends on the frame count only.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from danceanyway import retarget
from danceanyway.dance import Dance
from danceanyway.skeleton import forward_kinematics, joints_to_bones

from _machine import best_of, machine_line  # benchmarks/_machine.py


def long_dance(seconds: float, fps: int) -> Dance:
    """A dance of ``seconds``: smooth turns of every joint, the pelvis circling (the cost depends
    on the frame count only)."""
    frames = int(seconds * fps)
    t = np.arange(frames) / fps
    rng = np.random.default_rng(0)
    rotations = rng.uniform(0.1, 0.4, (24, 3)) * np.sin(2 * np.pi * rng.uniform(0.3, 1.5, (24, 3)) * t[:, None, None])
    root = np.stack([np.sin(0.3 * t), 0.93 + 0.03 * np.sin(4 * t), np.cos(0.3 * t)], axis=1)
    joints = forward_kinematics(rotations, root)
    bones, _ = joints_to_bones(joints)
    return Dance(joints=joints, fps=fps, bones=bones, root=root, model_fps=fps, beat_times=np.zeros(0),
                 rotations=rotations, metadata={"fps": fps, "duration": seconds})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=180.0)
    parser.add_argument("--fps", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    dance = long_dance(args.seconds, args.fps)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        character = dance.save(tmp / "character.glb")  # the mannequin, as a user's character
        jobs = {
            "glb (skeleton + mannequin + animation)": lambda: dance.save(tmp / "d.glb", overwrite=True),
            "vrma (T-pose rig, retargeted)": lambda: dance.save(tmp / "d.vrma", overwrite=True),
            "retarget onto a .glb character": lambda: retarget(dance, onto=character, out=tmp / "r.glb", overwrite=True),
        }
        outputs = {"glb (skeleton + mannequin + animation)": "d.glb", "vrma (T-pose rig, retargeted)": "d.vrma",
                   "retarget onto a .glb character": "r.glb"}
        print(f"{args.seconds:g} s dance at {args.fps} fps ({len(dance.joints)} frames); {machine_line()}\n")
        print("| export | seconds (best of %d) | file size |" % args.repeats)
        print("|---|---:|---:|")
        for name, job in jobs.items():
            seconds = best_of(job, args.repeats)
            size = (tmp / outputs[name]).stat().st_size / 2**20
            print(f"| {name} | {seconds:.2f} | {size:.1f} MB |")


if __name__ == "__main__":
    main()
