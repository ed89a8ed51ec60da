"""What an experiment ran on, recorded in its results."""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
"""The checkout (for the git revision; outside one, ``git`` finds none)."""


def machine() -> dict[str, Any]:
    """Python, platform, CPUs, memory, the load, torch (threads, CUDA, GPU), the git revision."""
    info: dict[str, Any] = {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
    }
    try:
        cpuinfo = Path("/proc/cpuinfo").read_text().splitlines()
        info["cpu"] = next(ln for ln in cpuinfo if ln.startswith("model name")).split(":", 1)[1].strip()
        flags = set(next(ln for ln in cpuinfo if ln.startswith("flags")).split(":", 1)[1].split())
        # oneDNN picks its kernels by these: the same code and seed give other last bits on an
        # AVX2 and an AVX-512 CPU (docs/benchmarks.md, "Reproducibility").
        info["cpu_simd"] = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "older"
        if os.environ.get("ONEDNN_MAX_CPU_ISA"):
            info["onednn_max_cpu_isa"] = os.environ["ONEDNN_MAX_CPU_ISA"]
        mem = next(ln for ln in Path("/proc/meminfo").read_text().splitlines() if ln.startswith("MemTotal"))
        info["memory_gib"] = round(int(mem.split()[1]) / 2**20, 1)
    except (OSError, StopIteration):
        pass
    try:
        import torch

        info.update(
            torch=torch.__version__, torch_threads=torch.get_num_threads(), cuda=torch.cuda.is_available()
        )
        if torch.cuda.is_available():
            info["gpu"] = torch.cuda.get_device_name(0)
    except ImportError:
        pass
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
        )
        info["git"] = rev.stdout.strip() or None
    except OSError:
        pass
    return info


def cpu_text(info: dict[str, Any]) -> str:
    """The CPU as reports name it: its model and, where recorded, its vector extension."""
    cpu = str(info.get("cpu", "?"))
    simd = info.get("onednn_max_cpu_isa") or info.get("cpu_simd")
    return f"{cpu} ({simd})" if simd else cpu
