"""Check a clip's capture rate against gravity: in flight the body's center of mass falls at 9.81 m/s^2.

Usage: ``python experiments/clip_rate_check.py CLIP.amc... [--skeleton ASF]``. For each clip, the frames
where every joint is at least 15 cm above the clip's lowest point are taken as airborne; the mean joint
height stands in for the center of mass. At the right frame rate its median vertical acceleration there
is about -9.8 m/s^2; a clip read at twice its true rate shows about -39 (accelerations scale with rate^2).
"""

from __future__ import annotations

import argparse

import numpy as np

from anima.motion import load_motion


def flight_acceleration(path: str, skeleton: str | None) -> tuple[float, int, float | None]:
    motion = load_motion(path, skeleton=skeleton)
    heights = motion.global_positions()[..., 2]
    airborne = heights.min(axis=1) > heights.min() + 0.15
    center = heights.mean(axis=1)
    accel = (center[2:] - 2 * center[1:-1] + center[:-2]) * motion.fps**2
    inside = airborne[1:-1]
    return motion.fps, int(inside.sum()), float(np.median(accel[inside])) if inside.any() else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("clips", nargs="+")
    ap.add_argument("--skeleton", default=None)
    args = ap.parse_args()
    for clip in args.clips:
        fps, frames, accel = flight_acceleration(clip, args.skeleton)
        verdict = "no flight phase" if accel is None else f"{accel:.1f} m/s^2 in flight"
        implied = "" if accel is None else f", implied rate {fps * np.sqrt(9.81 / max(-accel, 1e-6)):.0f} Hz"
        print(f"{clip}: read at {fps:.0f} Hz, {frames} airborne frames, {verdict}{implied}")


if __name__ == "__main__":
    main()
