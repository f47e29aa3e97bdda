"""Where HumanEva-I's pelvis and thorax points sit on the body (the constants of ``anima.perceive.ik``).

Medians over every ``Train`` frame (train heads and validation tails, never ``Validate``) of the pelvis
minus the midpoint of the hips and the thorax minus the midpoint of the shoulders, along the body's forward
axis ``(lhip - rhip) x up`` and world up. Run: ``nice -n 19 python3 experiments/perceive_joint_offsets.py``.
"""

import numpy as np

from anima.perceive.humaneva import JOINTS, load_humaneva


def main() -> None:
    joints = np.concatenate([t.joints for t in load_humaneva().all_train_takes()])
    at = {name: joints[:, i] for i, name in enumerate(JOINTS)}
    forward = np.cross(at["lhip"] - at["rhip"], [0.0, 0.0, 1.0])
    forward /= np.linalg.norm(forward, axis=-1, keepdims=True)
    for point, a, b in (("pelvis", "lhip", "rhip"), ("thorax", "lsho", "rsho")):
        d = at[point] - 0.5 * (at[a] + at[b])
        print(f"{point} - mid({a}, {b}): forward {np.median((d * forward).sum(-1)):+.4f} m, "
              f"up {np.median(d[:, 2]):+.4f} m ({len(d)} frames)")


if __name__ == "__main__":
    main()
