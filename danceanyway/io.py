"""Atomic file output and overwrite protection, shared by every writer in the package.

Everything long-running (checkpoints, cache entries, dances) is written to a temporary file in
the destination folder and renamed into place, so an interrupted run never leaves a truncated
file behind: the destination either has the old content, the new content, or does not exist.

Temporary files are named ``.<destination name>.<random><suffix>`` (hidden, beside the
destination). Without ``overwrite`` the last step is a no-replace rename (a hard link, then the
temporary name is removed), so a file that appeared while we were writing is never replaced:
there is no window between "it does not exist" and the rename.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterator, Sequence

from .errors import OutputExistsError


def check_writable(path: str | os.PathLike, *, overwrite: bool) -> Path:
    """Raise :class:`OutputExistsError` if ``path`` exists and ``overwrite`` is false."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise OutputExistsError(f"{path}: already exists (pass --overwrite to replace it)")
    return path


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
    placed: list[Path] = []
    existed = {final for final in finals if final.exists()}
    try:
        for final, suffix in zip(finals, suffixes or [None] * len(finals)):
            final.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.", dir=final.parent,
                                       suffix=final.suffix if suffix is None else suffix)
            os.close(fd)
            temps.append(Path(tmp))
        yield temps
        for tmp, final in zip(temps, finals):
            _finish(tmp)
            _place(tmp, final, overwrite=overwrite)
            placed.append(final)
    except BaseException:
        for final in placed:
            if final not in existed:
                final.unlink(missing_ok=True)
        raise
    finally:
        for tmp in temps:
            tmp.unlink(missing_ok=True)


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


def _finish(tmp: Path) -> None:
    """Flush to disk and give the file the permissions a plain ``open()`` would (mkstemp: 0600)."""
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)


def _place(tmp: Path, final: Path, *, overwrite: bool) -> None:
    if overwrite:
        os.replace(tmp, final)
        return
    try:
        os.link(tmp, final)  # fails if final exists: the check and the rename are one step
    except FileExistsError:
        raise OutputExistsError(f"{final}: already exists (pass --overwrite to replace it)") from None
    except OSError:  # a filesystem without hard links: check, then rename
        if final.exists():
            raise OutputExistsError(f"{final}: already exists (pass --overwrite to replace it)") from None
        os.replace(tmp, final)
        return
    tmp.unlink()
