"""Guards for hostile input: the pixel budget of decoded images and reading regular files only.

The pixel budget is the most pixels an image may declare in its header before it is decoded
(:func:`max_pixels`): :data:`MAX_PIXELS` when a program sets it, else the environment variable
``VISCOMPASS_MAX_PIXELS``, else :data:`DEFAULT_MAX_PIXELS` (40 megapixels, about 160 MB of BGRA
pixels, which a robot computer holds). OpenCV's own cap (``OPENCV_IO_MAX_IMAGE_PIXELS``, read
once when ``cv2`` is imported) is set to the same budget when this module is imported before
``cv2`` (``import viscompass`` does), unless the environment already gives it.

:func:`read_regular_file` opens a path only when it is a regular file (a FIFO would block the
reader forever, a device would never end), with a bound on its size.
"""

from __future__ import annotations

import errno
import itertools
import os
import re
import stat
from pathlib import Path
from typing import Any

from .errors import InvalidImageError, ViscompassError

#: The pixel budget when neither :data:`MAX_PIXELS` nor ``VISCOMPASS_MAX_PIXELS`` gives one.
DEFAULT_MAX_PIXELS = 40_000_000

#: The environment variable that sets the pixel budget (a positive integer: pixels).
MAX_PIXELS_ENV = "VISCOMPASS_MAX_PIXELS"

#: The pixel budget set by a program (``viscompass.inputs.MAX_PIXELS = 100_000_000``);
#: ``None``: the environment variable or the default. OpenCV's cap stays at its import-time value.
MAX_PIXELS: int | None = None

#: The environment variable OpenCV reads (once, when ``cv2`` is imported) for its own cap.
OPENCV_MAX_PIXELS_ENV = "OPENCV_IO_MAX_IMAGE_PIXELS"


def _env_max_pixels() -> int | None:
    text = os.environ.get(MAX_PIXELS_ENV, "").strip()
    if not text:
        return None
    try:
        value = int(text.replace("_", ""))
    except ValueError:
        value = 0
    if value <= 0:
        raise ViscompassError(f"{MAX_PIXELS_ENV}={text!r} is not a positive number of pixels; e.g. {MAX_PIXELS_ENV}=100000000")
    return value


def max_pixels() -> int:
    """The pixel budget: :data:`MAX_PIXELS`, else ``VISCOMPASS_MAX_PIXELS``, else :data:`DEFAULT_MAX_PIXELS`.

    Raises :class:`ViscompassError` for an environment variable that is not a positive integer.
    """
    if MAX_PIXELS is not None:
        return int(MAX_PIXELS)
    value = _env_max_pixels()
    return DEFAULT_MAX_PIXELS if value is None else value


def check_pixels(width: int, height: int, name: str = "image") -> None:
    """Refuse (:class:`InvalidImageError`) an image declaring more pixels than :func:`max_pixels`.

    Examples
    --------
    >>> check_pixels(640, 480)
    >>> check_pixels(30000, 30000, "big.jpg")
    Traceback (most recent call last):
    ...
    viscompass.errors.InvalidImageError: big.jpg declares 30000x30000 pixels (900.0 MP), more than the budget of 40.0 MP; \
raise VISCOMPASS_MAX_PIXELS (or viscompass.inputs.MAX_PIXELS) if such images are real
    """
    budget = max_pixels()
    if width * height > budget:
        raise InvalidImageError(too_many_pixels(f"{width}x{height} pixels ({width * height / 1e6:.1f} MP)", name, budget))


def too_many_pixels(declared: str, name: str, budget: int | None = None) -> str:
    """The message refusing an image of ``declared`` size (e.g. ``"30000x30000 pixels"``)."""
    budget = max_pixels() if budget is None else budget
    return (
        f"{name} declares {declared}, more than the budget of {budget / 1e6:.1f} MP; "
        f"raise {MAX_PIXELS_ENV} (or viscompass.inputs.MAX_PIXELS) if such images are real"
    )


def cap_opencv() -> None:
    """Give OpenCV's decoders the pixel budget of the environment (``OPENCV_IO_MAX_IMAGE_PIXELS``)
    unless it is set already; it only takes effect before ``cv2`` is first imported."""
    try:
        budget = _env_max_pixels()
    except ViscompassError:
        return  # reported when an image is read
    os.environ.setdefault(OPENCV_MAX_PIXELS_ENV, str(DEFAULT_MAX_PIXELS if budget is None else budget))


_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _kind(mode: int) -> str:
    return next((kind for test, kind in _KINDS if test(mode)), "not a regular file")


def _open_error(exc: OSError, what: str, path: Path) -> str:
    if exc.errno == errno.ENOENT:
        return f"{what} {path} does not exist; check the path"
    if exc.errno == errno.ELOOP:
        return f"{what} {path} is a symbolic link loop; point the link at a file"
    if exc.errno == errno.ENAMETOOLONG:
        return f"{what} path {str(path)[:80]}... is too long for the file system; check the path"
    return f"cannot read {what} {path}: {exc.strerror or exc}; check the path and permissions"


