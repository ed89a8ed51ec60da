"""Progress of a long import: ``progress(stage, done, total)``, reported by :class:`Ticker`."""

from __future__ import annotations

import time
from collections.abc import Callable

Progress = Callable[[str, int, int], None]
"""progress(stage, done, total)"""

PROGRESS_INTERVAL_S = 0.25


def no_progress(stage: str, done: int, total: int) -> None:
    return None


class Ticker:
    """Reports one stage's progress: at the start, then whenever ``every`` more items are
    done (2% of the total, at least 50) or ``interval`` seconds have passed, and at the end."""

    def __init__(
        self,
        progress: Progress,
        stage: str,
        total: int,
        *,
        interval: float = PROGRESS_INTERVAL_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.progress, self.stage, self.total = progress, stage, total
        self.every = max(50, total // 50)
        self.interval, self.clock = interval, clock
        self.last_done = 0
        self.last_t = clock()
        progress(stage, 0, total)

    def __call__(self, done: int) -> None:
        if done <= self.last_done:
            return
        now = self.clock()
        if done >= self.total or done - self.last_done >= self.every or now - self.last_t >= self.interval:
            self.last_done, self.last_t = done, now
            self.progress(self.stage, done, self.total)

    def finish(self) -> None:
        """The final report, if the last item's was not made yet."""
        if self.last_done < self.total:
            self.last_done = self.total
            self.progress(self.stage, self.total, self.total)
