"""How well every clip under a folder retargets onto a humanoid: ``python -m anima.humanoid.report [FOLDER]``.

Prints one line per clip family (the folder below ``mocap/``): clips, mean and lowest bone-direction
cosine (:func:`anima.humanoid.bone_direction_cosines`), and CPU seconds per clip. Default folder: the
shared data's ``mocap``; default humanoid: ``cmu08``.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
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
    clips += sorted(folder.glob("deepmimic/motions/*.txt"))
    return clips + sorted(folder.glob("amp_isaacgymenvs/amp_motions/*.npy"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", type=Path)
    parser.add_argument("--humanoid", default="cmu08")
    args = parser.parse_args(argv)
    folder = args.folder or require_data("mocap")
    target = load_preset(args.humanoid)
    rows: dict[str, list[tuple[float, float, float]]] = defaultdict(list)
    for path in clips_under(folder):
        motion = load_motion(path)
        start = time.process_time()
        moved = retarget(motion, target)
        seconds = time.process_time() - start
        cosines = list(bone_direction_cosines(motion, moved, joint_map_between(motion.skeleton, target)[0]).values())
        rows[path.relative_to(folder).parts[0]].append((float(np.mean(cosines)), min(cosines), seconds))
    for family, values in sorted(rows.items()):
        v = np.array(values)
        print(f"{family}: {len(v)} clips, bone-direction cosine mean {v[:, 0].mean():.4f} (lowest clip mean "
              f"{v[:, 0].min():.4f}), lowest bone {v[:, 1].min():.4f}, {v[:, 2].mean():.2f} CPU s per clip")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
