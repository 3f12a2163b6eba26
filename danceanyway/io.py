"""Atomic file output and overwrite protection, shared by every writer in the package.

Everything long-running (checkpoints, cache entries, dances) is written to a temporary file in
the destination folder and renamed into place, so an interrupted run never leaves a truncated
file behind: the destination either has the old content, the new content, or does not exist.

Temporary files are named ``.<destination name>.dancetmp-<random><suffix>`` (hidden, beside
the destination; :data:`TEMP_MARK` and :func:`own_temp` tell them from anything a user keeps
there, such as an editor's ``.song.npz.swp``) and hold an exclusive ``flock`` for as long as
their writer lives. A run killed
with SIGKILL (or a power cut) leaves its temporary files behind, unlocked: the next write to the
same destination, or :func:`remove_stale_temps` on its folder, deletes them, while a temporary
file still locked by a live writer is never touched. Without ``overwrite`` the last step is a no-replace rename (a hard link, then the
temporary name is removed), so a file that appeared while we were writing is never replaced:
there is no window between "it does not exist" and the rename.
"""

from __future__ import annotations

import contextlib
import errno
import glob
import hashlib
import json
import os
import re
import shutil
import stat
import tempfile
from pathlib import Path
from typing import Any, Iterator, Sequence

from .errors import ConfigError, DanceAnyWayError, DatasetError, OutputExistsError

#: What every temporary file of this package has after ``.<destination name>.`` (then 8 random
#: characters of ``tempfile`` and the suffix). The sweep removes nothing else.
TEMP_MARK = "dancetmp-"
#: The suffixes a temporary file may have besides its destination's own: a writer that lets a
#: library pick the format from the name (matplotlib's png, ffmpeg's mp4) names it. The sweep
#: matches exactly these names (:func:`own_temp`), so nothing else may be written.
TEMP_SUFFIXES = (".png", ".mp4")
_TEMP_RANDOM = re.compile(r"[a-z0-9_]{8}")

try:
    import fcntl
except ImportError:  # Windows: no flock; stale temporary files are then left for the user
    fcntl = None  # type: ignore[assignment]


def parse_json(text: str, *, where: str, error: type[Exception] = DatasetError) -> Any:
    """JSON from a file a user gave (``where`` names it): ``error`` for bad syntax, for a number
    of thousands of digits (Python refuses to parse it) and for nesting thousands deep (the
    parser's recursion), instead of an internal ValueError or RecursionError."""
    try:
        return json.loads(text)
    except RecursionError:
        raise error(f"{where} is not valid JSON (nested too deeply)") from None
    except ValueError as exc:  # JSONDecodeError, and the int digit limit
        raise error(f"{where} is not valid JSON ({' '.join(str(exc).split())[:200]})") from None


def read_json(path: str | os.PathLike, *, what: str, missing: str, name: str | None = None) -> Any:
    """The JSON in ``path``; :class:`DatasetError` naming the file if it is absent (``missing`` says
    what to do) or not readable JSON (``what`` names the kind of file). ``name`` is how the
    messages call it (default: its path; a Dance-with-Melody file goes by its sequence)."""
    path = Path(path)
    name = str(path) if name is None else name
    if not path.is_file():
        raise DatasetError(f"{name}: {missing}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise DatasetError(f"{name}: not a readable {what} ({exc})") from None
    return parse_json(text, where=f"{name}: {what}")


def check_writable(path: str | os.PathLike, *, overwrite: bool) -> Path:
    """Raise :class:`OutputExistsError` if ``path`` exists and ``overwrite`` is false."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise _exists(path)
    return path


def _exists(path: Path) -> OutputExistsError:
    return OutputExistsError(f"{path}: already exists (pass --overwrite to replace it)")


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM for the block, and deliver them when it ends.

    For C code that calls back into Python and swallows what the callback raises: libsndfile
    writing mp3 into a file object prints a Ctrl-C's traceback from its write callback and goes
    on, so the command would finish and exit 0. During the block a signal is only noted; after
    it the previous handlers are back and the noted signal is raised again, where it stops the
    command as anywhere else. Only around short work (encoding seconds of audio).
    """
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    noted: list[int] = []
    names = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, lambda signum, frame: noted.append(signum)) for s in names}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        if noted:
            signal.raise_signal(noted[0])


