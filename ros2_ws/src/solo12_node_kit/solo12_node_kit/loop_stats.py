"""Rolling timing statistics for the nodes' loops (policy inference, period, latency; hardware period).

A fixed-size ring of the latest samples: the 1 Hz diagnostics report the
median, p99 and max of what a loop did recently, and the benches read the
same figures over a whole run by sizing the ring to hold it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StatsSummary:
    count: int
    median: float
    p99: float
    max: float
    mean: float

    def as_dict(self, prefix: str, unit: str) -> dict[str, str]:
        """Diagnostics key/values: e.g. inference_ms_median -> '0.071'."""
        return {
            f"{prefix}_{unit}_median": f"{self.median:.3f}",
            f"{prefix}_{unit}_p99": f"{self.p99:.3f}",
            f"{prefix}_{unit}_max": f"{self.max:.3f}",
            f"{prefix}_count": str(self.count),
        }


EMPTY = StatsSummary(count=0, median=float("nan"), p99=float("nan"), max=float("nan"), mean=float("nan"))


class RollingStats:
    """The latest `capacity` samples; non-finite samples are ignored."""

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self._buf = np.zeros(capacity)
        self._next = 0
        self._count = 0

    def add(self, value: float) -> None:
        if not np.isfinite(value):
            return
        self._buf[self._next] = value
        self._next = (self._next + 1) % len(self._buf)
        self._count = min(self._count + 1, len(self._buf))

    def __len__(self) -> int:
        return self._count

    def values(self) -> np.ndarray:
        """Samples held, oldest first."""
        if self._count < len(self._buf):
            return self._buf[: self._count].copy()
        return np.roll(self._buf, -self._next)

    def summary(self) -> StatsSummary:
        if self._count == 0:
            return EMPTY
        data = self._buf[: self._count]
        return StatsSummary(
            count=self._count,
            median=float(np.median(data)),
            p99=float(np.percentile(data, 99)),
            max=float(np.max(data)),
            mean=float(np.mean(data)),
        )

    def clear(self) -> None:
        self._next = 0
        self._count = 0
