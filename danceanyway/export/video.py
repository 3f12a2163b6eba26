"""Stick-figure .mp4 of a dance: frames drawn by Pillow, piped to the ffmpeg of imageio-ffmpeg.

The skeleton is projected by a fixed camera that follows the dancer and drawn as lines at twice
the size, then averaged down (a stick figure needs no 3D plotting library: matplotlib's 3D axes
cost 14-30 ms a frame, this 2-3). Frames go to ffmpeg's stdin as raw RGB while ffmpeg encodes
the ones before (its own process, on the other core), the music is muxed in the same pass, and
the output duration is cut to the dance's (``-t``), so a longer song never extends the video. The file appears atomically: ffmpeg writes a temp file that is renamed.

Shape legend: n frames, j = 24 joints.
"""

from __future__ import annotations

import numbers
import os
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import imageio_ffmpeg
import numpy as np
from tqdm import tqdm

from ..errors import AudioError, ConfigError, MotionFormatError
from ..io import atomic_path, check_writable
from ..skeleton import JOINT_NAMES, NUM_JOINTS, PARENTS

_LEFT, _RIGHT, _CENTRE = "#1f77b4", "#d62728", "#404040"
_GRID_STEP = 0.5  # metres between floor grid lines
_VIEW_HALF = 1.0  # half width of the visible floor around the dancer, metres
_HEIGHT = 1.9  # metres of air shown above the floor


def _bone_colour(child: int) -> str:
    name = JOINT_NAMES[child]
    return _LEFT if name.startswith("left") else _RIGHT if name.startswith("right") else _CENTRE


def _check_inputs(path: Path, joints: np.ndarray, fps: float, audio_path: str | os.PathLike | None,
                  audio_start: float, size: tuple[int, int], overwrite: bool) -> np.ndarray:
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[1:] != (NUM_JOINTS, 3) or len(joints) == 0:
        raise MotionFormatError(f"render_video: joints must have shape (n>0, 24, 3), got {joints.shape}")
    if not np.all(np.isfinite(joints)):
        raise MotionFormatError("render_video: joints contain NaN or infinite values")
    if not (isinstance(fps, numbers.Real) and np.isfinite(fps) and fps > 0):
        raise ConfigError(f"render_video: fps must be > 0, got {fps!r}")
    if (len(size) != 2 or any(not isinstance(s, (int, np.integer)) or s < 64 or s % 2 for s in size)):
        raise ConfigError(f"render_video: size must be two even ints >= 64 (width, height), got {size!r}")
    if audio_path is not None and not Path(audio_path).is_file():
        raise AudioError(f"{audio_path}: audio file not found")
    if not (np.isfinite(audio_start) and audio_start >= 0):
        raise ConfigError(f"render_video: audio_start must be >= 0 seconds, got {audio_start!r}")
    check_writable(path, overwrite=overwrite)
    return joints


def _smooth(x: np.ndarray, width: int) -> np.ndarray:
    """Moving average along frames with edge padding: a camera that does not shake with steps."""
    if width <= 1 or len(x) < 2:
        return x
    pad = width // 2
    xp = np.pad(x, ((pad, pad), (0, 0)), mode="edge")
    kernel = np.ones(width) / width
    return np.stack([np.convolve(xp[:, c], kernel, mode="valid")[: len(x)] for c in range(x.shape[1])], axis=1)


#: The camera: elevation and azimuth of the eye about the dancer (degrees; the azimuth from +x
#: towards -z, as matplotlib's ``view_init(elev=12, azim=-70)`` on the data's (x, -z, y)), its
#: distance (m) and the height it looks at; the picture holds ``_HEIGHT`` m of air above the floor.
_ELEVATION, _AZIMUTH = 12.0, -70.0
_DISTANCE, _LOOK_HEIGHT = 4.0, 0.85
_SUPERSAMPLE = 2  # the figure drawn at twice the size and averaged down: smooth edges, no antialiasing library