def as_path(value: Any, *, what: str) -> Path:
    """``value`` as a Path; :class:`ConfigError` naming ``what`` (e.g. "a motion file") unless it
    is a ``str`` or ``os.PathLike`` (a number or an array passed by mistake is one clear line)."""
    if isinstance(value, bool) or not isinstance(value, (str, os.PathLike)):
        raise ConfigError(f"expected a path to {what}, got a {type(value).__name__}")
    return Path(value)


def check_out_folder(path: str | os.PathLike, *, flag: str | None = None) -> Path:
    """``path`` as an output folder, checked before any work: :class:`OutputExistsError` if it,
    or a folder above it, exists and is not a folder. ``flag`` (``"-o"``, ``"--out"``) leads the
    message when the path came from the command line. The one home of this check."""
    out = Path(path)
    lead = f"{flag} {out}" if flag else str(out)
    for folder in (out, *out.parents):
        if folder.exists():
            if not folder.is_dir():
                what = "exists and is not a folder" if folder == out else f"{folder} is a file, not a folder"
                raise OutputExistsError(f"{lead}: {what}")
            break
    return out


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


@contextlib.contextmanager
def atomic_files(paths: Sequence[str | os.PathLike], *, overwrite: bool = True,
                 suffixes: Sequence[str | None] | None = None) -> Iterator[list[Path]]:
    """Yield one temporary path beside each of ``paths``; put them all in place if the block succeeds.

    All or nothing: if the block or any rename fails, the files already put in place by this
    call are removed again (a file that existed before and was replaced keeps the new content)
    and every temporary file is deleted.

    Parameters
    ----------
    paths : sequence of path
        Destinations.
    overwrite : bool
        Replace existing destinations; otherwise :class:`OutputExistsError` for one that exists
        at the moment of its rename, and nothing of this call is left.
    suffixes : sequence of str or None, optional
        Suffix of each temporary file; default the destination's, so libraries that pick a
        format from the file name (numpy, matplotlib, ffmpeg) see the right extension.
    """
    finals = [Path(p) for p in paths]
    temps: list[Path] = []
    locks: list[int] = []
    placed: list[Path] = []
    existed = {final for final in finals if final.exists()}
    try:
        for final, suffix in zip(finals, suffixes or [None] * len(finals)):
            if suffix not in (None, final.suffix, *TEMP_SUFFIXES):
                raise ValueError(f"atomic_files: temporary suffix {suffix!r} is neither {final.name}'s nor one of "
                                 f"TEMP_SUFFIXES, so a sweep would never remove it")
            final.parent.mkdir(parents=True, exist_ok=True)
            remove_stale_temps(final.parent, name=final.name)
            fd, tmp = _locked_temp(final, final.suffix if suffix is None else suffix)
            locks.append(fd)
            temps.append(tmp)
        yield temps
        for tmp, final in zip(temps, finals):
            _finish(tmp, final)
            _place(tmp, final, overwrite=overwrite)
            placed.append(final)
    except BaseException as exc:
        for final in placed:
            if final not in existed:
                final.unlink(missing_ok=True)
        _name_destinations(exc, temps, finals)
        raise
    finally:
        for tmp in temps:
            tmp.unlink(missing_ok=True)
        for fd in locks:
            os.close(fd)


def _name_destinations(exc: BaseException, temps: list[Path], finals: list[Path]) -> None:
    """Name the destination, not its hidden temporary file, in an error raised while writing it
    (an OSError's file names; this package's messages, which name the path they were given)."""
    pairs = [(str(t), str(f)) for t, f in zip(temps, finals)] + [(t.name, f.name) for t, f in zip(temps, finals)]
    if isinstance(exc, OSError):
        for tmp, final in pairs:
            if exc.filename == tmp:
                exc.filename = final
            if exc.filename2 == tmp:
                exc.filename2 = final
    elif isinstance(exc, DanceAnyWayError) and exc.args and isinstance(exc.args[0], str):
        text = exc.args[0]
        for tmp, final in pairs:
            text = text.replace(tmp, final)
        exc.args = (text, *exc.args[1:])


