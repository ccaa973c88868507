"""``viscompass map build|append|info|merge|keygen|sign``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .builders import detector_from_args, mount_from_args
from .common import CliContext
from .options import add_camera_options, add_detector_options, add_keep_duplicates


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

    keygen = msub.add_parser("keygen", help="make a team key for signed maps (see VISCOMPASS_MAP_KEY)")
    keygen.add_argument("key", type=Path, metavar="FILE", help="new key file to write (mode 0600); keep it secret")
    keygen.set_defaults(func=cmd_keygen)

    sign = msub.add_parser("sign", help="sign a map with the team key, so that machines asking for signed maps load it")
    sign.add_argument("map", type=Path, metavar="MAP")
    sign.add_argument("--key", type=Path, metavar="FILE", help="key file (default: the one VISCOMPASS_MAP_KEY names)")
    sign.add_argument("-o", "--output", type=Path, metavar="OUT", help="write here instead of replacing MAP")
    sign.set_defaults(func=cmd_sign)


def cmd_build(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..io.map_build import build_map

    result = build_map(
        args.dataset,
        args.output,
        detector_from_args(args),
        camera_file=args.camera,
        hfov_deg=args.hfov,
        mount=mount_from_args(args),
        mask=args.mask,
        compact=not args.keep_duplicates,
        progress=ctx.progress_fn,
        warn=ctx.warn,
    )
    fmap, skipped = result.fmap, len(result.skipped)
    ctx.info(
        f"wrote {args.output}: {len(fmap)} {fmap.detector_name} features from {len(fmap.images)} images"
        + (f" ({skipped} skipped)" if skipped else "")
    )
    return 2 if skipped else 0


def cmd_append(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..io.map_build import append_map

    result = append_map(
        args.map,
        args.dataset,
        output=args.output,
        camera_file=args.camera,
        hfov_deg=args.hfov,
        mount=mount_from_args(args),
        mask=args.mask,
        compact=not args.keep_duplicates,
        progress=ctx.progress_fn,
        warn=ctx.warn,
    )
    merged = result.fmap
    ctx.info(f"wrote {result.output}: {len(merged)} features from {len(merged.images)} images (+{result.added_images})")
    return 2 if result.skipped else 0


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
    from ..io.map_build import merge_maps

    merged = merge_maps(args.maps, args.output, compact=not args.keep_duplicates, warn=ctx.warn).fmap
    ctx.info(f"wrote {args.output}: {len(merged)} features from {len(merged.images)} images")
    return 0


def cmd_keygen(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..absolute.signing import MAP_KEY_ENV, write_new_key

    ident = write_new_key(args.key)
    ctx.info(f"wrote key {ident} to {args.key}; copy it to your team's machines and set {MAP_KEY_ENV}={args.key}")
    return 0


def cmd_sign(args: argparse.Namespace, ctx: CliContext) -> int:
    from ..absolute.mapfile import sign_map
    from ..absolute.signing import MAP_KEY_ENV, key_from_environment, key_id, read_key
    from ..errors import ViscompassError

    key = read_key(args.key) if args.key is not None else key_from_environment()
    if key is None:
        raise ViscompassError(
            f"no key to sign with; give --key FILE or set {MAP_KEY_ENV} (make a key with 'viscompass map keygen')"
        )
    sign_map(args.map, key, args.output)
    ctx.info(f"signed {args.output or args.map} with key {key_id(key)}")
    return 0
