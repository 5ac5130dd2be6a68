"""Atomic writes: a kill at any moment leaves a file (or a folder) with its old content or its new one, never half.

Every file ind_sb3 replaces is written here: the run folder's files, checkpoints, evaluations, replays, videos,
boards, tuning's journal copies, the generated pages. What is written goes to a hidden temporary path beside the
target (``.<name>.tmp<pid>-<n><suffix>``: the same filesystem, so the final rename is atomic), is flushed to disk,
then renamed over the target. A writer killed before the rename leaves the stray temporary path and the target
intact. A finished file that only moves to another name (a resumed run's ``progress.csv`` kept as a part) goes
through the same rename, :func:`atomic_rename`.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

_serial = itertools.count()


def temporary_path(path: Path, suffix: str = "") -> Path:
    """A hidden path beside ``path``, unique to this call (process id and a counter), ending in ``suffix``
    (a writer that picks the format by the extension, such as matplotlib's or SB3's ``save``, needs it)."""
    return path.with_name(f".{path.name}.tmp{os.getpid()}-{next(_serial)}{suffix}")


def fsync_dir(directory: Path) -> None:
    """Make a rename in ``directory`` durable; best effort where a directory cannot be opened."""
    with contextlib.suppress(OSError):
        handle = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(handle)
        finally:
            os.close(handle)


def _fsync_file(path: Path) -> None:
    with open(path, "rb") as handle:
        os.fsync(handle.fileno())


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def atomic_rename(source: str | os.PathLike[str], target: str | os.PathLike[str], *, sync_dir: bool = False) -> None:
    """Give the finished file ``source`` the name ``target`` in one step: its content is flushed to disk, then it
    is renamed over ``target`` (:func:`os.replace`; both in one filesystem, e.g. a sibling). A kill leaves the file
    under one name or the other.

    :param sync_dir: also flush the rename itself (the target's directory) to disk
    """
    _fsync_file(Path(source))
    os.replace(source, target)
    if sync_dir:
        fsync_dir(Path(target).parent)


@contextlib.contextmanager
def atomic_path(
    path: str | os.PathLike[str], *, suffix: str = "", sync_dir: bool = False, mode: int | None = None
) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` for the block to write, a file or a folder; when the block ends,
    flush what it wrote to disk and rename it over ``path`` (a folder replaces an existing folder of that name).

    An exception in the block removes the temporary path and leaves ``path`` as it was.

    :param path: the target
    :param suffix: the temporary path's ending (see :func:`temporary_path`)
    :param sync_dir: also flush the rename itself (the target's directory) to disk, so that a power loss right
        after the call keeps the new content
    :param mode: permission bits of the new file (default: what a new file gets under the umask)
    """
    target = Path(path)
    tmp = temporary_path(target, suffix)
    try:
        yield tmp
        if tmp.is_dir():
            for inner in sorted(tmp.rglob("*")):
                if inner.is_file():
                    _fsync_file(inner)
            if target.exists():
                shutil.rmtree(target)
            os.rename(tmp, target)
        else:
            if mode is not None:
                os.chmod(tmp, mode)
            atomic_rename(tmp, target)
    except BaseException:
        _remove(tmp)
        raise
    if sync_dir:
        fsync_dir(target.parent)


def atomic_write_bytes(
    path: str | os.PathLike[str], data: bytes, *, sync_dir: bool = False, mode: int | None = None
) -> None:
    """Replace ``path`` with ``data`` atomically (:func:`atomic_path`; its ``sync_dir`` and ``mode``)."""
    with atomic_path(path, sync_dir=sync_dir, mode=mode) as tmp, open(tmp, "xb") as handle:
        handle.write(data)


def atomic_write_text(path: str | os.PathLike[str], text: str, *, sync_dir: bool = False) -> None:
    """:func:`atomic_write_bytes` for UTF-8 text."""
    atomic_write_bytes(path, text.encode(), sync_dir=sync_dir)
