"""``backseat serve``'s supervisor on small real processes: a child killed with SIGKILL comes
back after a backoff while the others run on; the API failing to start stops the rest."""

from __future__ import annotations

import os
import signal
import sys
import threading

from backend.cli.supervisor import Child, Supervisor
from tests.conftest import free_port, wait_until

SLEEPER = [sys.executable, "-c", "import time; time.sleep(120)"]


def _api(port: int) -> Child:
    return Child(
        "api", [sys.executable, "-m", "http.server", str(port), "--bind", "127.0.0.1"], ("127.0.0.1", port)
    )


def _running(sup: Supervisor) -> tuple[threading.Thread, list[str]]:
    lines: list[str] = []
    sup.echo = lambda line, error: lines.append(("ERR " if error else "") + line)
    thread = threading.Thread(target=lambda: setattr(sup, "code", sup.run(install_signals=False)))
    thread.start()
    return thread, lines


def test_a_killed_worker_is_restarted_with_backoff_and_the_api_stays(tmp_path):
    ready = threading.Event()
    api, worker = _api(free_port()), Child("worker-train", SLEEPER)
    sup = Supervisor([api, worker], log_dir=tmp_path / "log", on_ready=ready.set, backoff_s=(0.5, 1.0))
    thread, lines = _running(sup)
    try:
        assert ready.wait(30), lines
        first_api = api.pids[-1]
        for n in (1, 2, 3):
            before = worker.pids[-1]
            os.kill(before, signal.SIGKILL)
            wait_until(
                lambda before=before: worker.pids[-1] != before and worker.proc.poll() is None, timeout=10
            )
            assert worker.restarts == n
        # each restart in a row doubles the delay, up to the longest
        exits = [line for line in lines if line.startswith("ERR worker-train killed by SIGKILL")]
        assert [e.rsplit("restarting in ", 1)[1] for e in exits] == ["0.5 s", "1 s", "1 s"], lines
        assert api.pids == [first_api] and api.proc.poll() is None  # the API never went down
        assert lines[:2] == [
            f"api started (pid {first_api}, log {tmp_path / 'log' / 'api.log'})",
            f"worker-train started (pid {worker.pids[0]}, log {tmp_path / 'log' / 'worker-train.log'})",
        ]
        assert (tmp_path / "log" / "worker-train.log").read_text().count("starting worker-train") == 4
    finally:
        sup.request_stop()
        thread.join(30)
    assert sup.code == 0  # type: ignore[attr-defined]
    assert api.proc.poll() is not None and worker.proc.poll() is not None  # stopping stopped them all


def test_the_api_failing_to_start_stops_the_rest(tmp_path):
    port = free_port()
    api = Child(
        "api",
        [sys.executable, "-c", "import sys; print('address already in use'); sys.exit(3)"],
        ("127.0.0.1", port),
    )
    worker = Child("worker-eval", SLEEPER)
    sup = Supervisor([api, worker], log_dir=tmp_path / "log")
    thread, lines = _running(sup)
    thread.join(30)
    assert sup.code == 3  # type: ignore[attr-defined]
    assert worker.proc.poll() is not None and worker.restarts == 0 and api.restarts == 0
    assert "api exited with code 3 before it was up; stopping the rest" in lines[-1]
    assert "address already in use" in lines[-1]  # the reason, from its log


def test_verbose_children_write_to_the_console(tmp_path, capfd):
    child = Child("worker", [sys.executable, "-c", "print('hello from the worker')"])
    sup = Supervisor([child], log_dir=None)
    sup.echo = lambda line, error: None
    thread = threading.Thread(target=sup.run, kwargs={"install_signals": False})
    thread.start()
    # Once the child has exited, what it printed is out (however slow the machine starts it).
    wait_until(
        lambda: child.restarts > 0 or (child.proc is not None and child.proc.poll() is not None), timeout=60
    )
    sup.request_stop()
    thread.join(30)
    assert "hello from the worker" in capfd.readouterr().out
    assert not (tmp_path / "log").exists()
