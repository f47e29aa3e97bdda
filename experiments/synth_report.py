"""The tables of docs/results/synthesize.md: test and validation MAE / FAE / APD of the shipped models.

    nice -n 19 python3 experiments/synth_report.py > /tmp/synth_report.md

Same scoring as ``anima synthesize eval`` (10 samples averaged for kappa, seed 0), plus the zero-velocity
reference (the last observed joint angles held for 2 s) and the thesis's Human3.6M numbers beside.
"""

from __future__ import annotations

import numpy as np
import torch

from anima.metrics.synthesis import segment_apd, synthesis_scores
from anima.synthesize.checkpoints import Predictor, joint_angles, shipped_path
from anima.synthesize.data import FPS, FUTURE, PAST, PROTOCOLS, SynthData, load_protocol
from anima.synthesize.evaluate import score_windows
from anima.synthesize.features import features_to_qpos
from anima.synthesize.kinematic import kinematic_rollout
from anima.synthesize.models import MODELS

THESIS = {  # rfc:table:quan, Human3.6M, (MAE, FAE) per protocol; kappa's row is the thesis's physics result
    "mix": {"kappa": "2.498 / 2.893 (RFC-Implicit, tracked)", "erd": "2.770 / 3.223", "aclstm": "2.909 / 3.315"},
    "cross": {"kappa": "2.377 / 2.802 (RFC-Implicit, tracked)", "erd": "3.066 / 3.578", "aclstm": "3.386 / 3.860"},
}


def zero_velocity(windows: np.ndarray) -> dict[str, float]:
    angles = joint_angles(windows)
    hold = np.repeat(angles[:, PAST - 1 : PAST], angles.shape[1] - PAST, axis=1)[:, None]
    return synthesis_scores(hold, angles[:, PAST:])


def chained_diversity(predictor: Predictor, data: SynthData, segments: int = 5, seeds: int = 10) -> None:
    """APD across seeds of each 2 s segment of kinematic-only rollouts from the start of every test clip."""
    apd = np.zeros(segments)
    heights = []
    starts = [c for c in data.clips["test"] if len(c.features) > PAST]
    for clip in starts:
        start = features_to_qpos(clip.features[: PAST + 1], clip.start_pos, clip.start_heading, FPS)
        runs = np.stack([kinematic_rollout(predictor, start, segments, seed) for seed in range(seeds)])
        heights.append(runs[:, :, 2])
        for i in range(segments):
            apd[i] += segment_apd(runs[:, i * FUTURE : (i + 1) * FUTURE, 7:]) / len(starts)
    h = np.concatenate([x.ravel() for x in heights])
    print(f"\nkappa ({data.protocol}), {segments} chained segments x {seeds} seeds from the first 31 frames of each of "
          f"{len(starts)} test clips: APD across seeds per 2 s segment " + ", ".join(f"{a:.2f}" for a in apd)
          + f"; root height {h.min():.2f}..{h.max():.2f} m (median {np.median(h):.2f})")


def main() -> None:
    torch.set_num_threads(1)
    for protocol in PROTOCOLS:
        data = load_protocol(protocol)
        print(f"\n### {protocol}: {len(data.test_windows)} test windows, {len(data.val_windows)} validation windows\n")
        print("| method | test MAE | test FAE | test APD | val MAE | val FAE | steps | CPU s | params "
              "| thesis H3.6M MAE / FAE |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for model in MODELS:
            predictor = Predictor.load(shipped_path(protocol, model))
            test = score_windows(predictor, data.test_windows)
            val = score_windows(predictor, data.val_windows)
            params = sum(p.numel() for p in predictor.model.parameters())
            p = predictor.payload
            print(f"| {model} | {test['mae']:.3f} | {test['fae']:.3f} | {test['apd']:.3f} | {val['mae']:.3f} | "
                  f"{val['fae']:.3f} | {p['step']} | {p['cpu_seconds']:.0f} | {params / 1e3:.0f}k | "
                  f"{THESIS[protocol][model]} |")
        test, val = zero_velocity(data.test_windows), zero_velocity(data.val_windows)
        print(f"| zero velocity | {test['mae']:.3f} | {test['fae']:.3f} | 0 | {val['mae']:.3f} | {val['fae']:.3f} "
              "| - | - | - | - |")
        chained_diversity(Predictor.load(shipped_path(protocol, "kappa")), data)


if __name__ == "__main__":
    main()
