"""Motion data: readers (ASF/AMC, BVH, DeepMimic, AMP/ASE .npy), the ``Motion`` type, resampling, rotations.

Every ``Motion`` is Z up and in meters. Start with :func:`load_motion`.
"""

from anima.motion.bvh import read_bvh, write_bvh
from anima.motion.io import load_motion
from anima.motion.motion import DEFAULT_FPS, Motion
from anima.motion.skeleton import Joint, Skeleton

__all__ = ["DEFAULT_FPS", "Joint", "Motion", "Skeleton", "load_motion", "read_bvh", "write_bvh"]
