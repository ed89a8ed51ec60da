"""Worker-only settings (prefix ``BACKSEAT_``), beside backend.core.config.Settings.

The sweep's timings are here: a running job's worker writes a heartbeat every
``job_heartbeat_s``; a job whose heartbeat is older than ``job_stale_after_s`` is an
orphan (its worker died) and the sweep, run at worker start and every
``job_sweep_interval_s``, re-queues it until it has been started ``max_attempts`` times."""

from __future__ import annotations

import os
from functools import lru_cache

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class WorkerSettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="BACKSEAT_", env_file=None, extra="ignore")

    job_heartbeat_s: float = Field(5.0, gt=0)
    """Seconds between a running job's heartbeats (each also reads the cancel flag)."""
    job_stale_after_s: float = Field(60.0, gt=0)
    """A running job without a heartbeat for this long is orphaned; keep it >> job_heartbeat_s."""
    job_sweep_interval_s: float = Field(30.0, gt=0)
    """Seconds between orphan sweeps in each worker (also one sweep at worker start)."""
    job_resend_queued_after_s: float = Field(300.0, gt=0)
    """A job still queued this long after its message was sent gets the message again: a
    broker that lost its queue (a Redis restart without persistence) loses no job. The
    duplicate is harmless: the task's claim ignores a job already running or finished."""
    job_max_attempts: int = Field(3, ge=1)
    """New jobs: how many times a worker may start one before it is failed for good."""
    job_metrics_interval_s: float = Field(0.5, ge=0)
    """At most one step-metrics row (and job progress update) per this many seconds."""
    worker_threads: int = Field(0, ge=0)
    """torch and OpenCV threads per worker process; 0: the CPU count."""
    broker_unacked_restore_interval_s: int = Field(60, ge=1)
    """Redis: seconds between scans that restore unacked messages older than the
    visibility timeout (the broker's own redelivery; the sweep does not rely on it)."""

    @property
    def threads(self) -> int:
        return self.worker_threads or (os.cpu_count() or 1)


@lru_cache
def get_worker_settings() -> WorkerSettings:
    return WorkerSettings()
