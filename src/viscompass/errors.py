"""Exceptions of the package.

Every error a user can cause (a bad file, a bad image, a wrong option) derives from
:class:`ViscompassError`; its message is one line that names the problem and the fix, and the
command-line tool prints it without a traceback.
"""

from __future__ import annotations


class ViscompassError(Exception):
    """Base class of all errors caused by input the user can correct."""


class InvalidImageError(ViscompassError):
    """An image cannot be used: unreadable, empty, too small, blank or of an unsupported dtype."""


class CameraModelError(ViscompassError):
    """A camera calibration file or camera parameters are missing or malformed."""


class DatasetError(ViscompassError):
    """A dataset folder or its ``index.csv`` is missing or malformed."""


class MapFormatError(ViscompassError):
    """A map file is corrupt, truncated, tampered with, or of an unsupported version."""


class MapMismatchError(ViscompassError):
    """Maps or options do not fit together (different detector, parameters or descriptors)."""


class SourceError(ViscompassError):
    """A camera or video source cannot be opened or read."""


class BagError(ViscompassError):
    """A bag cannot be read or written, or lacks a topic or message the command needs."""
