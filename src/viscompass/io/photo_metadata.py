"""The camera attitude that drones write into their photographs (XMP and EXIF).

Survey photographs carry the camera's yaw, pitch and roll at the moment of the shot. Pillow reads
the XMP packet (``Image.getxmp``, parsed by defusedxml, so a hostile packet cannot expand
entities) and the EXIF GPS block; the tags are looked up by their local names, first the
camera's (gimbal) angles, then the vehicle's:

=========================================  =====================================  ================
tag (local name, namespace prefix)         written by                             what it is
=========================================  =====================================  ================
``drone-dji:GimbalYawDegree``              DJI                                    camera (gimbal)
``drone-parrot:CameraYawDegree``           Parrot (Anafi)                         camera
``Camera:Yaw``                             senseFly, Pix4D, Parrot Sequoia        camera
``drone-dji:FlightYawDegree``              DJI, Parrot                            vehicle
``Heading``                                senseFly swinglet CAM                  vehicle
EXIF ``GPSImgDirection``                   many cameras, phones                   image direction
=========================================  =====================================  ================

**Conventions converted from.** Every source writes a *compass* yaw: degrees clockwise from
north (DJI and Parrot in [-180, 180], Pix4D/senseFly in [0, 360) or [-180, 180], EXIF in
[0, 360)); for a nadir camera, the direction the image top points. DJI and Parrot write the
gimbal pitch as 0 at the horizon and -90 straight down; Pix4D and senseFly (``Camera:Pitch``,
``PitchAngle``) write the tilt from nadir, 0 for a nadir camera, nose up positive. Rolls are
right side down positive in all of them.

**Conventions converted to** (``docs/conventions.md``, REP 103): the heading is
counter-clockwise from east, ``heading = 90 deg - compass yaw``, in ``[0, 2 pi)``; the pitch is
the optical axis below the horizon (90 degrees = nadir: ``-GimbalPitchDegree``, or
``90 - Camera:Pitch``); the roll is right side down positive. A relative yaw track made from
the headings (:func:`metadata_yaw_series`) is unwrapped and 0 at the first frame, as
``viscompass track`` writes it.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from ..errors import DatasetError
from ..geometry import wrap_2pi
from ..inputs import stat_regular_file
from .sequences import DEFAULT_FOLDER_FPS, FRAME_SUFFIXES
from .yaw_csv import YawSeries

#: yaw tags by local name, in order of preference: the camera's angles before the vehicle's
YAW_TAGS = ("GimbalYawDegree", "CameraYawDegree", "Yaw", "FlightYawDegree", "Heading")
# pitch and roll tags beside each yaw tag, and how the pitch converts to "degrees below the horizon"
ATTITUDE_TAGS: dict[str, tuple[str, str, str]] = {
    "GimbalYawDegree": ("GimbalPitchDegree", "GimbalRollDegree", "horizon"),
    "CameraYawDegree": ("CameraPitchDegree", "CameraRollDegree", "horizon"),
    "Yaw": ("Pitch", "Roll", "nadir"),
    "FlightYawDegree": ("FlightPitchDegree", "FlightRollDegree", "nadir"),
    "Heading": ("PitchAngle", "RollAngle", "nadir"),
}
EXIF_GPS_IFD = 0x8825
EXIF_IFD = 0x8769
GPS_IMG_DIRECTION = 17
DATETIME_ORIGINAL = 36867
SUBSEC_TIME_ORIGINAL = 37521


@dataclass(frozen=True)
class PhotoAttitude:
    """The camera attitude of one photograph (see the module docstring for the conventions).

    Attributes
    ----------
    heading : float
        Counter-clockwise from east, rad, ``[0, 2 pi)``.
    compass_deg : float
        The yaw as written: degrees clockwise from north.
    pitch_deg, roll_deg : float or None
        The optical axis below the horizon (90 = nadir) and the roll (right side down positive),
        degrees; ``None`` when not written.
    source : str
        The tag the yaw came from (``GimbalYawDegree``, ..., ``GPSImgDirection``).
    time : datetime or None
        EXIF ``DateTimeOriginal`` (with ``SubSecTimeOriginal``), when written.
    """

    heading: float
    compass_deg: float
    pitch_deg: float | None
    roll_deg: float | None
    source: str
    time: datetime | None = None


def _number(value: Any) -> float | None:
    """A finite float from an XMP value (``"+12.30"``, ``"-90"``) or an EXIF rational, else ``None``."""
    if isinstance(value, Mapping):  # an element with attributes: rdf:value or its text
        value = value.get("value", value.get("text"))
    try:
        number = float(str(value).strip()) if isinstance(value, str) else float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def _walk(node: Any) -> Iterator[Mapping[str, Any]]:
    """Every mapping in a nested XMP dictionary (Pillow's ``getxmp``), outermost first."""
    if isinstance(node, Mapping):
        yield node
        for value in node.values():
            yield from _walk(value)
    elif isinstance(node, list):
        for value in node:
            yield from _walk(value)


def attitude_from_xmp(xmp: Mapping[str, Any]) -> PhotoAttitude | None:
    """The attitude in an XMP dictionary (as ``PIL.Image.Image.getxmp`` returns it), or ``None``.

    Parameters
    ----------
    xmp : mapping
        Nested dictionary of XMP properties by local name (namespaces stripped).

    Returns
    -------
    PhotoAttitude or None
        From the first of :data:`YAW_TAGS` found with a number (its pitch and roll beside it).

    Examples
    --------
    >>> xmp = {"xmpmeta": {"RDF": {"Description": {"GimbalYawDegree": "+30.00", "GimbalPitchDegree": "-90.00"}}}}
    >>> a = attitude_from_xmp(xmp)
    >>> round(math.degrees(a.heading), 6), a.pitch_deg, a.source
    (60.0, 90.0, 'GimbalYawDegree')
    """
    nodes = list(_walk(xmp))
    for tag in YAW_TAGS:
        for node in nodes:
            compass = _number(node.get(tag)) if tag in node else None
            if compass is None:
                continue
            pitch_tag, roll_tag, zero = ATTITUDE_TAGS[tag]
            pitch = _number(node.get(pitch_tag))
            if pitch is not None:
                pitch = -pitch if zero == "horizon" else 90.0 - pitch
            return PhotoAttitude(compass_to_heading(compass), compass, pitch, _number(node.get(roll_tag)), tag)
    return None


def compass_to_heading(compass_deg: float) -> float:
    """A compass yaw (degrees clockwise from north) as a heading (rad, counter-clockwise from east).

    Examples
    --------
    >>> [round(math.degrees(compass_to_heading(c)), 6) for c in (0.0, 90.0, -90.0, 180.0)]
    [90.0, 0.0, 180.0, 270.0]
    """
    return float(wrap_2pi(math.radians(90.0 - compass_deg)))


def _exif_time(exif: Image.Exif) -> datetime | None:
    ifd = exif.get_ifd(EXIF_IFD)
    text = ifd.get(DATETIME_ORIGINAL)
    if not isinstance(text, str):
        return None
    try:
        time = datetime.strptime(text.strip(), "%Y:%m:%d %H:%M:%S")
    except ValueError:
        return None
    sub = str(ifd.get(SUBSEC_TIME_ORIGINAL, "")).strip()
    return time.replace(microsecond=int(float("0." + sub) * 1e6)) if sub.isdigit() else time


def read_photo_attitude(path: str | Path) -> PhotoAttitude | None:
    """The attitude written into a photograph's XMP (or EXIF ``GPSImgDirection``), or ``None``.

    Only the file's header is read (no pixels are decoded).

    Raises
    ------
    DatasetError
        When the file is not a regular file or not an image Pillow can open.
    """
    path = Path(path)
    stat_regular_file(path, "photo", DatasetError)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)  # no pixels are decoded here
            with Image.open(path) as image:
                xmp = image.getxmp() if hasattr(image, "getxmp") else {}  # every format since Pillow 11
                exif = image.getexif()
    except (OSError, ValueError, SyntaxError, Image.DecompressionBombError) as exc:
        raise DatasetError(f"photo {path} cannot be read ({exc}); check the file") from None
    time = _exif_time(exif)
    attitude = attitude_from_xmp(xmp)
    if attitude is None:
        direction = _number(exif.get_ifd(EXIF_GPS_IFD).get(GPS_IMG_DIRECTION))
        if direction is None:
            return None
        attitude = PhotoAttitude(compass_to_heading(direction), direction, None, None, "GPSImgDirection")
    return PhotoAttitude(attitude.heading, attitude.compass_deg, attitude.pitch_deg, attitude.roll_deg, attitude.source, time)


