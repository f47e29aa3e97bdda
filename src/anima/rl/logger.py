"""Scalar logging for trainers: one CSV row per iteration (columns = union of keys seen) plus TensorBoard.

The CSV is rewritten atomically each time (runs have at most a few thousand rows), so a reader or a killed
run never leaves half a row; on resume the rows after the checkpoint's iteration are dropped and TensorBoard
purges its events after that step, so curves do not double back.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

from anima.atomic import atomic_write_text


class ScalarLogger:
    """Write ``{name: float}`` dicts keyed by ``step`` to ``run_dir/progress.csv`` and TensorBoard."""

    def __init__(self, run_dir: str | Path, resume_step: int | None = None, tensorboard: bool = True):
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.csv_path = self.run_dir / "progress.csv"
        self.rows: list[dict[str, Any]] = []
        if resume_step is not None and self.csv_path.is_file():
            with open(self.csv_path, newline="") as f:
                self.rows = [r for r in csv.DictReader(f) if float(r.get("iteration") or 0) <= resume_step]
        self.columns: list[str] = []
        for row in self.rows:
            self._add_columns(row)
        self.writer = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self.writer = SummaryWriter(str(self.run_dir / "tb"), purge_step=resume_step)

    def _add_columns(self, row: dict[str, Any]) -> None:
        for k in row:
            if k not in self.columns:
                self.columns.append(k)

    def text(self, tag: str, text: str) -> None:
        if self.writer is not None:
            self.writer.add_text(tag, text)

    def log(self, step: int, scalars: dict[str, float]) -> None:
        row = {"iteration": step, **scalars}
        self.rows.append(row)
        self._add_columns(row)
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=self.columns, restval="")
        w.writeheader()
        w.writerows(self.rows)
        atomic_write_text(self.csv_path, buf.getvalue())
        if self.writer is not None:
            for k, v in scalars.items():
                if isinstance(v, int | float) and math.isfinite(v):
                    self.writer.add_scalar(k, v, step)
            self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
