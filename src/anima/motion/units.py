"""Length units of motion files, and inferring one from a plausible human height.

A BVH (or AMP ``.npy``) file does not say its unit. People stand 1.4-2.1 m tall, and the candidate units
are far enough apart (m, cm, mm, inches, and the CMU unit of 0.056444 m that the most common CMU BVH
release keeps) that a skeleton's height in file units picks one: the unit whose height in meters is
closest to 1.7 m on a log scale.
"""

from __future__ import annotations

import numpy as np

# meters per file unit
UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "cmu": 0.056444}
TYPICAL_HEIGHT_M = 1.7


def unit_scale(name: str) -> float:
    """Meters per unit for a unit name (``m``, ``cm``, ``mm``, ``inch``, ``cmu``)."""
    try:
        return UNITS[name.lower()]
    except KeyError:
        raise ValueError(f"unknown unit {name!r}; units: {', '.join(UNITS)}") from None


def infer_unit(height_in_units: float) -> str:
    """The unit under which a skeleton ``height_in_units`` tall is closest to a typical human height."""
    if not np.isfinite(height_in_units) or height_in_units <= 0:
        raise ValueError(f"cannot infer a unit from height {height_in_units}")
    return min(UNITS, key=lambda u: abs(np.log(height_in_units * UNITS[u] / TYPICAL_HEIGHT_M)))


def standing_height(up_positions: np.ndarray) -> float:
    """Standing height (file units) from joint heights [T, J]: the largest head-to-toe span over the clip
    (a clip may start crouched or inverted, but a person stretches to full height at some frame)."""
    step = max(1, len(up_positions) // 50)  # ~50 frames suffice
    return float(np.ptp(up_positions[::step], axis=1).max())
