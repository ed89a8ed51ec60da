"""How many threads torch and OpenCV use in a worker, chosen by the machine's load.

With ``worker_threads`` 0 (the default) a worker uses every core while the machine is quiet
and one thread while other processes keep the cores busy: an intra-op thread pool waits at
every operation for its slowest thread, and on a loaded machine one of them is usually off
its core. Measured on 2 cores at load average ~19 (bench/results/demo_quality-backseat.json
has the run): a PilotNet training step took 2.3-2.6 s on one thread against 8.1 s on two, a
batch-of-8 forward pass 174-188 ms against 1,627 ms. A set ``worker_threads`` is kept as is.

Jobs re-check the load as they report progress (at most every ``RECHECK_S``), so a long job
follows the machine's load."""

from __future__ import annotations

import logging
import os
import time

from backend.core.config import get_settings

log = logging.getLogger(__name__)

RECHECK_S = 15.0
_current: int | None = None
_checked_at = -1e18


def choose_threads(cpus: int, load_1min: float) -> int:
    """Every core on a quiet machine; one once the runnable processes outnumber the cores
    (a job's own threads count in the load, hence the half-core margin)."""
    return 1 if cpus > 1 and load_1min > cpus + 0.5 else cpus


def wanted_threads() -> int:
    s = get_settings()
    if s.worker_threads:
        return s.worker_threads
    cpus = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except OSError:  # no load average on this platform: every core
        return cpus
    return choose_threads(cpus, load)


def set_threads(*, force: bool = True) -> int:
    """Set torch's and OpenCV's thread counts (unless ``force``, at most every RECHECK_S and
    only when they change); returns the count in use."""
    global _current, _checked_at
    now = time.monotonic()
    if not force and now - _checked_at < RECHECK_S:
        return _current or 0
    _checked_at = now
    n = wanted_threads()
    if n != _current:
        import cv2
        import torch

        torch.set_num_threads(n)
        cv2.setNumThreads(n)
        log.info("torch and OpenCV use %d threads (load average %.1f)", n, os.getloadavg()[0])
        _current = n
    return n
