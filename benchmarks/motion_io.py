"""Frames per second of parsing + forward kinematics for each motion format, and of headless replay.

Usage: ``python benchmarks/motion_io.py [--data DIR]``. Uses the shipped CMU walk, and the shared data's
BVH and DeepMimic clips when present. Each line: ``<format>: parse F frames/s, fk F frames/s``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from anima.motion import load_motion
from anima.paths import MOCAP_ASSETS, data_root


def _rate(fn, frames: int, repeats: int = 3) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return frames / best


def bench(label: str, path: Path, skeleton: Path | None = None) -> None:
    motion = load_motion(path, skeleton=skeleton)
    parse = _rate(lambda: load_motion(path, skeleton=skeleton), motion.num_frames)
    fk = _rate(motion.global_positions, motion.num_frames)
    print(f"{label} ({path.name}, {motion.num_frames} frames, {motion.skeleton.num_joints} joints): "
          f"parse {parse:,.0f} frames/s, fk {fk:,.0f} frames/s", flush=True)


def bench_replay(path: Path, skeleton: Path) -> None:
    from anima.motion.replay import replay

    motion = load_motion(path, skeleton=skeleton).resample(30)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        replay(motion, Path(tmp) / "walk.mp4", fps=30, width=320, height=240)
        dt = time.perf_counter() - t0
    print(f"replay 320x240 MP4 (render + encode): {motion.num_frames / dt:.1f} frames/s", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=data_root())
    args = ap.parse_args()
    walk, asf = MOCAP_ASSETS / "02_01.amc", MOCAP_ASSETS / "08.asf"
    bench("asf/amc", walk, asf)
    if args.data:
        mocap = args.data / "mocap"
        bench("bvh (iClone)", mocap / "cmu_bvh_iclone/subjects/002/002_01.bvh")
        bench("deepmimic", mocap / "deepmimic/motions/humanoid3d_walk.txt")
    bench_replay(walk, asf)


if __name__ == "__main__":
    main()
