"""``anima sweep``: a grid of training runs (seeds x clips x config overrides) as Ray tasks, one table.

- :mod:`anima.sweep.grid`: :class:`SweepConfig` (the YAML schema) and the grid of :class:`RunSpec`;
- :mod:`anima.sweep.run`: one run (the command's own train and evaluate CLI, in a normal run folder) and
  the sweep over Ray, with the table (CSV + markdown) of every run's evaluation.
"""

from anima.sweep.grid import RunSpec, SweepConfig, expand_grid, load_sweep

__all__ = ["RunSpec", "SweepConfig", "expand_grid", "load_sweep"]
