"""anima: simulate, perceive and generate human behavior on one foundation.

Foundation layers: ``motion`` (mocap data), ``humanoid`` (MuJoCo models from skeletons), ``sim``
(environments, control, rendering), ``rl`` (PPO). Systems built on top: ``imitate``, ``design``,
``forecast``, ``traj``, ``perceive``. Every metric lives in ``metrics``.
"""

__version__ = "0.1.0"
