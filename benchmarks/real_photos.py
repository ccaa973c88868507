"""The absolute compass on real photographs (issue 13): heading error, honesty, position, speed.

Sets (each a dataset pair ``SET/map``, ``SET/test``): the real Strecha views with the camera's
real attitude (``../shared/data/strecha/*``: ``pitch_deg,roll_deg,z`` columns), the same
fountain-P11 views without attitude (``../shared/data/fountain-P11``), and a rendered
five-position hall (``viscompass dataset render-hall DIR --map-positions five``; a folder whose
name contains ``hall``, every ``--every``-th test view). Pooled rows: the ``strecha/*`` sets.

Per set and detector: views, share answered, median and 90th percentile of the heading error
(no answer counts as 180 degrees), share within 2 and 10 degrees, the share of answered views
whose error is within 2 x heading_std (honesty), the median position error of views whose
position was solved, the methods that answered, and the frames per second of the whole
predict (detect + match + estimate), and that of the seed estimator on the same images, timed
right after each of ours (``seed_fps``). ``--withhold-attitude`` predicts the test views without
their attitude (the map keeps its): a query of unknown attitude. ``--baseline`` adds the same rows from another checkout
of the package (a subprocess with its ``src`` first on ``PYTHONPATH``), so before and after
come from one run on one machine; the table prints each figure and its ratio to the baseline.

    python benchmarks/real_photos.py --sets ../shared/data/strecha/fountain-P11 ../shared/data/strecha/Herz-Jesus-P8 \\
        ../shared/data/fountain-P11 /tmp/hall5 --detectors orb sift --baseline /work/wt/pnp-base/src \\
        -o benchmarks/results/real_photos.json
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np


def run_set(folder: Path, detector_name: str, features: int, every: int = 1, withhold: bool = False) -> dict[str, Any]:
    """Build the map of ``folder/map`` (the folder's camera, per-image attitude when the package reads it)
    and predict every view of ``folder/test`` (without its attitude when ``withhold``)."""
    from viscompass.absolute import AbsoluteCompass, CompassSettings, finished_map
    from viscompass.camera import CameraModel
    from viscompass.features import create_detector
    from viscompass.geometry import angle_diff
    from viscompass.images import read_image
    from viscompass.io import load_dataset
    from viscompass.io.map_build import dataset_map

    fmap, _ = dataset_map(folder / "map", create_detector(detector_name, features))
    fmap = finished_map(fmap)
    test = load_dataset(folder / "test")
    camera = CameraModel.from_camera_info(test.camera_file) if test.camera_file else None
    compass = AbsoluteCompass(fmap, camera=camera)
    seed = AbsoluteCompass(fmap, CompassSettings(estimator="seed"), camera=camera)  # the seed estimator's rate
    takes_attitude = "attitude" in inspect.signature(compass.predict).parameters
    rows = []
    for entry in test.entries[::every]:
        image = read_image(entry.path)
        kwargs: dict[str, Any] = {}
        pitch = getattr(entry, "pitch_deg", None)  # the baseline's entries have no attitude
        if takes_attitude and pitch is not None and not withhold:
            kwargs["attitude"] = (math.radians(pitch), math.radians(getattr(entry, "roll_deg", None) or 0.0))
        t0 = time.perf_counter()
        pred = compass.predict(image, **kwargs)
        seconds = time.perf_counter() - t0
        t0 = time.perf_counter()
        seed.predict(image)
        seed_seconds = time.perf_counter() - t0
        err = 180.0 if pred.heading is None else abs(float(np.degrees(angle_diff(pred.heading, math.radians(entry.heading_deg)))))
        std = None if pred.heading is None else math.degrees(pred.estimate.heading_std)
        pos_err = None
        if pred.position is not None and entry.x is not None and entry.y is not None:
            pos_err = math.hypot(pred.position[0] - entry.x, pred.position[1] - entry.y)
        rows.append(
            {
                "file": entry.file,
                "error": err,
                "std": std,
                "pos_err": pos_err,
                "method": pred.method,
                "s": seconds,
                "seed_s": seed_seconds,
            }
        )
    return summarise(rows)


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    err = np.array([r["error"] for r in rows])
    answered = [r for r in rows if r["std"] is not None]
    covered = [r["error"] <= 2.0 * max(r["std"], 1e-9) for r in answered]
    pos = [r["pos_err"] for r in rows if r["pos_err"] is not None]
    methods: dict[str, int] = {}
    for r in rows:
        methods[r["method"]] = methods.get(r["method"], 0) + 1
    return {
        "views": len(rows),
        "answered": len(answered) / len(rows),
        "median_deg": float(np.median(err)),
        "p90_deg": float(np.percentile(err, 90)),
        "within_2": float(np.mean(err <= 2.0)),
        "within_10": float(np.mean(err <= 10.0)),
        "within_45": float(np.mean(err <= 45.0)),
        "coverage_2sigma": float(np.mean(covered)) if covered else float("nan"),
        "median_std_deg": float(np.median([r["std"] for r in answered])) if answered else float("nan"),
        "position_median_m": float(np.median(pos)) if pos else float("nan"),
        "fps": len(rows) / sum(r["s"] for r in rows),
        "seed_fps": len(rows) / sum(r["seed_s"] for r in rows),
        "methods": methods,
        "errors": [round(float(e), 3) for e in err],
    }


def run_all(
    sets: list[Path], detectors: list[str], features: int, every: int, withhold: bool = False
) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for folder in sets:
        for det in detectors:
            key = f"{folder.parent.name}/{folder.name} {det}"
            # the rendered hall has hundreds of test views: every ``every``-th of them
            out[key] = run_set(folder, det, features, every if "hall" in folder.name else 1, withhold)
            print(f"  {key}: median {out[key]['median_deg']:.2f}", file=sys.stderr, flush=True)
    out.update(pooled(out, detectors))
    return out


def pooled(results: dict[str, dict[str, Any]], detectors: list[str]) -> dict[str, dict[str, Any]]:
    """Errors pooled over the real sets with attitude (``strecha/*``) per detector."""
    out = {}
    for det in detectors:
        errs = [e for k, r in results.items() if k.endswith(f" {det}") and k.startswith("strecha/") for e in r["errors"]]
        if errs:
            e = np.array(errs)
            out[f"pooled real {det}"] = {
                "views": len(e),
                "median_deg": float(np.median(e)),
                "p90_deg": float(np.percentile(e, 90)),
                "within_2": float(np.mean(e <= 2.0)),
                "within_10": float(np.mean(e <= 10.0)),
            }
    return out


def table(now: dict[str, dict[str, Any]], base: dict[str, dict[str, Any]] | None) -> str:
    cols = ["median_deg", "p90_deg", "within_2", "within_10", "within_45", "coverage_2sigma", "median_std_deg"]
    cols += ["position_median_m", "fps", "seed_fps"]
    lines = ["set detector | " + " | ".join(cols) + " | methods"]
    for key, r in now.items():
        cells = []
        for c in cols:
            if c not in r:
                cells.append("")
                continue
            cell = f"{r[c]:.3g}"
            if base is not None and key in base and c in base[key] and base[key][c] not in (0, None):
                b = base[key][c]
                cell += f" ({b:.3g}, x{r[c] / b:.2f})" if math.isfinite(b) else f" ({b})"
            cells.append(cell)
        lines.append(f"{key} | " + " | ".join(cells) + f" | {r.get('methods', '')}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sets", nargs="+", type=Path, required=True, help="dataset pairs SET/map, SET/test")
    parser.add_argument("--detectors", nargs="+", default=["orb", "sift"])
    parser.add_argument("--features", type=int, default=1000, help="feature budget per image (the CLI's default)")
    parser.add_argument("--every", type=int, default=4, help="take every N-th test view of a hall set (default 4)")
    parser.add_argument("--baseline", type=Path, help="another checkout's src folder, measured in the same run")
    parser.add_argument(
        "--withhold-attitude", action="store_true", help="predict the test views without their attitude (the map keeps its)"
    )
    parser.add_argument("--json-only", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args(argv)
    base = None
    if args.baseline is not None:
        env = {**os.environ, "PYTHONPATH": str(args.baseline.resolve())}
        cmd = [
            sys.executable,
            __file__,
            "--json-only",
            "--features",
            str(args.features),
            "--every",
            str(args.every),
            "--sets",
            *map(str, args.sets),
        ]
        cmd += ["--detectors", *args.detectors] + (["--withhold-attitude"] if args.withhold_attitude else [])
        print("baseline:", file=sys.stderr)
        base = json.loads(subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout)
    if not args.json_only:
        print("this checkout:", file=sys.stderr)
    now = run_all(args.sets, args.detectors, args.features, args.every, args.withhold_attitude)
    if args.json_only:
        print(json.dumps(now))
        return 0
    text = table(now, base) + "\n(figure, then in brackets the baseline's and the ratio to it)\n"
    print(text)
    if args.output is not None:
        args.output.write_text(json.dumps({"now": now, "baseline": base}, indent=1) + "\n")
        args.output.with_suffix(".txt").write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
