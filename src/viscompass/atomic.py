"""Atomic file writes: a temporary file in the target folder, then a rename.

A temporary file is named ``.NAME.PID.RANDOM.tmp`` after its target and the writing process; a
run killed before its rename (``kill -9``, power loss) leaves it behind, and the next atomic
write of the same target removes it once that process is gone (:func:`remove_stale_temporaries`).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterator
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
        remove_stale_temporaries(target)
        fd, tmp_name = tempfile.mkstemp(prefix=temporary_prefix(target), suffix=".tmp", dir=target.parent)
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


def temporary_prefix(target: Path) -> str:
    """The name prefix of this process's temporary files and folders for ``target``."""
    return f".{target.name}.{os.getpid()}."


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):  # another user's process, or not a pid: keep its file
        return True
    return True


def remove_stale_temporaries(target: str | Path, info: Callable[[str], object] | None = None) -> list[Path]:
    """Remove the temporary files and folders of ``target`` that killed runs left behind (their
    process is gone); the removed paths, each reported with an ``info`` line. A link is never followed."""
    target = Path(target)
    pattern = re.compile(rf"\.{re.escape(target.name)}\.(\d+)\.[^.]+\.tmp")
    try:
        candidates = list(target.parent.iterdir()) if target.parent.is_dir() else []
    except OSError:
        return []
    removed = []
    for path in candidates:
        match = pattern.fullmatch(path.name)
        if match is None or _pid_alive(int(match.group(1))):
            continue
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                path.unlink()
        if not os.path.lexists(path):
            removed.append(path)
            if info is not None:
                info(f"removed {path}, left by an interrupted run (process {match.group(1)} is gone)")
    return removed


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
