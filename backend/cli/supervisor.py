"""Keeps ``backseat serve``'s child processes running.

A child that exits is started again after a backoff that doubles from 1 s to 30 s and
resets once the child has stayed up for a minute; every exit and restart is one line on the
console. So a worker the out-of-memory killer SIGKILLs is back seconds later while the API
keeps answering (``/api/health`` shows no worker on its queue meanwhile). The one exception
is a child with a ``ready_port`` (the API) that exits before that port ever accepted a
connection: nothing would serve, so the rest is stopped and its exit code returned, with
the tail of its log. Ctrl-C or SIGTERM stop every child: SIGTERM to each leader (uvicorn
and Celery shut their own children down cleanly), SIGKILL to the group of any that hangs."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import typer

BACKOFF_S = (1.0, 30.0)
"""The first restart's delay and the longest one (each restart in a row doubles it)."""
STABLE_AFTER_S = 60.0
"""A child up this long has recovered: its next restart waits the first delay again."""
STOP_TIMEOUT_S = 10.0


@dataclass
class Child:
    name: str
    cmd: list[str]
    ready_port: tuple[str, int] | None = None
    """Where this child listens once it is up; failing before that stops the service."""
    proc: subprocess.Popen[bytes] | None = None
    started_at: float = 0.0
    ready: bool = False
    restarts: int = 0
    failures_in_a_row: int = 0
    restart_at: float | None = None
    log_path: Path | None = None
    pids: list[int] = field(default_factory=list)
    """Every pid this child had, in order (the last is the running one)."""


def _port_open(host: str, port: int) -> bool:
    target = "127.0.0.1" if host in ("0.0.0.0", "") else ("::1" if host == "::" else host)
    try:
        with socket.create_connection((target, port), timeout=0.2):
            return True
    except OSError:
        return False


def describe_exit(code: int) -> str:
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exited with code {code}"


class Supervisor:
    def __init__(
        self,
        children: list[Child],
        *,
        log_dir: Path | None,
        on_ready: Callable[[], None] | None = None,
        echo: Callable[[str, bool], None] | None = None,
        backoff_s: tuple[float, float] = BACKOFF_S,
        stable_after_s: float = STABLE_AFTER_S,
        poll_s: float = 0.2,
    ) -> None:
        self.children = children
        self.log_dir = log_dir
        self.on_ready = on_ready
        self.echo = echo or (lambda line, error: typer.secho(line, err=error, fg="red" if error else None))
        self.backoff_s = backoff_s
        self.stable_after_s = stable_after_s
        self.poll_s = poll_s
        self._stop = threading.Event()
        self._announced = False

    def request_stop(self, *_: object) -> None:
        self._stop.set()

    # ---- one child ------------------------------------------------------------------------
    def _start(self, child: Child) -> None:
        out: int | None = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            child.log_path = self.log_dir / f"{child.name}.log"
            with open(child.log_path, "ab") as log:
                log.write(f"--- {time.strftime('%Y-%m-%d %H:%M:%S')} starting {child.name}\n".encode())
            out = os.open(child.log_path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            # its own session: Ctrl-C in the terminal reaches only this supervisor, which
            # then stops the children in order
            child.proc = subprocess.Popen(child.cmd, stdout=out, stderr=out, start_new_session=True)
        finally:
            if out is not None:
                os.close(out)
        child.started_at = time.monotonic()
        child.ready = False
        child.restart_at = None
        child.pids.append(child.proc.pid)

    def _where(self, child: Child) -> str:
        assert child.proc is not None
        log = ""
        if child.log_path is not None:
            # var/log/api.log rather than the absolute path, when it is under the current folder
            shown = child.log_path.absolute()
            log = f", log {shown.relative_to(Path.cwd()) if shown.is_relative_to(Path.cwd()) else shown}"
        return f"pid {child.proc.pid}{log}"

    def _log_tail(self, child: Child, lines: int = 20) -> str:
        if child.log_path is None or not child.log_path.is_file():
            return ""
        return "\n".join(child.log_path.read_text(errors="replace").splitlines()[-lines:])

    def _delay(self, child: Child) -> float:
        first, longest = self.backoff_s
        return float(min(longest, first * 2 ** max(0, child.failures_in_a_row - 1)))

    # ---- the loop ---------------------------------------------------------------------------
    def step(self) -> int | None:
        """One round over the children; returns an exit code when the service must stop."""
        now = time.monotonic()
        for child in self.children:
            proc = child.proc
            if child.restart_at is not None:
                if now >= child.restart_at:
                    child.restarts += 1
                    self._start(child)
                    self.echo(f"{child.name} restarted ({self._where(child)})", False)
                continue
            assert proc is not None
            code = proc.poll()
            if code is None:
                if child.ready_port is not None and not child.ready and _port_open(*child.ready_port):
                    child.ready = True
                continue
            if child.ready_port is not None and not child.ready and not self._announced:
                tail = self._log_tail(child)
                self.echo(
                    f"{child.name} {describe_exit(code)} before it was up; stopping the rest"
                    + (f"\n{tail}" if tail else ""),
                    True,
                )
                return code or 1
            # what the dead leader left behind (a prefork pool child) must not keep a job
            # running beside the restarted one
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)
            up_for = now - child.started_at
            child.failures_in_a_row = 1 if up_for >= self.stable_after_s else child.failures_in_a_row + 1
            delay = self._delay(child)
            child.restart_at = now + delay
            self.echo(
                f"{child.name} {describe_exit(code)} after {up_for:.0f} s; restarting in {delay:g} s", True
            )
        if not self._announced and all(c.ready for c in self.children if c.ready_port is not None):
            self._announced = True
            if self.on_ready is not None:
                self.on_ready()
        return None

    def run(self, *, install_signals: bool = True) -> int:
        """Start every child and keep them running until asked to stop; the exit code."""
        if install_signals:
            signal.signal(signal.SIGINT, self.request_stop)
            signal.signal(signal.SIGTERM, self.request_stop)
        code = 0
        try:
            for child in self.children:
                self._start(child)
                self.echo(f"{child.name} started ({self._where(child)})", False)
            while not self._stop.is_set():
                result = self.step()
                if result is not None:
                    code = result
                    break
                self._stop.wait(self.poll_s)
        finally:
            self.stop_all()
        return code

    def stop_all(self) -> None:
        running = [c.proc for c in self.children if c.proc is not None and c.proc.poll() is None]
        for proc in running:
            proc.terminate()
        deadline = time.monotonic() + STOP_TIMEOUT_S
        for proc in running:
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(5)
