"""anima: simulate, perceive and generate human behavior on one foundation.

Foundation layers: ``motion`` (mocap data), ``humanoid`` (MuJoCo models from skeletons), ``sim``
(environments, control, rendering), ``rl`` (PPO). Systems built on top: ``imitate``, ``design``,
``forecast``, ``traj``, ``perceive``. Every metric lives in ``metrics``.
"""

__version__ = "0.1.0"


def _choose_gl_backend() -> None:
    """MuJoCo reads MUJOCO_GL when first imported, so anima picks a headless backend before that:
    EGL when libEGL is present, else OSMesa. A user's own MUJOCO_GL (or a display) is left alone."""
    import ctypes.util
    import os

    if os.environ.get("MUJOCO_GL") or os.environ.get("DISPLAY"):
        return
    for backend, lib in (("egl", "EGL"), ("osmesa", "OSMesa")):
        if ctypes.util.find_library(lib):
            os.environ["MUJOCO_GL"] = backend
            os.environ.setdefault("PYOPENGL_PLATFORM", backend)
            return


_choose_gl_backend()
