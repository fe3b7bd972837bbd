"""Shared by the benchmarks: the machine line, synthetic episodes, interleaved medians, RSS.

The machine is shared with other work, so every figure is a median over rounds in which the
baseline and the candidates run interleaved in the same process; the load average is printed at
the start and the end of each benchmark.
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from icac.agent.episode import Episode
from icac.services.environment import cpu_model

# The worker-throughput figures in docs/benchmarks.md were measured with free-running workers
# (`transport.sync` false, the default until 18 Dec 2026); the benchmarks that start a learner
# name it so that a rerun measures the same thing.
FREE_RUNNING = {"transport": {"sync": False}}


def load() -> str:
    """The 1, 5 and 15 minute load averages."""
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def machine() -> str:
    """One line naming the CPU, its cores, torch's threads and ISA, and the load now."""
    import torch

    from icac.agent.networks import cpu_has_native_bf16

    return (
        f"machine: {cpu_model()}, {os.cpu_count()} cores, torch {torch.__version__} "
        f"threads {torch.get_num_threads()}, ISA {torch.backends.cpu.get_cpu_capability()}, "
        f"native bf16 {cpu_has_native_bf16()}; load {load()}"
    )


def synthetic_episode(
    rng: np.random.Generator, obs_shape: tuple[int, int, int], action_dim: int, steps: int
) -> Episode:
    """Random frames, actions in [−1, 1] and rewards: what a worker sends, without an env."""
    return Episode(
        obs=rng.integers(0, 256, (steps + 1, *obs_shape), dtype=np.uint8),
        actions=rng.uniform(-1, 1, (steps, action_dim)).astype(np.float32),
        rewards=rng.normal(size=steps).astype(np.float32),
        terminated=False,
        success=False,
    )


def interleaved(candidates: dict[str, Callable[[], float]], rounds: int) -> dict[str, list[float]]:
    """Call each candidate once per round, in turn; each returns a rate. Rates by candidate."""
    rates: dict[str, list[float]] = {name: [] for name in candidates}
    for _ in range(rounds):
        for name, fn in candidates.items():
            rates[name].append(fn())
    return rates


def rate(fn: Callable[[], object], n: int) -> float:
    """Calls per second of `fn` over n calls."""
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return n / (time.perf_counter() - start)


def median(values: list[float]) -> float:
    return statistics.median(values)


def rss_mib(pid: int | str = "self") -> tuple[float, float]:
    """(current, peak) resident set size of a process in MiB, from /proc (Linux)."""
    fields = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            fields[key] = int(value.split()[0]) / 1024
    return fields["VmRSS"], fields["VmHWM"]
