"""``viscompass predict``: headings of images against a map, as the predictions CSV."""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ViscompassError
from .builders import compass_from_args
from .common import CliContext
from .options import add_camera_options, add_compass_options, parse_position

if TYPE_CHECKING:
    from ..absolute.compass import Prediction
    from ..camera import CameraModel
    from ..io.predictions import PredictionRow


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("predict", help="heading + confidence of images against a map")
    parser.add_argument(
        "inputs",
        nargs="+",
        metavar="INPUT",
        help="image files or dataset folders (index.csv order; their camera.yaml is used unless --camera/--hfov)",
    )
    parser.add_argument("--map", type=Path, required=True, metavar="MAP", help="feature map file")
    parser.add_argument("-o", "--output", type=Path, metavar="CSV", help="write the predictions CSV here (default: stdout)")
    add_compass_options(parser)
    parser.add_argument("--details", action="store_true", help="add heading_std_deg, p_opponent_half, estimator columns")
    parser.add_argument(
        "--position",
        type=parse_position,
        metavar="X,Y[,SIGMA]",
        help="position prior (m, field frame; sigma default 1 m) for maps with landmarks",
    )
    parser.add_argument("--debug-dir", type=Path, metavar="DIR", help="write images with the matched features drawn")
    add_camera_options(parser)
    parser.set_defaults(func=cmd_predict)


@dataclass(frozen=True)
class _Input:
    label: str  # the 'file' column
    path: Path
    camera_file: Path | None = None  # the dataset folder's camera.yaml


def collect_inputs(items: list[str]) -> list[_Input]:
    """Image files as given; dataset folders expanded in their index.csv order (their rows'
    ``file`` prefixed by the folder when several inputs are given, so that labels stay unique).
    A missing image file is kept: it is reported as a bad item when read."""
    from ..io.dataset import INDEX_NAME, load_dataset

    out: list[_Input] = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            if not (path / INDEX_NAME).is_file():
                raise ViscompassError(f"{path} is a folder without {INDEX_NAME}; give image files or a dataset folder")
            dataset = load_dataset(path, require_heading=False)
            prefix = "" if len(items) == 1 else f"{item.rstrip('/')}/"
            out.extend(_Input(prefix + e.file, e.path, dataset.camera_file) for e in dataset.entries)
        else:
            out.append(_Input(item, path))
    return out


def to_row(label: str, prediction: Prediction) -> PredictionRow:
    from ..io.predictions import PredictionRow

    est = prediction.estimate
    position = prediction.position
    return PredictionRow(
        file=label,
        heading_deg=prediction.heading_deg,
        confidence=est.confidence,
        matches=est.matches,
        heading_std_deg=math.degrees(est.heading_std) if est.heading is not None else None,
        p_opponent_half=est.p_opponent_half,
        estimator=est.estimator,
        x=None if position is None else position[0],
        y=None if position is None else position[1],
        pos_sigma=prediction.position_sigma,
    )


def cmd_predict(args: argparse.Namespace, ctx: CliContext) -> int:
    import cv2

    from ..atomic import write_bytes_atomic
    from ..camera import CameraModel
    from ..images import read_image
    from ..io.predictions import PredictionRow, format_rows, save_rows

    inputs = collect_inputs(args.inputs)
    compass = compass_from_args(args)
    explicit_camera = args.camera is not None or args.hfov is not None
    folder_cameras: dict[Path, CameraModel] = {}
    if args.debug_dir:
        args.debug_dir.mkdir(parents=True, exist_ok=True)
    rows: list[PredictionRow] = []
    failed = debug_failed = 0
    used_names: set[str] = set()
    for item in ctx.progress(inputs, desc="predict", total=len(inputs)):
        try:
            image = read_image(item.path)
            camera = None
            if item.camera_file is not None and not explicit_camera:
                if item.camera_file not in folder_cameras:
                    folder_cameras[item.camera_file] = CameraModel.from_camera_info(item.camera_file, compass.camera.mount)
                camera = folder_cameras[item.camera_file]
            prediction = compass.predict(image, camera, args.position)
        except ViscompassError as exc:
            ctx.warn(f"{item.label}: {exc}")
            rows.append(PredictionRow.failed(item.label))
            failed += 1
            continue
        rows.append(to_row(item.label, prediction))
        if args.debug_dir:
            from ..evaluation.debug_images import draw_prediction

            name = _unique_name(Path(item.label).stem, used_names)
            ok, png = cv2.imencode(".png", draw_prediction(image, prediction, compass.settings.inlier_window))
            try:
                if not ok:
                    raise ViscompassError("the debug image cannot be encoded")
                write_bytes_atomic(args.debug_dir / f"{name}.png", png.tobytes())
            except ViscompassError as exc:  # the prediction stands; only its picture is missing
                ctx.warn(f"{item.label}: no debug image ({exc})")
                debug_failed += 1
    if args.output:
        save_rows(args.output, rows, args.details)
        ctx.info(f"wrote {args.output}: {len(rows)} rows, {sum(r.heading_deg is not None for r in rows)} with a heading")
    else:
        sys.stdout.write(format_rows(rows, args.details))
    if failed:
        ctx.warn(f"{failed} of {len(inputs)} inputs could not be used (empty rows)")
    if debug_failed:
        ctx.warn(f"{debug_failed} debug images could not be written to {args.debug_dir}")
    return 2 if failed or debug_failed else 0


def _unique_name(stem: str, used: set[str]) -> str:
    name, k = stem, 1
    while name in used:
        k += 1
        name = f"{stem}_{k}"
    used.add(name)
    return name
