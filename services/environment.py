"""What a run ran on: ``RUN_DIR/environment.jsonl``, one line per start of its learner.

A run is a function of its seed, config and machine: on one machine it repeats float for float,
while the same seed and config on another CPU or with other library versions can part from it
within a few episodes (a last-bit difference that the learning then grows). Each start appends
the CPU, the thread count and the versions of the libraries that compute, so two runs that part
can be told apart from two runs of one computation.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Any

FILE = "environment.jsonl"
PACKAGES = ("torch", "numpy", "mujoco", "gymnasium", "eclipse-zenoh", "rerun-sdk", "pydantic")
ENV_VARS = ("MUJOCO_GL", "OMP_NUM_THREADS")


def cpu_model() -> str:
    """The CPU's model name (Linux: /proc/cpuinfo), else what ``platform`` says."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def package_version(name: str) -> str | None:
    """The installed distribution's version, None where it is not installed."""
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def describe(role: str) -> dict[str, Any]:
    """This process's machine and libraries, as one environment.jsonl line."""
    import torch  # here, not at import: the CLIs report argument errors before torch loads

    return {
        "role": role,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "host": platform.node(),
        "cpu": cpu_model(),
        "cpu_count": os.cpu_count(),
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "torch_threads": torch.get_num_threads(),
        "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "packages": {name: package_version(name) for name in PACKAGES},
        "env": {name: os.environ.get(name) for name in ENV_VARS},
        "argv": sys.argv,
    }


def append(run_dir: Path, role: str) -> None:
    """Add this start's line to ``run_dir/environment.jsonl`` (OSError propagates)."""
    with open(run_dir / FILE, "a", encoding="utf-8") as f:
        f.write(json.dumps(describe(role)) + "\n")
