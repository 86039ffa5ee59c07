"""The machine a benchmark ran on: one line (printed by every benchmark) or a dict (in its JSON)."""

from __future__ import annotations

import os
import platform
from pathlib import Path


def cpu_model(default: str = "unknown") -> str:
    """The CPU's model name from ``/proc/cpuinfo``; ``default`` where it cannot be read."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return default


def machine(cpu_default: str = "unknown") -> dict:
    """Platform, Python version, CPU model, core count and load average (1, 5, 15 min)."""
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu": cpu_model(cpu_default),
        "nproc": os.cpu_count(),
        "loadavg": list(os.getloadavg()),
    }


def machine_info() -> str:
    cpu = cpu_model(platform.processor() or "unknown CPU")
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    return (
        f"{cpu}; {os.cpu_count()} cores; Python {platform.python_version()}; "
        f"{platform.system()} {platform.machine()}; load average {load}"
    )