def _locked_temp(final: Path, suffix: str) -> tuple[int, Path]:
    """A new temporary file beside ``final``, locked for as long as ``fd`` stays open.

    Between ``mkstemp`` and ``flock`` a sweep by another process can take the still unlocked file
    for stale and delete it; then the name is ours no more, and we make another.
    """
    while True:
        fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.{TEMP_MARK}", dir=final.parent, suffix=suffix)
        if fcntl is None:
            return fd, Path(tmp)
        fcntl.flock(fd, fcntl.LOCK_EX)  # a fresh file: never blocks
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(tmp))
        except FileNotFoundError:
            same = False
        if same:
            return fd, Path(tmp)
        os.close(fd)


def own_temp(path: str | os.PathLike, *, name: str | None = None) -> bool:
    """Whether ``path`` is named exactly as this package's temporary files are (of destination
    ``name``, or of any): ``.<name>.dancetmp-<8 random characters><suffix>``, the suffix being
    the destination's own or one of :data:`TEMP_SUFFIXES`, and nothing after it (a user's
    ``.d.bvh.dancetmp-abcdefgh.bvh.keep`` is theirs)."""
    base = Path(path).name
    head, mark, rest = base.rpartition(f".{TEMP_MARK}")
    if not mark or not head.startswith(".") or len(head) < 2 or (name is not None and head != f".{name}"):
        return False
    suffix = Path(head[1:]).suffix
    return bool(_TEMP_RANDOM.fullmatch(rest[:8])) and rest[8:] in {suffix, *TEMP_SUFFIXES}


def remove_stale_temps(folder: str | os.PathLike, *, name: str | None = None) -> list[Path]:
    """Delete the temporary files a killed writer left in ``folder`` (of destination ``name``, or
    of any); returns them.

    Only regular files named by this package's writer (:func:`own_temp`) are candidates, so a
    user's ``.song.npz.swp``, ``.notes.txt`` or hidden folder is never touched; and a file
    whose lock a live writer still holds is kept.
    """
    folder = Path(folder)
    if fcntl is None or not folder.is_dir():
        return []
    pattern = f".{glob.escape(name)}.{TEMP_MARK}*" if name is not None else f".*.{TEMP_MARK}*"
    removed = []
    for candidate in folder.glob(pattern):
        try:
            if not own_temp(candidate, name=name) or not stat.S_ISREG(candidate.lstat().st_mode):
                continue
            fd = os.open(candidate, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            continue  # a live writer holds it
        else:
            candidate.unlink(missing_ok=True)
            removed.append(candidate)
        finally:
            os.close(fd)
    return removed


@contextlib.contextmanager
def removed_if_new_on_error(folder: str | os.PathLike) -> Iterator[Path]:
    """The block's output folder: if it did not exist before the block and the block fails on
    bad input (:class:`DanceAnyWayError`), it is removed again, so bad input leaves no partial
    output. A folder that existed is left as it is (a cache resumes), and so is a new one after
    an interruption (Ctrl-C): what was written stays, to be resumed."""
    folder = Path(folder)
    new = not os.path.lexists(folder)
    try:
        yield folder
    except DanceAnyWayError:
        if new and folder.is_dir() and not folder.is_symlink():
            shutil.rmtree(folder, ignore_errors=True)
        raise


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, suffix: str | None = None,
                overwrite: bool = True) -> Iterator[Path]:
    """:func:`atomic_files` for one destination: yield its temporary path."""
    with atomic_files([path], overwrite=overwrite, suffixes=[suffix]) as (tmp,):
        yield tmp


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def _finish(tmp: Path, final: Path) -> None:
    """Flush to disk and give the file its permissions (mkstemp's are 0600): those of the file
    it replaces, as ``cp`` and ``rsync`` keep them; else what a plain ``open()`` would give."""
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())
    try:
        mode = stat.S_IMODE(final.stat().st_mode) if final.is_file() else None
    except OSError:
        mode = None
    if mode is None:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    os.chmod(tmp, mode)


def _place(tmp: Path, final: Path, *, overwrite: bool) -> None:
    if overwrite:
        os.replace(tmp, final)
        return
    try:
        os.link(tmp, final)  # fails if final exists: the check and the rename are one step
    except FileExistsError:
        raise _exists(final) from None
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EMLINK):
            raise
        # a filesystem without hard links: check, then rename
        if final.exists():
            raise _exists(final) from None
        os.replace(tmp, final)
        return
    tmp.unlink()
