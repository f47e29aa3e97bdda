"""How endless synthesis recovers after a fall, chosen on validation seeds (10-14; the report reads 0-4).

    OMP_NUM_THREADS=1 nice -n 19 python3 experiments/synth_recovery_choice.py TRACKER[,TRACKER...] VARIANT[,...]

Variants: ``reference`` (reset onto kappa's reference, the thesis's loop), ``lift`` (the shipped rule: a
window of the start clip placed where the humanoid fell, lifted only where a geom would be in the floor),
``touch`` (the same, moved up or down so its lowest geom touches the floor); a ``-r3`` suffix adds the
lookahead ``--retries 3``. Each variant runs seeds 10-14 for 2 simulated minutes each (the walk start and
shipped mix kappa of ``anima synthesize``) and prints the falls in the 10 minutes, the first fall of each
seed, foot sliding and residual force (means over seeds), rejected proposals, followed proposals and CPU s.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import torch

from anima.synthesize import endless
from anima.synthesize.checkpoints import Predictor, shipped_path
from anima.synthesize.data import FPS
from anima.synthesize.endless import clip_qpos, floor_clearance, start_frames, summary, synthesize
from anima.track.runs import load_tracker

SEEDS = range(10, 15)
SEGMENTS = 60  # 2 simulated minutes per seed
LIFTED = endless.Recovery.window


def touching(self: endless.Recovery, fallen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ``touch`` variant: the lifted window moved down again until its lowest geom touches the floor."""
    window, qvel = LIFTED(self, fallen)
    window[:, 2] -= floor_clearance(self.model, window[-1])
    return window, qvel


def run(tracker: str, variant: str, predictor: Predictor, clip: np.ndarray) -> None:
    cfg, policy, _ = load_tracker(tracker)
    endless.Recovery.window = touching if variant.startswith("touch") else LIFTED
    retries = 3 if variant.endswith("-r3") else 0
    recover_from = None if variant.startswith("reference") else clip
    cpu, rows, firsts = time.process_time(), [], []
    for seed in SEEDS:
        result = synthesize(predictor, policy, cfg.env_config(), start_frames(clip, seed), SEGMENTS, seed, retries,
                            recover_from=recover_from)
        rows.append(summary(result))
        firsts.append(f"{result.fall_frames[0] / FPS:.1f}" if result.fall_frames else "never")
    print(f"{tracker} {variant}: falls {sum(r['falls'] for r in rows)} in {len(rows) * 2} min, first fall "
          f"{', '.join(firsts)} s, foot sliding {np.mean([r['foot_sliding_mm'] for r in rows]):.1f} mm/frame, "
          f"residual force {np.mean([r['residual_force_n'] for r in rows]):.1f} N, rejected "
          f"{sum(r['rejected'] for r in rows)}, proposals {sum(r['segments'] for r in rows)}, "
          f"{time.process_time() - cpu:.0f} CPU s", flush=True)


def main() -> None:
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    torch.set_num_threads(1)
    predictor, clip = Predictor.load(shipped_path("mix", "kappa")), clip_qpos()
    for tracker in sys.argv[1].split(","):
        for variant in sys.argv[2].split(","):
            run(tracker, variant, predictor, clip)


if __name__ == "__main__":
    main()
