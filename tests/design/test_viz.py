"""Learning curves from eval.csv: random search as the best member so far, mean +- std over seeds."""

from __future__ import annotations

import numpy as np

from anima.design.train import EVAL_FIELDS
from anima.design.viz import learning_curve, mean_curve


def _write(run, rows):
    run.mkdir(parents=True, exist_ok=True)
    lines = [",".join(EVAL_FIELDS)]
    for it, steps, dist in rows:
        lines.append(",".join(str(v) for v in (it, steps, 10 * dist, dist, 0.0, 0.0, 2)))
    (run / "eval.csv").write_text("\n".join(lines) + "\n")


def test_random_search_curve_is_the_best_member_so_far(tmp_path):
    _write(tmp_path / "rgs" / "member0", [(1, 100, 0.5), (2, 200, 0.8)])
    _write(tmp_path / "rgs" / "member1", [(1, 100, 0.2), (2, 200, 1.5)])
    x, y = learning_curve(tmp_path / "rgs")
    np.testing.assert_array_equal(x, [100, 200, 300, 400])
    np.testing.assert_allclose(y, [0.5, 0.8, 0.8, 1.5])  # member 1's 0.2 does not lower the curve
    _, reward = learning_curve(tmp_path / "rgs", "reward_mean")
    np.testing.assert_allclose(reward, [5, 8, 8, 15])


def test_mean_curve_over_seeds_is_a_step_function_mean(tmp_path):
    _write(tmp_path / "s0", [(1, 100, 1.0), (2, 200, 3.0)])
    _write(tmp_path / "s1", [(1, 100, 0.0), (2, 200, 1.0), (3, 300, 9.0)])
    x, mean, std = mean_curve([tmp_path / "s0", tmp_path / "s1"], points=3)
    np.testing.assert_allclose(x, [100, 150, 200])  # up to the shortest run
    np.testing.assert_allclose(mean, [0.5, 0.5, 2.0])
    np.testing.assert_allclose(std, [0.5, 0.5, 1.0])
