"""Atomic file writes: a temporary file in the target folder, then a rename."""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from .errors import ViscompassError


@contextlib.contextmanager
def atomic_writer(path: str | Path, mode: str = "wb", **kwargs: Any) -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path``; on success rename it over ``path``.

    On an exception the temporary file is removed and ``path`` is left untouched; a file
    system error becomes a :class:`ViscompassError` that names ``path``.
    """
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
        os.fchmod(fd, _mode_for(target))  # mkstemp makes 0600; give the mode a plain open() would
    except OSError as exc:
        raise ViscompassError(f"cannot write {target}: {exc.strerror or exc}; check the folder and permissions") from exc
    try:
        with os.fdopen(fd, mode, **kwargs) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        if _is_folder(target):
            raise IsADirectoryError(21, "is a folder", str(target))
        os.replace(tmp_name, target)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_name)
        if isinstance(exc, OSError):
            raise ViscompassError(f"cannot write {target}: {exc.strerror or exc}; check the path and free space") from exc
        raise


def _is_folder(target: Path) -> bool:
    """Whether ``target`` itself is a folder (a link to one is replaced, like any link)."""
    try:
        return stat.S_ISDIR(os.lstat(target).st_mode)
    except OSError:
        return False


def _mode_for(target: Path) -> int:
    """The existing regular file's permission bits (not those of a link's target: the link is
    replaced, not written through), or 0666 less the umask for a new file."""
    try:
        info = os.lstat(target)
        if stat.S_ISREG(info.st_mode):
            return info.st_mode & 0o777
    except OSError:
        pass
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_writer(path, "wb") as handle:
        handle.write(data)
