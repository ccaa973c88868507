"""The 6-DOF shortcut of frames without attitude: decisions and CPU against the full 6-DOF try.

For every test view of each set (predicted without its attitude), the 2D-3D matches the compass
hands to its 3-D pose are solved both ways:

- **full** (the path before the shortcut): the 6-DOF solve first; a solved tilt within
  ``mount_agrees`` hands back to the gravity-aware (4-DOF) pose, one past ``MAX_TILT_CHANGE`` is
  refused, any other answers;
- **shortcut** (``AbsoluteCompass._pose_of_unknown_attitude``): the 6-DOF RANSAC; within
  ``RANSAC_LEVEL`` of the mount's tilt the 4-DOF pose and one Gauss-Newton step of the 6-DOF
  problem from it (``pose6d.attitude_step``), and within ``MOUNT_FIT_MARGIN`` of ``mount_agrees``'
  bounds the 6-DOF refinement is skipped.

Reported per set: how the full path decided (``agree``, ``disagree``, ``refused``, ``none``),
how many views the shortcut skipped, the **mismatches** (views skipped where the full 6-DOF solve
would not have handed back to the 4-DOF pose), and the CPU time (``time.process_time``) of the
3-D pose step per view both ways, measured alternately on the same matches.

    PYTHONPATH=src python benchmarks/pose6d_shortcut.py --sets /tmp/hall5 ../shared/data/fountain-P11 \\
        ../shared/data/strecha/* --detectors orb sift --every 4 -o benchmarks/results/pose6d_shortcut.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from viscompass.absolute import AbsoluteCompass, finished_map  # noqa: E402
from viscompass.absolute import compass as compass_module  # noqa: E402
from viscompass.absolute.pose3d import solve_pose3d  # noqa: E402
from viscompass.absolute.pose6d import body_rays, solve_pose6d  # noqa: E402
from viscompass.camera import CameraModel  # noqa: E402
from viscompass.features import create_detector  # noqa: E402
from viscompass.images import read_image  # noqa: E402
from viscompass.io import load_dataset  # noqa: E402
from viscompass.io.map_build import dataset_map  # noqa: E402


def captured_matches(folder: Path, detector: str, every: int) -> list[tuple[Any, ...]]:
    """The inputs of the compass's 3-D pose step for every ``every``-th test view (no attitude)."""
    fmap, _ = dataset_map(folder / "map", create_detector(detector, 1000))
    test = load_dataset(folder / "test")
    camera = CameraModel.from_camera_info(test.camera_file) if test.camera_file else None
    compass = AbsoluteCompass(finished_map(fmap), camera=camera)
    cases: list[tuple[Any, ...]] = []
    original = AbsoluteCompass._pose3d_answer

    def spy(self, estimate, matched, detections, query, votes, prior):  # type: ignore[no-untyped-def]
        ids = self._points3d.ids[self._map_rows[matched]]
        on_point = np.flatnonzero(ids >= 0)
        _, first = np.unique(ids[on_point], return_index=True)
        pick = on_point[np.sort(first)]
        rays = detections.rays[query][pick]
        cases.append((self._points3d.xyz[ids[pick]], self._points3d.sigma[ids[pick]], rays, detections, prior, self))
        return original(self, estimate, matched, detections, query, votes, prior)

    AbsoluteCompass._pose3d_answer = spy  # type: ignore[method-assign]
    try:
        for entry in test.entries[::every]:
            compass.predict(read_image(entry.path))
    finally:
        AbsoluteCompass._pose3d_answer = original  # type: ignore[method-assign]
    return cases


def full_path(case: tuple[Any, ...]) -> str:
    """How the 6-DOF-first path decides: ``agree`` (4-DOF answers), ``disagree``, ``refused``, ``none``."""
    xyz, sigma, rays, detections, prior, _ = case
    focal, mount = detections.focal_px, detections.mount
    free = solve_pose6d(xyz, sigma, body_rays(rays, mount), focal, mount_yaw=mount.yaw, prior=prior)
    decision = "none"
    if free is not None and free.attitude is not None and free.attitude_cov is not None:
        change = np.array([free.attitude[0] - mount.pitch, free.attitude[1] - mount.roll])
        if float(np.hypot(*change)) > compass_module.MAX_TILT_CHANGE:
            decision = "refused"
        else:
            decision = "agree" if compass_module.mount_agrees(change, free.attitude_cov) else "disagree"
    if decision in ("agree", "none"):
        solve_pose3d(xyz, sigma, rays, focal, prior=prior)
    return decision


def shortcut(case: tuple[Any, ...]) -> bool:
    """Whether the compass's path skips the 6-DOF refinement (it solves the pose either way)."""
    xyz, sigma, rays, detections, prior, compass = case
    refined = []
    solve = compass_module.solve_pose6d
    compass_module.solve_pose6d = lambda *a, **k: refined.append(1) or solve(*a, **k)
    try:
        compass._pose_of_unknown_attitude(xyz, sigma, rays, detections, prior)
    finally:
        compass_module.solve_pose6d = solve
    return not refined


def run(cases: list[tuple[Any, ...]]) -> dict[str, Any]:
    decisions: dict[str, int] = {}
    skipped, mismatches, cpu_full, cpu_short = 0, 0, 0.0, 0.0
    for case in cases:
        c0 = time.process_time()
        decision = full_path(case)
        c1 = time.process_time()
        skip = shortcut(case)
        cpu_full, cpu_short = cpu_full + c1 - c0, cpu_short + time.process_time() - c1
        decisions[decision] = decisions.get(decision, 0) + 1
        skipped += int(skip)
        mismatches += int(skip and decision in ("disagree", "refused"))
    n = max(1, len(cases))
    return {
        "views": len(cases),
        "full_path": decisions,
        "skipped": skipped,
        "mismatches": mismatches,
        "cpu_ms_full": round(1e3 * cpu_full / n, 2),
        "cpu_ms_shortcut": round(1e3 * cpu_short / n, 2),
        "cpu_ratio": round(cpu_short / cpu_full, 3) if cpu_full > 0 else None,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sets", nargs="+", type=Path, required=True, help="dataset pairs SET/map, SET/test")
    parser.add_argument("--detectors", nargs="+", default=["orb", "sift"])
    parser.add_argument("--every", type=int, default=1, help="take every N-th test view of a hall set")
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args(argv)
    out: dict[str, Any] = {}
    for folder in args.sets:
        for det in args.detectors:
            key = f"{folder.parent.name}/{folder.name} {det}"
            out[key] = run(captured_matches(folder, det, args.every if "hall" in folder.name else 1))
            print(key, out[key], flush=True)
    if args.output is not None:
        args.output.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
