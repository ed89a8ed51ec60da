"""Worker threads follow the machine's load: every core when quiet, one while other
processes keep the cores busy (a 2-thread pool on a loaded 2-core machine was 3-9x slower)."""

from __future__ import annotations

from worker.threads import choose_threads


def test_every_core_when_quiet_one_thread_when_loaded():
    assert choose_threads(2, 0.3) == 2
    assert choose_threads(2, 2.4) == 2  # the job's own two threads
    assert choose_threads(2, 6.0) == 1  # the load
    assert choose_threads(1, 9.0) == 1
    assert choose_threads(16, 12.0) == 16
