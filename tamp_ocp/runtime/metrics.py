"""A run's training metrics: one row per iteration (inline) or round (ray), appended to ``metrics.csv`` in the
run directory and written to TensorBoard (``tb/``), both keyed by the row's ``step_key`` column."""

from __future__ import annotations

import csv
from pathlib import Path


class MetricsLog:
    def __init__(self, out_dir: str | Path, step_key: str = "iteration"):
        self.out_dir, self.step_key = Path(out_dir), step_key
        self._tb = None

    def write(self, row: dict) -> None:
        path = self.out_dir / "metrics.csv"
        new = not path.exists()
        with open(path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(row))
            if new:
                w.writeheader()
            w.writerow(row)
        if self._tb is None:
            from torch.utils.tensorboard import SummaryWriter

            self._tb = SummaryWriter(str(self.out_dir / "tb"))
        for k, v in row.items():
            if k != self.step_key:
                self._tb.add_scalar(k, v, row[self.step_key])

    def close(self) -> None:
        if self._tb is not None:
            self._tb.close()
