"""``viscompass map build|append|info|merge``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ViscompassError
from .builders import camera_from_args, compacted, detector_from_args, first_image_size, with_mount_option
from .common import CliContext
from .options import add_camera_options, add_detector_options, add_keep_duplicates

if TYPE_CHECKING:
    from ..absolute.feature_map import FeatureMap
    from ..camera import CameraModel
    from ..features import FeatureDetector


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("map", help="build, extend, inspect and merge feature maps")
    msub = parser.add_subparsers(dest="map_command", metavar="ACTION", parser_class=type(parser))
    msub.required = True

    build = msub.add_parser("build", help="build a feature map from a dataset folder (index.csv)")
    build.add_argument("dataset", type=Path, metavar="DIR", help="dataset folder with index.csv (file,heading_deg[,x,y])")
    build.add_argument("-o", "--output", type=Path, required=True, metavar="MAP", help="map file to write")
    add_detector_options(build)
    add_keep_duplicates(build)
    add_camera_options(build)
    build.set_defaults(func=cmd_build)

    append = msub.add_parser("append", help="add the images of another dataset folder to a map")
    append.add_argument("map", type=Path, metavar="MAP")
    append.add_argument("dataset", type=Path, metavar="DIR")
    append.add_argument("-o", "--output", type=Path, metavar="OUT", help="write here instead of replacing MAP")
    append.add_argument("--mask", type=Path, metavar="IMG")
    add_keep_duplicates(append)
    add_camera_options(append)
    append.set_defaults(func=cmd_append)

    info = msub.add_parser("info", help="show a map's metadata and counts")
    info.add_argument("map", type=Path, metavar="MAP")
    info.add_argument("--json", action="store_true", help="print JSON")
    info.set_defaults(func=cmd_info)

    merge = msub.add_parser("merge", help="merge maps built with the same detector")
    merge.add_argument("maps", type=Path, nargs="+", metavar="MAP")
    merge.add_argument("-o", "--output", type=Path, required=True, metavar="OUT")
    add_keep_duplicates(merge)
    merge.set_defaults(func=cmd_merge)


def _map_from_dataset(
    args: argparse.Namespace, ctx: CliContext, detector: FeatureDetector, default_camera: CameraModel | None = None
) -> tuple[FeatureMap, int]:
    """Build a map of the dataset folder ``args.dataset``; returns it and the skipped count."""
    from ..absolute.feature_map import build_feature_map
    from ..images import read_mask
    from ..io.dataset import load_dataset, map_views

    dataset = load_dataset(args.dataset)
    size = first_image_size(dataset) if args.hfov is not None else None
    camera = camera_from_args(args, dataset.camera_file, size) or default_camera
    if camera is None:
        raise ViscompassError(
            f"no camera model for {args.dataset}: add {args.dataset}/camera.yaml, or pass --camera YAML or --hfov DEG"
        )
    mask = read_mask(args.mask) if args.mask else None
    views = map_views(dataset)
    skipped: list[str] = []

    def skip(file: str, reason: str) -> None:
        skipped.append(file)
        ctx.warn(f"skipping {file}: {reason}")

    bar = ctx.progress(range(len(views)), desc="map images", total=len(views))
    fmap = build_feature_map(
        views,
        detector,
        camera,
        mask=mask,
        source=str(Path(args.dataset).resolve()),
        on_progress=lambda _f: next(bar, None),
        on_skip=skip,
    )
    return fmap, len(skipped)


def cmd_build(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..absolute.mapfile import save_map

    fmap, skipped = _map_from_dataset(args, ctx, detector_from_args(args))
    fmap = compacted(fmap, args)
    save_map(fmap, args.output)
    ctx.info(
        f"wrote {args.output}: {len(fmap)} {fmap.detector_name} features from {len(fmap.images)} images"
        + (f" ({skipped} skipped)" if skipped else "")
    )
    return 2 if skipped else 0


def cmd_append(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..absolute.mapfile import load_map, save_map
    from ..features import detector_from_spec

    base = load_map(args.map)
    default_camera = with_mount_option(base.cameras[0], args)
    extra, skipped = _map_from_dataset(args, ctx, detector_from_spec(base.detector), default_camera=default_camera)
    merged = compacted(base.merged(extra), args)
    _warn_calibration_dropped(ctx, base)
    out = args.output or args.map
    save_map(merged, out)
    ctx.info(f"wrote {out}: {len(merged)} features from {len(merged.images)} images (+{len(extra.images)})")
    return 2 if skipped else 0


def _warn_calibration_dropped(ctx: CliContext, *maps: FeatureMap) -> None:
    if any(fmap.calibration for fmap in maps):
        ctx.warn("the confidence calibration does not describe the new map and is dropped; rerun eval --calibrate")


def cmd_info(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..absolute.mapfile import load_map

    fmap = load_map(args.map)
    summary = fmap.summary()
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    det = summary["detector"]
    params = ", ".join(f"{k}={v}" for k, v in det.get("params", {}).items())
    print(f"map:         {args.map}")
    print(f"detector:    {det['name']} ({params})")
    print(f"features:    {summary['features']} ({summary['descriptor']})")
    print(f"images:      {summary['images']} (mean {summary['mean_features_per_image']} features each)")
    if summary["heading_range_deg"]:
        lo, hi = summary["heading_range_deg"]
        print(f"headings:    {lo:.1f} .. {hi:.1f} deg")
    print(f"positions:   {len(summary['positions'])}" + (f" {summary['positions']}" if summary["positions"] else ""))
    for i, cam in enumerate(summary["cameras"]):
        print(
            f"camera {i}:    {cam['width']}x{cam['height']}, hfov {cam['hfov_deg']:.1f} deg, {cam['source']}, "
            f"mount rpy {cam['mount_rpy_deg']}"
        )
    if summary["landmarks"]:
        q = summary["distance_quartiles_m"]
        print(
            f"landmarks:   {summary['landmarks']} triangulated from {summary['features_on_landmarks']} features "
            f"({summary['bearing_only_features']} bearing-only); distance from the nearest recording position "
            f"min/25%/50%/75%/max {q[0]}/{q[1]}/{q[2]}/{q[3]}/{q[4]} m; median sigma {summary['median_position_sigma_m']} m"
        )
    else:
        print(f"landmarks:   none ({summary['bearing_only_features']} bearing-only features; record from 2+ positions)")
    print(f"created:     {summary['created']} (viscompass {summary['package_version']})")
    for p in summary["provenance"]:
        print(f"source:      {p.get('source')} ({p.get('images')} images, {p.get('created')})")
    return 0


def cmd_merge(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..absolute.mapfile import load_map, save_map

    if len(args.maps) < 2:
        raise ViscompassError("merge needs at least two maps")
    maps = [load_map(path) for path in args.maps]
    _warn_calibration_dropped(ctx, *maps)
    merged = maps[0]
    for fmap in maps[1:]:
        merged = merged.merged(fmap)
    merged = compacted(merged, args)
    save_map(merged, args.output)
    ctx.info(f"wrote {args.output}: {len(merged)} features from {len(merged.images)} images")
    return 0