def stat_regular_file(path: str | Path, what: str, error: type[ViscompassError] = ViscompassError) -> os.stat_result:
    """``os.stat`` of ``path`` (links followed), refusing with ``error`` anything but a regular file:
    a missing path, a folder, a FIFO, a device, a symbolic link loop, a name with a NUL byte."""
    path = Path(path)
    try:
        info = os.stat(path)
    except ValueError:  # an embedded NUL byte
        raise error(f"{what} name {str(path)!r} contains a NUL byte; check the path") from None
    except OSError as exc:
        raise error(_open_error(exc, what, path)) from None
    if not stat.S_ISREG(info.st_mode):
        raise error(f"{what} {path} is {_kind(info.st_mode)}, not a regular file; give a file")
    return info


def read_regular_file(
    path: str | Path, what: str, error: type[ViscompassError] = ViscompassError, max_bytes: int | None = None
) -> bytes:
    """The bytes of the regular file ``path``, with ``error`` (naming ``what`` and the path) for a
    missing path, anything but a regular file (checked before opening and again on the open file,
    which is opened without blocking), or a file of more than ``max_bytes``."""
    path = Path(path)
    stat_regular_file(path, what, error)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise error(_open_error(exc, what, path)) from None
    try:
        with os.fdopen(fd, "rb") as handle:
            info = os.fstat(handle.fileno())
            if not stat.S_ISREG(info.st_mode):  # replaced between the stat and the open
                raise error(f"{what} {path} is {_kind(info.st_mode)}, not a regular file; give a file")
            if max_bytes is not None and info.st_size > max_bytes:
                raise error(f"{what} {path} is {info.st_size} bytes, more than the {max_bytes} it may have; check the file")
            data = handle.read() if max_bytes is None else handle.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    if max_bytes is not None and len(data) > max_bytes:  # grew while read
        raise error(f"{what} {path} is more than the {max_bytes} bytes it may have; check the file")
    return data


class _AliasRefused(Exception):
    """A YAML alias met while composing (the message is its anchor and line)."""


class _TooDeep(Exception):
    """YAML nested deeper than :data:`MAX_YAML_DEPTH` (the message is the line)."""


#: The deepest nesting of YAML collections :func:`load_yaml` reads: the files it reads (camera
#: models, node parameters) nest three levels.
MAX_YAML_DEPTH = 32


_LOADER: Any = None


def _no_alias_loader() -> Any:
    """A ``yaml.SafeLoader`` refusing aliases (``*name``): their expansion is a billion-laughs attack.
    Built on first use: ``import viscompass`` (the command line's start) does not import PyYAML."""
    global _LOADER
    if _LOADER is None:
        import yaml

        class NoAliasSafeLoader(yaml.SafeLoader):
            depth = 0

            def compose_node(self, parent: Any, index: Any) -> Any:
                if self.check_event(yaml.AliasEvent):
                    event = self.peek_event()
                    raise _AliasRefused(f"*{event.anchor} on line {event.start_mark.line + 1}")
                if self.depth >= MAX_YAML_DEPTH:  # PyYAML's pure-Python parser is quadratic in the nesting
                    raise _TooDeep(f"line {self.peek_event().start_mark.line + 1}")
                self.depth += 1
                try:
                    return super().compose_node(parent, index)
                finally:
                    self.depth -= 1

        _LOADER = NoAliasSafeLoader
    return _LOADER


def _flow_depth(text: str) -> int:
    """The deepest nesting of ``[`` and ``{`` in ``text``, quotes ignored (an upper bound of YAML's)."""
    brackets = re.sub(r"[^\[\]{}]+", "", text)
    if not brackets:
        return 0
    steps = (1 if c in "[{" else -1 for c in brackets)
    return max(0, max(itertools.accumulate(steps)))


def load_yaml(text: str, origin: str, error: type[ViscompassError] = ViscompassError, hint: str = "") -> Any:
    """``yaml.safe_load`` of ``text`` without aliases, raising ``error`` (naming ``origin`` and the
    line) for invalid YAML, an alias (a few bytes that expand to gigabytes), nesting too deep to
    parse or a number out of range.

    Examples
    --------
    >>> load_yaml("a: [1, 2]", "x.yaml")
    {'a': [1, 2]}
    >>> load_yaml("a: &x [1, 2]\\nb: *x", "x.yaml")
    Traceback (most recent call last):
    ...
    viscompass.errors.ViscompassError: x.yaml uses a YAML alias (*x on line 2); write the values out
    """
    import yaml

    hint = f"; {hint}" if hint else ""
    if _flow_depth(text) > MAX_YAML_DEPTH:  # before PyYAML's scanner, which is quadratic in it
        raise error(f"{origin} nests more than {MAX_YAML_DEPTH} levels of brackets deep{hint}")
    try:
        return yaml.load(text, Loader=_no_alias_loader())  # a SafeLoader: plain data only
    except _AliasRefused as exc:
        raise error(f"{origin} uses a YAML alias ({exc}); write the values out{hint}") from None
    except _TooDeep as exc:
        raise error(f"{origin} nests more than {MAX_YAML_DEPTH} levels deep ({exc}){hint}") from None
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        where = f" (line {line + 1})" if line is not None else ""
        raise error(f"{origin} is not valid YAML{where}{hint}") from None
    except (ValueError, OverflowError, TypeError) as exc:  # e.g. an integer of more than 4300 digits
        raise error(f"{origin} holds a value that cannot be read ({type(exc).__name__}: {exc}){hint}") from None


cap_opencv()
