"""Stick-figure .mp4 of a dance: matplotlib (Agg) frames piped to the ffmpeg of imageio-ffmpeg.

One figure and one set of line artists are built once and updated per frame (rebuilding 3D
axes per frame is ~10x slower). Frames go to ffmpeg's stdin as raw RGB, the music is muxed in
the same pass, and the output duration is cut to the dance's (``-t``), so a longer song never
extends the video. The file appears atomically: ffmpeg writes a temp file that is renamed.

Shape legend: n frames, j = 24 joints.
"""

from __future__ import annotations

import numbers
import os
import subprocess
import tempfile
from pathlib import Path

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


class _StickFigure:
    """A reusable matplotlib scene: bones, their shadow on the floor, a floor grid, a title.

    Bones of one colour share a single line artist, segments separated by NaN: drawing cost
    grows with the number of artists, not of segments.
    """

    def __init__(self, *, size: tuple[int, int], title: str | None) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # matplotlib: only when rendering
        from matplotlib.figure import Figure

        dpi = 100
        self.fig = Figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_axes((0.0, -0.06, 1.0, 1.06 if not title else 1.0), projection="3d")
        ax = self.ax
        ax.set_axis_off()
        ax.view_init(elev=12.0, azim=-70.0)
        ax.set_box_aspect((1.0, 1.0, _HEIGHT / (2 * _VIEW_HALF)), zoom=1.45)
        self.groups = {c: [j for j in range(1, NUM_JOINTS) if _bone_colour(j) == c] for c in (_LEFT, _RIGHT, _CENTRE)}
        self.grid = ax.plot([], [], [], color="#c8c8c8", lw=0.8)[0]
        self.shadow = ax.plot([], [], [], color="#b4b4b4", lw=3.0, solid_capstyle="round")[0]
        self.bones = {c: ax.plot([], [], [], color=c, lw=3.0, solid_capstyle="round")[0] for c in self.groups}
        self.head = ax.plot([], [], [], "o", color=_CENTRE, ms=9)[0]
        self.time = self.fig.text(0.02, 0.02, "", fontsize=9, color="#606060")
        if title:
            self.fig.suptitle(title, fontsize=11, y=0.985)

    @staticmethod
    def _segments(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Polyline through segments a[i] -> b[i], NaN-separated: (3 * len(a), 3)."""
        out = np.full((len(a), 3, a.shape[-1]), np.nan)
        out[:, 0], out[:, 1] = a, b
        return out.reshape(-1, a.shape[-1])

    def frame(self, joints: np.ndarray, centre: np.ndarray, seconds: float) -> bytes:
        """Draw one pose (24, 3) y-up, the camera centred on ``centre`` (x, z); return RGB bytes."""
        # Data y-up (x, y, z) -> matplotlib z-up (x, -z, y): a rotation, so no mirroring.
        p = np.stack([joints[:, 0], -joints[:, 2], joints[:, 1]], axis=1)
        cx, cy = centre[0], -centre[1]
        lo_x, hi_x, lo_y, hi_y = cx - _VIEW_HALF, cx + _VIEW_HALF, cy - _VIEW_HALF, cy + _VIEW_HALF
        ax = self.ax
        ax.set_xlim(lo_x, hi_x)
        ax.set_ylim(lo_y, hi_y)
        ax.set_zlim(0.0, _HEIGHT)
        xs = np.arange(np.ceil(lo_x / _GRID_STEP), np.floor(hi_x / _GRID_STEP) + 1) * _GRID_STEP
        ys = np.arange(np.ceil(lo_y / _GRID_STEP), np.floor(hi_y / _GRID_STEP) + 1) * _GRID_STEP
        starts = np.concatenate([np.stack([xs, np.full_like(xs, lo_y)], 1), np.stack([np.full_like(ys, lo_x), ys], 1)])
        ends = np.concatenate([np.stack([xs, np.full_like(xs, hi_y)], 1), np.stack([np.full_like(ys, hi_x), ys], 1)])
        g = self._segments(starts, ends)
        self.grid.set_data_3d(g[:, 0], g[:, 1], np.where(np.isnan(g[:, 0]), np.nan, 0.0))
        child = np.arange(1, NUM_JOINTS)
        parent = np.array(PARENTS[1:])
        sh = self._segments(p[parent], p[child])
        self.shadow.set_data_3d(sh[:, 0], sh[:, 1], np.where(np.isnan(sh[:, 0]), np.nan, 0.0))
        for colour, line in self.bones.items():
            js = np.array(self.groups[colour])
            seg = self._segments(p[np.array(PARENTS)[js]], p[js])
            line.set_data_3d(seg[:, 0], seg[:, 1], seg[:, 2])
        head = JOINT_NAMES.index("head")
        self.head.set_data_3d(p[head:head + 1, 0], p[head:head + 1, 1], p[head:head + 1, 2])
        self.time.set_text(f"{seconds:6.2f} s")
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3].tobytes()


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
    width, height = scene.canvas.get_width_height()
    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error",
           "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}", "-r", f"{float(fps):g}", "-i", "-"]
    if audio_path is not None:
        cmd += ["-ss", f"{audio_start:.6f}", "-i", str(audio_path), "-map", "0:v:0", "-map", "1:a:0",
                "-c:a", "aac", "-b:a", "128k"]
    cmd += ["-c:v", "libx264", "-preset", "veryfast", "-crf", "23", "-pix_fmt", "yuv420p",
            "-t", f"{n / fps:.6f}", "-movflags", "+faststart", "-f", "mp4", str(target)]
    with tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=err)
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
    from matplotlib.image import imsave  # matplotlib: only when rendering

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
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # matplotlib: only when rendering
    from matplotlib.figure import Figure

    # Row labels, drawn once as a strip of text.
    fig = Figure(figsize=(label_w / 100, h * len(rows) / 100), dpi=100)
    FigureCanvasAgg(fig)
    for r, (label, _) in enumerate(rows):
        fig.text(0.05, 1 - (r + 0.5) / len(rows), label, fontsize=9, va="center", wrap=True)
    fig.canvas.draw()
    grid[:, :label_w] = np.asarray(fig.canvas.buffer_rgba())[: h * len(rows), :label_w, :3]
    with atomic_path(path) as tmp:
        imsave(tmp, grid, format="png")
    return path
