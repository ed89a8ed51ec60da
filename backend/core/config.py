"""All settings in one place, read from the environment (prefix ``BACKSEAT_``).

The defaults are the embedded set-up: everything under ``var/`` of the working
directory, nothing to install. Production sets the URLs to PostgreSQL, Redis and
S3-compatible storage (see docker-compose.yml)."""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from backseat.feedback import DEFAULT_THETA_MAX_DEG

PLACEHOLDER_SECRET = "change-me"


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="BACKSEAT_", env_file=None, extra="ignore")

    env: Literal["development", "test", "production"] = "development"
    """development and test accept the placeholder secret; production refuses it."""
    data_dir: Path = Path("var")
    """Root of everything the embedded set-up writes (database, broker folders, storage)."""
    database_url: str = ""
    """SQLAlchemy URL; default: SQLite at <data_dir>/backseat.sqlite. PostgreSQL: postgresql+psycopg://..."""
    broker_url: str = ""
    """Celery broker; default: the filesystem broker under <data_dir>/broker. Production: redis://..."""
    result_backend: str = ""
    """Celery result backend (only ping uses it; job state lives in the database)."""
    storage_url: str = ""
    """fsspec URL for frames and artifacts; default: <data_dir>/storage. Production: s3://bucket/prefix."""
    storage_options: dict[str, str] = Field(default_factory=dict)
    """Extra fsspec options, e.g. {"endpoint_url": "http://minio:9000"} as JSON."""
    secret_key: str = PLACEHOLDER_SECRET
    """Signs nothing reversible today but keys CSRF/session derivations; must be set in production."""
    theta_max_deg: float = Field(DEFAULT_THETA_MAX_DEG, gt=0, le=90)
    """Default maximum steering angle for new drives (each drive keeps its own)."""
    log_level: str = "INFO"
    cookie_secure: bool = True
    """Session cookies carry the Secure flag (browsers accept it on http://localhost too)."""
    session_hours: float = Field(12.0, gt=0)
    login_max_failures: int = Field(5, ge=1)
    """Failed logins in a row for one (username, client address) before that pair is locked
    out for ``login_lock_seconds``; each further failure doubles the wait. Other addresses
    can still log in to the account (backend.services.login_throttle)."""
    login_lock_seconds: int = Field(60, ge=1)
    login_max_lock_seconds: int = Field(3600, ge=1)
    """The longest wait the doubling reaches."""
    login_address_max_failures: int = Field(100, ge=0)
    """Failed logins from one client address (an IPv6 /64), over every username, before that
    address is locked out the same way: a ceiling for guessing many accounts. The lock-out
    covers every user of the address, the right password included (or it would tell a guesser
    which guess was right): raise it where many users share one address (an office NAT, a
    proxy that does not pass the client's address), or 0 to turn the ceiling off and rely on
    the per-(username, address) lock-out alone. See SECURITY.md."""
    login_forget_after_s: int = Field(24 * 3600, ge=1)
    """A failure count is forgotten this long after its last failure (keep it well above
    login_max_lock_seconds, or the doubling restarts)."""
    api_token_max_days: float = Field(90, gt=0)
    """Every new API token expires, at the latest this many days after it is made (also the
    default); tokens from before this limit expire this long after they were made."""
    max_body_bytes: int = Field(16 * 1024**2, ge=1024)
    """Largest request body for routes that take JSON (checked before the body is read)."""
    max_upload_bytes: int = Field(4 * 1024**3, ge=1024)
    """Largest request body for routes that take files (drive uploads), multipart overhead
    included. Checked from Content-Length before a byte is read, and counted as it streams."""
    frontend_dir: Path = Path(__file__).resolve().parents[2] / "frontend" / "dist"
    drive_resume_s: float = Field(60.0, ge=0, le=3600)
    """A drive-along whose socket drops is kept this long for its driver to reconnect and go on
    (backend/services/drive_parking.py); then it is saved as it stands. 0: saved at once."""
    broker_visibility_timeout_s: int = 12 * 3600
    """Redis only: longer than the longest job, so an unacked job is redelivered only if its worker died."""

    # Workers (the orphan sweep, heartbeats, threads)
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

    @model_validator(mode="after")
    def _derive_and_check(self) -> Settings:
        data = self.data_dir.resolve()
        if not self.database_url:
            self.database_url = f"sqlite:///{data / 'backseat.sqlite'}"
        if not self.broker_url:
            self.broker_url = "filesystem://"
        if not self.result_backend:
            self.result_backend = (
                f"file://{data / 'celery-results'}"
                if self.broker_url.startswith("filesystem")
                else self.broker_url
            )
        if not self.storage_url:
            self.storage_url = str(data / "storage")
        if self.env == "production" and self.secret_key in (PLACEHOLDER_SECRET, "", "changeme"):
            raise ValueError("BACKSEAT_SECRET_KEY is a placeholder; set a long random value in production")
        return self

    def process_env(self) -> dict[str, str]:
        """The BACKSEAT_* variables that give another process (a worker, a server) these
        settings' environment, data folder, database, broker and storage."""
        return {
            "BACKSEAT_ENV": self.env,
            "BACKSEAT_DATA_DIR": str(self.data_dir),
            "BACKSEAT_DATABASE_URL": self.database_url,
            "BACKSEAT_BROKER_URL": self.broker_url,
            "BACKSEAT_RESULT_BACKEND": self.result_backend,
            "BACKSEAT_STORAGE_URL": self.storage_url,
        }

    @property
    def threads(self) -> int:
        return self.worker_threads or (os.cpu_count() or 1)

    @property
    def broker_folder(self) -> Path:
        return self.data_dir.resolve() / "broker"

    @property
    def is_sqlite(self) -> bool:
        return self.database_url.startswith("sqlite")


@lru_cache
def get_settings() -> Settings:
    return Settings()
