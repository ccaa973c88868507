"""Input and output at the edges: dataset folders, CSV files, image sequences and live sources.

Formats (``docs/formats.md``): dataset folders with ``index.csv`` (:func:`load_dataset`,
:func:`write_index`, :func:`map_views`), predictions CSVs (:func:`save_rows`, :func:`read_rows`),
relative tracks (:func:`save_track`, :func:`read_yaw_csv`), fusion inputs and outputs
(:func:`read_fixes`, :func:`read_relative`, :func:`read_gyro`, :func:`save_fused`), frame sequences
(:class:`FrameSequence`: a video or a folder of frames) and live sources (:class:`FrameSource`).
"""

from .dataset import Dataset, DatasetEntry, load_dataset, map_views, write_index
from .fusion_csv import read_fixes, read_gyro, read_relative, save_fused
from .predictions import PredictionRow, read_rows, save_rows
from .sequences import BadFrame, Frame, FrameSequence
from .sources import FrameSource
from .yaw_csv import YawRow, read_yaw_csv, save_track

__all__ = [
    "BadFrame",
    "Dataset",
    "DatasetEntry",
    "Frame",
    "FrameSequence",
    "FrameSource",
    "PredictionRow",
    "YawRow",
    "load_dataset",
    "map_views",
    "read_fixes",
    "read_gyro",
    "read_relative",
    "read_rows",
    "read_yaw_csv",
    "save_fused",
    "save_rows",
    "save_track",
    "write_index",
]
