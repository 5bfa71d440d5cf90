"""Q_task and Q_motion: priority queues that keep every item (a full queue refuses with QueueFull, it never
drops silently). Higher priority first; equal priorities in arrival order."""

from __future__ import annotations

import heapq
import itertools
from typing import Any

from tamp_ocp.errors import TampOcpError


class QueueFull(TampOcpError):
    hint = "raise the queue capacity or run more consumers"


class PriorityQueue:
    def __init__(self, name: str, capacity: int = 10_000):
        self.name, self.capacity = name, capacity
        self._heap: list = []
        self._counter = itertools.count()

    def push(self, item: Any, priority: float = 0.0) -> None:
        if len(self._heap) >= self.capacity:
            raise QueueFull(f"queue {self.name} is full ({self.capacity} items)")
        heapq.heappush(self._heap, (-float(priority), next(self._counter), item))

    def pop(self) -> Any | None:
        return heapq.heappop(self._heap)[2] if self._heap else None

    def __len__(self) -> int:
        return len(self._heap)

    def entries(self) -> list:
        """Every queued (−priority, arrival, item), for a checkpoint."""
        return list(self._heap)

    def restore(self, entries) -> None:
        """Replace the contents with ``entries()`` of a checkpoint."""
        self._heap = list(entries)
        heapq.heapify(self._heap)
