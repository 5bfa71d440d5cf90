"""Q_task and Q_motion: priority queues that keep every item (a full queue refuses with QueueFull, it never
drops silently). Higher priority first; equal priorities in arrival order, oldest first or (``ties="newest"``) newest
first: a Q_task that structured rollouts fill faster than the planners empty it (2-object pick2d, Ray, 60 min: about 4.2k
pushes, 0.65k pops) would otherwise hand the planners only the states of the first minutes' policies."""

from __future__ import annotations

import heapq
import itertools
from typing import Any

from tamp_ocp.errors import TampOcpError
from tamp_ocp.schema import Q_TASK_TIES as TIES


class QueueFull(TampOcpError):
    hint = "raise the queue capacity or run more consumers"


class PriorityQueue:
    def __init__(self, name: str, capacity: int = 10_000, ties: str = "oldest"):
        if ties not in TIES:
            raise ValueError(f"ties={ties!r}: equal priorities are served 'oldest' or 'newest' first")
        self.name, self.capacity, self.ties = name, capacity, ties
        self._heap: list = []
        self._counter = itertools.count()

    def push(self, item: Any, priority: float = 0.0) -> None:
        if len(self._heap) >= self.capacity:
            raise QueueFull(f"queue {self.name} is full ({self.capacity} items)")
        arrival = next(self._counter)
        heapq.heappush(self._heap, (-float(priority), arrival if self.ties == "oldest" else -arrival, item))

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
        # later pushes arrive after every restored item (|arrival| is the count either way)
        self._counter = itertools.count(max((abs(e[1]) for e in self._heap), default=-1) + 1)
