"""Input and output at the edges: dataset folders, CSV files, image sequences and live sources.

Formats (``docs/formats.md``): dataset folders with ``index.csv`` (:func:`load_dataset`,
:func:`write_index`, :func:`map_views`), predictions CSVs (:func:`save_rows`, :func:`read_rows`),
relative tracks (:func:`save_track`, :func:`read_yaw_csv`), fusion inputs and outputs
(:func:`read_fixes`, :func:`read_relative`, :func:`read_gyro`, :func:`save_fused`), frame sequences
(:class:`FrameSequence`: a video or a folder of frames), live sources (:class:`FrameSource`) and
the attitude drones write into their photographs (:func:`read_photo_attitude`,
:func:`metadata_yaw_series`, ``docs/survey-flights.md``).

The jobs over them: maps from dataset folders (:func:`build_map`, :func:`append_map`,
:func:`merge_maps`), the live compass and recording (:func:`live_predictions`,
:func:`record_dataset`), a relative track over a sequence (:func:`track_sequence`) and the
fusion of recorded streams (:func:`fuse_files`).
"""

from .dataset import Dataset, DatasetEntry, load_dataset, map_views, write_index
from .fusion_csv import read_fixes, read_gyro, read_relative, save_fused
from .fusion_run import FusionRun, fuse_files
from .live import live_predictions, record_dataset
from .map_build import MapBuild, append_map, build_map, merge_maps
from .photo_metadata import PhotoAttitude, initial_heading_from_metadata, metadata_yaw_series, read_photo_attitude
from .predictions import PredictionRow, read_rows, save_rows
from .sequences import BadFrame, Frame, FrameSequence
from .sources import FrameSource
from .track_run import TrackRun, track_sequence
from .yaw_csv import YawRow, read_yaw_csv, save_track

__all__ = [
    "BadFrame",
    "Dataset",
    "DatasetEntry",
    "Frame",
    "FrameSequence",
    "FrameSource",
    "FusionRun",
    "MapBuild",
    "PhotoAttitude",
    "PredictionRow",
    "TrackRun",
    "YawRow",
    "append_map",
    "build_map",
    "fuse_files",
    "initial_heading_from_metadata",
    "live_predictions",
    "load_dataset",
    "map_views",
    "merge_maps",
    "metadata_yaw_series",
    "read_fixes",
    "read_gyro",
    "read_photo_attitude",
    "read_relative",
    "read_rows",
    "read_yaw_csv",
    "record_dataset",
    "save_fused",
    "save_rows",
    "save_track",
    "track_sequence",
    "write_index",
]