class _StickFigure:
    """The stick-figure scene: a floor grid around the dancer, the bones' shadow on the floor,
    the bones (left blue, right red, centre grey), the head, the time and a title.

    Drawn by Pillow's ImageDraw on a projected skeleton: a stick figure needs no 3D plotting
    library. The grid and the text are drawn at the picture's size; the figure and its shadow
    at twice the size inside their own bounding box, averaged down and pasted: smooth edges
    for a few milliseconds a frame (matplotlib's 3D axes took 14-30 ms; docs/benchmarks.md).
    """

    def __init__(self, *, size: tuple[int, int], title: str | None) -> None:
        from PIL import Image, ImageDraw, ImageFont  # Pillow (matplotlib's own dependency): only when rendering

        self._image_module, self._draw_module = Image, ImageDraw
        self.size = (int(size[0]), int(size[1]))
        self.title = title or None
        scale = min(self.size) / 480.0
        self._bone_width = max(2, int(round(4.2 * scale * _SUPERSAMPLE)))  # at the figure's size
        self._grid_width = max(1, int(round(1.1 * scale)))
        self._head_radius = max(2, int(round(6.2 * scale * _SUPERSAMPLE)))
        self._font = ImageFont.load_default(size=max(7, int(round(12 * scale))))
        self._title_font = ImageFont.load_default(size=max(7, int(round(15 * scale))))
        elev, azim = np.radians(_ELEVATION), np.radians(_AZIMUTH)
        eye = np.array([np.cos(elev) * np.cos(azim), np.sin(elev), -np.cos(elev) * np.sin(azim)])
        right = np.cross(np.array([0.0, 1.0, 0.0]), eye)
        right /= np.linalg.norm(right)
        self._axes = np.stack([right, np.cross(eye, right), eye])  # camera x (right), y (up), z (back)
        self._eye = eye
        # The framing: the floor under the dancer 5 % above the bottom, a head at 1.55 m 27 %
        # below the top (as the matplotlib frames had them).
        self._focal, self._horizon = 1.0, 0.0
        floor, head = self._project(np.array([[0.0, 0.0, 0.0], [0.0, 1.55, 0.0]]), np.array([0.0, _LOOK_HEIGHT, 0.0]))[:, 1]
        self._focal = (0.95 - 0.27) * self.size[1] / (floor - head)
        self._horizon = 0.95 * self.size[1] - self._focal * floor
        self.groups = {c: np.array([j for j in range(1, NUM_JOINTS) if _bone_colour(j) == c])
                       for c in (_LEFT, _RIGHT, _CENTRE)}

    def _project(self, points: np.ndarray, target: np.ndarray) -> np.ndarray:
        """World points (m, 3) -> picture pixels (m, 2), the camera looking at ``target``."""
        cam = (points - (target + _DISTANCE * self._eye)) @ self._axes.T
        depth = np.maximum(-cam[:, 2], 1e-3)
        u = self.size[0] / 2 + self._focal * cam[:, 0] / depth
        v = self._horizon - self._focal * cam[:, 1] / depth
        return np.stack([u, v], axis=1)

    @staticmethod
    def _lines(draw: Any, a: np.ndarray, b: np.ndarray, colour: str, width: int) -> None:
        for x0, y0, x1, y1 in np.concatenate([a, b], axis=1).tolist():
            draw.line((x0, y0, x1, y1), fill=colour, width=width)

    @staticmethod
    def _dots(draw: Any, points: np.ndarray, colour: str, radius: float) -> None:
        """Round ends and joints: a disc at each point."""
        for x, y in points.tolist():
            draw.ellipse((x - radius, y - radius, x + radius, y + radius), fill=colour)

    def _grid(self, draw: Any, centre: np.ndarray, target: np.ndarray) -> None:
        cx, cz = centre
        lo_x, hi_x, lo_z, hi_z = cx - _VIEW_HALF, cx + _VIEW_HALF, cz - _VIEW_HALF, cz + _VIEW_HALF
        xs = np.arange(np.ceil(lo_x / _GRID_STEP), np.floor(hi_x / _GRID_STEP) + 1) * _GRID_STEP
        zs = np.arange(np.ceil(lo_z / _GRID_STEP), np.floor(hi_z / _GRID_STEP) + 1) * _GRID_STEP
        starts = [(x, 0.0, lo_z) for x in xs] + [(lo_x, 0.0, z) for z in zs]
        ends = [(x, 0.0, hi_z) for x in xs] + [(hi_x, 0.0, z) for z in zs]
        if starts:
            self._lines(draw, self._project(np.array(starts), target), self._project(np.array(ends), target),
                        "#c8c8c8", self._grid_width)

    def _figure(self, image: Any, pixels: np.ndarray, shadow: np.ndarray, depth: np.ndarray) -> None:
        """The shadow, the bones and the head, at twice the size inside their bounding box."""
        k = _SUPERSAMPLE
        pad = self._bone_width + self._head_radius
        both = np.concatenate([pixels, shadow])
        x0, y0 = np.maximum(np.floor(both.min(axis=0)) - pad, 0).astype(int)
        x1, y1 = np.minimum(np.ceil(both.max(axis=0)) + pad, self.size).astype(int)
        if x1 <= x0 or y1 <= y0:
            return  # the figure is out of the picture
        box = (int(x0), int(y0), int(x1), int(y1))
        fine = image.crop(box).resize(((box[2] - box[0]) * k, (box[3] - box[1]) * k), self._image_module.NEAREST)
        draw = self._draw_module.Draw(fine)
        origin = np.array(box[:2], dtype=np.float64)
        pixels, shadow = (pixels - origin) * k, (shadow - origin) * k
        parents = np.array(PARENTS)
        child = np.arange(1, NUM_JOINTS)
        self._lines(draw, shadow[parents[child]], shadow[child], "#b4b4b4", self._bone_width)
        for colour in sorted(self.groups, key=lambda c: depth[self.groups[c]].mean()):  # nearer: later
            js = self.groups[colour]
            self._lines(draw, pixels[parents[js]], pixels[js], colour, self._bone_width)
            self._dots(draw, pixels[np.union1d(parents[js], js)], colour, self._bone_width / 2.0)
        self._dots(draw, pixels[JOINT_NAMES.index("head"):][:1], _CENTRE, self._head_radius)
        image.paste(fine.reduce(k), box[:2])

    def frame(self, joints: np.ndarray, centre: np.ndarray, seconds: float) -> bytes:
        """Draw one pose (24, 3) y-up, the camera centred on ``centre`` (x, z); return RGB bytes."""
        joints = np.asarray(joints, dtype=np.float64)
        image = self._image_module.new("RGB", self.size, "white")
        draw = self._draw_module.Draw(image)
        target = np.array([centre[0], _LOOK_HEIGHT, centre[1]])
        self._grid(draw, np.asarray(centre, dtype=np.float64), target)
        shadow = joints.copy()
        shadow[:, 1] = 0.0
        self._figure(image, self._project(joints, target), self._project(shadow, target), (joints - target) @ self._eye)
        draw.text((0.02 * self.size[0], 0.98 * self.size[1]), f"{seconds:6.2f} s", fill="#606060", font=self._font,
                  anchor="ld")
        if self.title:
            draw.text((self.size[0] / 2, 0.015 * self.size[1]), self.title, fill="black", font=self._title_font,
                      anchor="ma")
        return image.tobytes()


