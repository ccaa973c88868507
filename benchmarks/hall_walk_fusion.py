"""The heading filter on a rendered walk through the hall: fused vs compass alone vs gyro alone.

A two-minute walk (default) through the demo hall: the robot walks and turns, the compass runs
at 5 Hz on rendered frames with game conditions, the z gyro at 100 Hz drifts 5 degrees per
minute, and once the robot falls and gets up turned by an amount the gyro never saw. The map is
recorded at five positions (centre and halfway to the corners, 16 headings each, landmarks
triangulated), and the demo's map from the centre alone; each map's confidence is calibrated on
240 views of its own (random places and headings), as ``eval --calibrate`` would. Prints, per
map, for the fused heading (fall signalled, as a humanoid's fall detector does, and not), the
compass alone and the gyro alone: median, p90 and max error, the number of confident wrong-half
answers, and the time to regain the correct half after the fall; ``--learning`` adds the same
with the map learning while running.

    python benchmarks/hall_walk_fusion.py -o benchmarks/results/hall_walk_fusion.json
    python benchmarks/hall_walk_fusion.py --seconds 30 --size 320x240     # quick look
    python benchmarks/hall_walk_fusion.py --bias-bins 21                  # a coarser bias grid
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import cv2
import numpy as np

from viscompass.absolute import AbsoluteCompass, CompassSettings, LearningCompass
from viscompass.camera import CameraModel
from viscompass.evaluation.walk import calibrated_hall_map, compass_fixes, evaluate_walk, hall_map, online_learning_walk
from viscompass.fusion import FilterSettings
from viscompass.synthetic.hall import WalkSpec, plan_walk, render_walk
from viscompass.synthetic.hall.scene import FIVE_MAP_POSITIONS, HallScene


def plot(result, walk, path: Path) -> None:  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    wrap = lambda a: np.degrees(np.asarray(a) % (2 * math.pi))  # noqa: E731
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    top.plot(result.times, wrap(result.truth), ".", color="0.3", ms=3, label="truth")
    top.plot(result.times, wrap(result.compass_heading), "x", color="tab:orange", ms=3, label="compass alone")
    top.plot(result.times, wrap(result.gyro_heading), ".", color="tab:green", ms=2, label="gyro alone")
    top.plot(result.times, wrap(result.fused_heading), ".", color="tab:blue", ms=2, label="fused")
    if walk.fall_t is not None:
        for ax in (top, bottom):
            ax.axvspan(walk.fall_t, walk.stand_t, color="tab:red", alpha=0.15)
    top.set_ylabel("heading (deg)")
    top.set_ylim(0, 360)
    top.legend(loc="upper right", ncol=4, fontsize=8)
    bottom.semilogy(result.times, np.maximum(result.fused_flip, 1e-6), color="tab:blue")
    bottom.axhline(0.05, color="0.5", lw=0.8, ls="--")
    bottom.set_ylabel("flip probability")
    bottom.set_xlabel("time (s)")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=120.0)
    parser.add_argument("--fall-at", type=float, default=70.0)
    parser.add_argument(
        "--fall-turn", type=float, default=170.0, help="degrees the fall turns the robot (default 170: nearly the other goal)"
    )
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--bias-bins", type=int, default=FilterSettings().bias_bins, help="rows of the filter's gyro-bias grid")
    parser.add_argument("--learning", action="store_true", help="also: a centre-only map with and without learning while running")
    parser.add_argument("-o", "--output", type=Path, help="write results JSON (and a .png plot beside it)")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    width, height = (int(v) for v in args.size.split("x"))
    camera = CameraModel.from_fov(width, height, 70.0)
    scene = HallScene(seed=args.seed)
    walk = plan_walk(WalkSpec(seconds=args.seconds, fall_at=args.fall_at, fall_turn_deg=args.fall_turn, seed=args.seed))
    turn = math.degrees(walk.fall_turn)
    print(f"walk {args.seconds:.0f} s, {walk.frame_t.size} frames, fall at {walk.fall_t} s, turn {turn:.0f} deg")
    print(f"{'map / answer':<56}{'median':>9}{'p90':>9}{'max':>9}{'confident wrong half':>22}{'regained after':>16}")
    results: dict[str, dict] = {}
    plotted = None
    for map_name, positions in (("five positions", FIVE_MAP_POSITIONS), ("centre (the demo's)", [(0.0, 0.0)])):
        fmap = calibrated_hall_map(hall_map(scene, camera, positions), scene, camera)
        settings = CompassSettings(calibrated=True)
        runs = {
            "": compass_fixes(AbsoluteCompass(fmap, settings, camera=camera), render_walk(scene, camera, walk, seed=args.seed))
        }
        if args.learning:
            learner = LearningCompass(fmap, settings, camera=camera)
            frames = render_walk(scene, camera, walk, seed=args.seed)
            runs[", learning"] = online_learning_walk(walk, frames, learner, FilterSettings(bias_bins=args.bias_bins))
            kept, refused = len(learner.learned), learner.refused_frames
            print(f"  (learning: {learner.added_total} features added, {kept} kept, {refused} frames refused)")
        for suffix, predictions in runs.items():
            result = evaluate_walk(walk, predictions, FilterSettings(bias_bins=args.bias_bins))
            plotted = plotted or result
            rows = {"fused, fall signalled": result.fused, "fused, fall not signalled": result.fused_unsignalled}
            rows |= {"compass alone": result.compass, "gyro alone": result.gyro}
            for name, sc in rows.items():
                label = f"{map_name}{suffix}: {name}"
                results[label] = sc.as_dict()
                regained = "-" if sc.recovery_s is None else f"{sc.recovery_s:.1f} s"
                print(
                    f"{label:<56}{sc.median_deg:>8.2f}°{sc.p90_deg:>8.2f}°{sc.max_deg:>8.1f}°{sc.confident_wrong_half:>22}{regained:>16}"
                )
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        payload = {"setup": vars(args) | {"output": str(args.output)}, "results": results}
        args.output.write_text(json.dumps(payload, indent=2) + "\n")
        plot(plotted, walk, args.output.with_suffix(".png"))


if __name__ == "__main__":
    main()
