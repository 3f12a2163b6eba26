"""The result of every job: :class:`Dance`, a dance at an output frame rate with its bones,
rotations, beats and provenance; and :func:`dance_from_source`, any motion file as one."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .version import __version__
from .errors import ConfigError
from .io import as_path
from .motion import motion_bones, read_motion, write_motion
from .skeleton import bones_to_joints, bones_to_rotations, rigidify
from .config import OUTPUT_FPS


@dataclass
class Dance:
    """A generated dance.

    Attributes
    ----------
    joints : np.ndarray [shape=(m, 24, 3)] joint positions at ``fps``, metres, y-up.
    fps : int
        Output frame rate.
    bones : np.ndarray [shape=(n, 23, 3)] rigid unit bone directions at ``model_fps``.
    root : np.ndarray [shape=(n, 3)] pelvis positions at ``model_fps``.
    model_fps : int
    beat_times : np.ndarray [shape=(nb,)] music beats in seconds from the dance's start.
    rotations : np.ndarray [shape=(m, 24, 3)] local axis-angle rotations at ``fps``;
        ``forward_kinematics(rotations, joints[:, 0]) == joints``.
    metadata : dict
        JSON-able provenance: fps, model_fps, duration, checkpoint(+sha256), seed, seed_motion,
        package_version, music, start, end, beats ("detected" or "grid"), windows.
    timings : dict
        Seconds spent per stage (not saved; for benchmarks).
    """

    joints: np.ndarray
    fps: int
    bones: np.ndarray
    root: np.ndarray
    model_fps: int
    beat_times: np.ndarray
    rotations: np.ndarray
    metadata: dict[str, Any]
    timings: dict[str, float] = field(default_factory=dict, repr=False)

    @property
    def duration(self) -> float:
        """Seconds of dance."""
        return self.bones.shape[0] / self.model_fps

    def save(self, path: str | os.PathLike, *, overwrite: bool = False, figure: str = "sticks") -> Path:
        """Write the dance; the format follows the suffix (any of ``motion.writable_formats()``).

        Every writer goes through a temporary file and a rename, so ``path`` is never left
        half-written. Raises :class:`OutputExistsError` if it exists and ``overwrite`` is false.
        ``figure`` is what an ``.html`` page draws first: ``"sticks"`` or ``"mannequin"``.
        """
        return write_motion(path, self, overwrite=overwrite, figure=figure)


def dance_from_source(source: str | os.PathLike, *, fps: int = 30) -> Dance:
    """Any motion source (:func:`danceanyway.motion.read_motion`) as a :class:`Dance` at ``fps``, for export.

    The motion is resampled from its own rate (``floor(n * fps / rate)`` frames), made rigid
    on the SMPL rest skeleton and given its rotations, so every export format reproduces the
    same joints. ``bones``/``root`` are kept at ``fps`` (``model_fps = fps``). A
    Dance-with-Melody folder brings its song (``metadata["music"]``, ``"start"``), so the mp4
    plays it.
    """
    if not isinstance(fps, int) or isinstance(fps, bool) or fps not in OUTPUT_FPS:
        raise ConfigError(f"fps={fps!r}: expected one of {', '.join(map(str, OUTPUT_FPS))}")
    motion = read_motion(source)
    bones, root = motion_bones(motion, fps=fps)
    bones = rigidify(bones)
    joints = bones_to_joints(bones, root)
    metadata: dict[str, Any] = {
        "fps": fps, "model_fps": fps, "duration": bones.shape[0] / fps, "checkpoint_sha256": None,
        "seed": None, "package_version": __version__, "source": str(source),
        "source_fps": motion.fps, "frames": int(bones.shape[0]),
        "music": None if motion.music is None else str(motion.music),
        "start": motion.music_start if motion.music is not None else None,
    }
    return Dance(joints=joints, fps=fps, bones=bones, root=root, model_fps=fps,
                 beat_times=np.zeros(0), rotations=bones_to_rotations(bones), metadata=metadata)


def retarget(dance: Dance | str | os.PathLike, *, onto: str | os.PathLike, out: str | os.PathLike,
             bone_map: str | os.PathLike | None = None, fps: int = 30, overwrite: bool = False) -> Path:
    """Put a dance on a user's rigged character: ``out`` is the character, dancing.

    Parameters
    ----------
    dance : Dance or path
        A generated dance, or any motion source (:func:`dance_from_source` at ``fps``).
    onto : path
        The character: a ``.glb`` or ``.vrm`` with a skinned mesh. Its bones are found by their
        names (Mixamo, VRM, SMPL, Rigify ``.L``/``.R``) or by ``bone_map``.
    out : path
        ``.glb`` (or ``.vrm``): the character's meshes, materials and skins, its earlier
        animations, and the dance as the animation ``danceanyway``, written atomically.
    bone_map : path, optional
        JSON object {SMPL joint or VRM bone: the character's node name}.

    Raises
    ------
    MotionFormatError
        One line naming the file, before anything is written: an unreadable character, no
        skin, missing bones, a bone map naming bones the file lacks, more than one root.
    """
    from .io import atomic_path, check_out_folder, check_writable
    from .motion.character import CHARACTER_SUFFIXES, dance_onto, read_character

    out = as_path(out, what="an output file")
    if out.suffix.lower() not in CHARACTER_SUFFIXES:
        raise ConfigError(f"{out}: the retargeted character is written as .glb or .vrm, not {out.suffix!r}")
    check_out_folder(out.parent)  # a folder above it that is a file: one line now, not "File exists" later
    check_writable(out, overwrite=overwrite)
    character = read_character(onto, bone_map=bone_map)
    if not isinstance(dance, Dance):
        dance = dance_from_source(dance, fps=fps)
    data = dance_onto(character, dance)
    with atomic_path(out, overwrite=overwrite) as tmp:
        tmp.write_bytes(data)
    return out
