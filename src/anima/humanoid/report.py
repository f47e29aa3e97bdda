"""How well every clip retargets onto a humanoid: ``python -m anima.humanoid.report [FOLDER...]``.

Prints one line per data folder (default: each folder of the shared data's ``mocap/``): clips, frames,
mean and lowest bone-direction cosine (:func:`anima.humanoid.bone_direction_cosines`), and retarget CPU
time per frame. Default humanoid: ``cmu08``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from anima.humanoid.joint_map import joint_map_between
from anima.humanoid.presets import load_preset
from anima.humanoid.retarget import bone_direction_cosines, retarget
from anima.motion import load_motion
from anima.paths import require_data


def clips_under(folder: Path) -> list[Path]:
    """Every humanoid clip: ASF/AMC and BVH anywhere, DeepMimic motions and AMP motions in their folders."""
    clips = sorted(folder.rglob("*.amc")) + sorted(folder.rglob("*.bvh"))
    return clips + sorted(folder.rglob("motions/*.txt")) + sorted(folder.rglob("amp_motions/*.npy"))


def family_report(family: Path, target_name: str = "cmu08") -> str:
    """One line for the clips of one data folder (see the module docstring)."""
    target = load_preset(target_name)
    rows = []
    for path in clips_under(family):
        motion = load_motion(path)
        start = time.process_time()
        moved = retarget(motion, target)
        seconds = time.process_time() - start
        cosines = list(bone_direction_cosines(motion, moved, joint_map_between(motion.skeleton, target)[0]).values())
        rows.append((float(np.mean(cosines)), min(cosines), seconds, motion.num_frames))
    v = np.array(rows)
    return (f"{family.name}: {len(v)} clips, {int(v[:, 3].sum())} frames, bone-direction cosine mean "
            f"{v[:, 0].mean():.4f} (lowest clip mean {v[:, 0].min():.4f}), lowest bone {v[:, 1].min():.4f}, "
            f"{v[:, 2].sum() / v[:, 3].sum() * 1000:.2f} CPU ms per frame")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="*", type=Path, help="data folders (default: each folder of mocap/)")
    parser.add_argument("--humanoid", default="cmu08")
    args = parser.parse_args(argv)
    folders = args.folders or sorted(p for p in require_data("mocap").iterdir() if p.is_dir())
    for family in folders:
        if clips_under(family):
            print(family_report(family, args.humanoid), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
