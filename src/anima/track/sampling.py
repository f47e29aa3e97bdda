"""Hard-negative sampling of clips and start frames (as PHC does): start where the policy fails.

The learner keeps one failure estimate per start segment of the library (``segment_seconds`` of one clip,
see :class:`anima.sim.imitation.ImitationVecEnv`). After each iteration, every segment that started
episodes moves its estimate toward the fraction of those episodes that failed (ended before the clip did):

    f_s <- f_s + rate * (failed_s / episodes_s - f_s)

and segments are drawn with weight ``length_s * (floor + f_s)``: a segment the policy always fails is
drawn up to (1 + floor) / floor times more often per frame than one it has mastered, and none is dropped.
The estimates start at 1 (every segment is hard until shown otherwise). They live in the trainer process
and in the checkpoint (``state_dict``), so ``--resume`` continues with exactly the same weights.
"""

from __future__ import annotations

from typing import Any

import numpy as np


class HardNegativeSampler:
    """The learner-side sampler (:mod:`anima.rl.rollout`'s ``learner`` protocol)."""

    def __init__(self, segment_lengths: np.ndarray, rate: float, floor: float, store: dict | None = None):
        self.lengths = np.asarray(segment_lengths, dtype=np.float64)
        self.rate, self.floor = float(rate), float(floor)
        self.failure = np.ones(len(self.lengths))
        self.store = store if store is not None else {}
        if "hard_negative" in self.store:
            self.load_state_dict(self.store["hard_negative"])

    def weights(self) -> np.ndarray:
        return self.lengths * (self.floor + self.failure)

    def env_state(self) -> dict[str, Any]:
        return {"segment_weights": self.weights()}

    def observe(self, episodes: list[dict[str, float]]) -> None:
        """Fold one iteration's episode records (``track/segment``, ``track/failed``) into the estimates."""
        records = [e for e in episodes if "track/segment" in e]
        if records:
            segment = np.array([int(e["track/segment"]) for e in records])
            failed = np.array([e["track/failed"] for e in records])
            count = np.bincount(segment, minlength=len(self.lengths))
            fails = np.bincount(segment, weights=failed, minlength=len(self.lengths))
            seen = count > 0
            self.failure[seen] += self.rate * (fails[seen] / count[seen] - self.failure[seen])
        self.store["hard_negative"] = self.state_dict()

    def state_dict(self) -> dict[str, Any]:
        return {"failure": self.failure.copy(), "lengths": self.lengths.copy()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        lengths = np.asarray(state["lengths"])
        if lengths.shape != self.lengths.shape or not np.array_equal(lengths, self.lengths):
            raise ValueError("hard-negative state is for a different library (segments differ)")
        self.failure = np.asarray(state["failure"], dtype=np.float64).copy()