def render_video(path: str | os.PathLike, *, joints: np.ndarray, fps: float,
                 audio_path: str | os.PathLike | None = None, audio_start: float = 0.0,
                 title: str | None = None, overwrite: bool = False,
                 size: tuple[int, int] = (640, 480), progress: bool = False) -> Path:
    """Render a dance as a stick-figure H.264 .mp4, optionally with its music.

    Parameters
    ----------
    path : str or PathLike
        Output file (MP4 container whatever the suffix).
    joints : np.ndarray [shape=(n, 24, 3)]
        Joint positions in metres, y-up, floor at y = 0.
    fps : float
        Frame rate of ``joints``; the video has the same rate and lasts ``n / fps`` seconds.
    audio_path : str or PathLike, optional
        Music to mux (any format ffmpeg reads), starting ``audio_start`` seconds in; cut to the
        dance's duration.
    title : str, optional
        Text above the figure.
    overwrite : bool
        Replace an existing ``path``; otherwise :class:`OutputExistsError`.
    size : (int, int)
        Width and height in pixels, even, >= 64.
    progress : bool
        Show a tqdm bar over frames.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    joints = _check_inputs(path, joints, fps, audio_path, audio_start, size, overwrite)
    with atomic_path(path, suffix=".mp4", overwrite=overwrite) as tmp:
        encode_video(tmp, joints=joints, fps=fps, audio_path=audio_path, audio_start=audio_start,
                     title=title, size=size, progress=progress, name=path)
    return path


#: x264's veryfast preset with a cheaper motion search (diamond, no subpixel refinement, no
#: trellis, one reference, one B-frame, a short lookahead): a flat-coloured stick figure needs
#: no more, and the encoder, now the slower half of the work, takes about half the time for a
#: file ~1.4x the size (docs/benchmarks.md#video-issue-35).
_X264 = "me=dia:subme=0:trellis=0:ref=1:bframes=1:rc-lookahead=5"


def _widen_pipe(pipe: Any) -> None:
    """A 1 MiB pipe to ffmpeg where Linux allows it (a frame is ~0.9 MB; the default 64 KiB pipe
    costs a context switch every 64 KiB, ~15 % of the time). Elsewhere, or if refused, as it is."""
    try:
        import fcntl

        fcntl.fcntl(pipe.fileno(), getattr(fcntl, "F_SETPIPE_SZ", 1031), 1 << 20)
    except (ImportError, OSError, ValueError):
        pass


def encode_video(target: Path, *, joints: np.ndarray, fps: float, audio_path: str | os.PathLike | None,
                 audio_start: float, title: str | None, size: tuple[int, int] = (640, 480),
                 progress: bool = False, name: Path | None = None) -> None:
    """Render into ``target`` directly (arguments as :func:`render_video`, already checked).

    An interruption (Ctrl-C, SIGTERM) kills ffmpeg at once: it would otherwise wait for the rest
    of its input forever.
    """
    name = name or target
    n = len(joints)
    centre = _smooth(joints[:, 0, [0, 2]], max(1, int(round(fps * 0.5))))
    scene = _StickFigure(size=size, title=title)
    width, height = scene.size
    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error",
           "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}", "-r", f"{float(fps):g}", "-i", "-"]
    if audio_path is not None:
        cmd += ["-ss", f"{audio_start:.6f}", "-i", str(audio_path), "-map", "0:v:0", "-map", "1:a:0",
                "-c:a", "aac", "-b:a", "128k"]
    cmd += ["-c:v", "libx264", "-preset", "veryfast", "-x264-params", _X264, "-crf", "23", "-pix_fmt", "yuv420p",
            "-t", f"{n / fps:.6f}", "-movflags", "+faststart", "-f", "mp4", str(target)]
    with tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=err)
        _widen_pipe(proc.stdin)
        try:
            for i in tqdm(range(n), desc="render", unit="frame", disable=not progress, leave=False):
                proc.stdin.write(scene.frame(joints[i], centre[i], i / fps))  # type: ignore[union-attr]
            proc.stdin.close()  # type: ignore[union-attr]
        except BrokenPipeError:
            pass  # ffmpeg exited early; its message is reported below
        except BaseException:
            proc.kill()
            proc.wait()
            raise
        rc = proc.wait()
        if rc != 0:
            err.seek(0)
            message = err.read().decode("utf-8", "replace").strip().splitlines()[-3:]
            detail = " | ".join(message) or f"exit code {rc}"
            if audio_path is not None:
                raise AudioError(f"{audio_path}: ffmpeg could not encode {name} with this audio: {detail}")
            raise RuntimeError(f"ffmpeg failed to encode {name}: {detail}")


def render_filmstrip(path: str | os.PathLike, rows: list[tuple[str, np.ndarray]], *, fps: float,
                     times: list[float], size: tuple[int, int] = (220, 240),
                     overwrite: bool = False) -> Path:
    """A PNG grid of stick-figure frames: one row per motion, one column per time.

    Parameters
    ----------
    rows : list of (label, joints (n, 24, 3))
        Motions at ``fps``, metres, y up; each frame is centred on its own pelvis.
    times : list of float
        Seconds of the columns; a time past a motion's end shows its last frame.
    """
    from PIL import Image, ImageDraw, ImageFont  # Pillow: only when rendering

    path = check_writable(Path(path), overwrite=overwrite)
    scene = _StickFigure(size=size, title=None)
    w, h = size
    label_w = 150
    grid = np.full((h * len(rows), label_w + w * len(times), 3), 255, dtype=np.uint8)
    for r, (label, joints) in enumerate(rows):
        joints = np.asarray(joints, dtype=np.float64)
        for c, t in enumerate(times):
            i = min(int(round(t * fps)), joints.shape[0] - 1)
            rgb = np.frombuffer(scene.frame(joints[i], joints[i, 0, [0, 2]], t), dtype=np.uint8)
            grid[r * h:(r + 1) * h, label_w + c * w:label_w + (c + 1) * w] = rgb.reshape(h, w, 3)
    image = Image.fromarray(grid)
    draw, font = ImageDraw.Draw(image), ImageFont.load_default(size=12)
    for r, (label, _) in enumerate(rows):  # the row labels, wrapped to the label column
        words, lines = str(label).split(), [""]
        for word in words:
            trial = f"{lines[-1]} {word}".strip()
            lines[-1:] = [trial] if draw.textlength(trial, font=font) <= label_w - 12 or not lines[-1] else [lines[-1], word]
        draw.multiline_text((8, r * h + h / 2), "\n".join(lines), fill="black", font=font, anchor="lm")
    with atomic_path(path) as tmp:
        image.save(tmp, format="PNG")
    return path