def frame_files(folder: str | Path) -> list[Path]:
    """The frames of a sequence folder, in the order :class:`~.sequences.FrameSequence` reads them."""
    folder = Path(folder)
    if not folder.is_dir():
        raise DatasetError(f"{folder} is not a folder of photographs; give the folder the track was made from")
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in FRAME_SUFFIXES and p.is_file())


def metadata_yaw_series(folder: str | Path) -> YawSeries:
    """Ground truth from the photographs' own attitude: ``frame,t,yaw_deg`` of every frame that has one.

    ``frame`` is the index in the folder's sorted order (as ``viscompass track`` numbers them);
    ``yaw_deg`` the heading change from the first frame with an attitude, counter-clockwise and
    unwrapped; ``t`` the seconds since that frame's EXIF time when every frame has a distinct,
    increasing one, else the frame index / 30 (the folder default of ``track``).

    Raises
    ------
    DatasetError
        When no photograph of the folder carries an attitude.
    """
    files = frame_files(folder)
    found = [(i, a) for i, f in enumerate(files) if (a := read_photo_attitude(f)) is not None]
    if not found:
        raise DatasetError(
            f"no photograph in {folder} carries its attitude (XMP GimbalYawDegree, CameraYawDegree, Camera:Yaw, "
            "FlightYawDegree or EXIF GPSImgDirection); give the truth as a CSV with --truth"
        )
    frames = np.array([i for i, _ in found], np.int64)
    heading = np.unwrap(np.array([a.heading for _, a in found]))
    times = [a.time for _, a in found]
    t = frames / DEFAULT_FOLDER_FPS
    if all(x is not None for x in times):
        seconds = np.array([(x - times[0]).total_seconds() for x in times if x is not None and times[0] is not None])
        if np.all(np.diff(seconds) > 0):
            t = seconds
    return YawSeries(frames, np.asarray(t, np.float64), np.degrees(heading - heading[0]), None)


def initial_heading_from_metadata(folder: str | Path) -> float:
    """The heading (rad, counter-clockwise from east) of a folder's first photograph.

    Raises
    ------
    DatasetError
        When the folder holds no frames or its first photograph carries no attitude.
    """
    files = frame_files(folder)
    if not files:
        raise DatasetError(f"folder {folder} holds no frames; give a folder of photographs")
    attitude = read_photo_attitude(files[0])
    if attitude is None:
        raise DatasetError(
            f"the first photograph {files[0]} carries no attitude in XMP or EXIF; give --initial-heading DEG instead"
        )
    return attitude.heading
