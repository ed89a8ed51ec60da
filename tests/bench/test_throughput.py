"""The throughput runner finds the benchmark scripts, and the training benchmark exits cleanly
when asked for a GPU the machine does not have."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import torch

from bench.run_all import scripts

ROOT = Path(__file__).resolve().parents[2]


def test_run_all_finds_benchmarks_not_helpers() -> None:
    names = {p.stem for p in scripts()}
    assert "train_throughput" in names
    assert not names & {"run_all", "reproduce", "charts", "__init__"}


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a GPU")
def test_train_throughput_without_gpu_exits_cleanly() -> None:
    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "train_throughput.py"), "--device", "cuda", "--seconds", "0.1"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0
    assert "no CUDA GPU" in proc.stdout
