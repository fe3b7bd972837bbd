"""Service overhead: updates/s inside a running icac-learner fed by N sim workers vs the bare loop.

Run: ``.venv/bin/python benchmarks/learner_service.py [--preset quick] [--workers 4]
[--seconds 90] [--profile]``. First the bare loop (LearnerCore.train_step on a replay of synthetic
transitions, in this process) for --bare-seconds; then a real icac-learner and --workers
icac-sim-workers (process groups, unix socket, Rerun off) for --seconds after the first update,
its rate read from the `update` lines of metrics.jsonl; then the bare loop again. The ratio is
the service's updates/s over the mean of the two bare rates. Everything shares this machine's
cores, so the workers' env steps and policy passes compete with the learner for them.
--profile runs the learner under cProfile and prints its top functions by own time.
"""

from __future__ import annotations

import argparse
import json
import os
import pstats
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np
from bench_common import FREE_RUNNING, load, machine, synthetic_episode

from icac.agent.learner_core import LearnerCore
from icac.services.config import build_config, env_spec


def bare_rate(preset: str, seconds: float) -> float:
    """Updates/s of LearnerCore.train_step alone (Deep ICAC config of the preset, reach)."""
    cfg = build_config(preset_name=preset, env="reach", reward="dense", algo="icac", seed=0)
    cfg.agent.replay.capacity = 5000
    core = LearnerCore(cfg.agent, cfg.obs_shape, env_spec("reach").action_dim)
    rng = np.random.default_rng(0)
    for _ in range(200):
        core.ingest(synthetic_episode(rng, cfg.obs_shape, 3, 10))
    core.train_step()  # warm-up
    start, n = time.perf_counter(), 0
    while time.perf_counter() - start < seconds:
        core.train_step()
        n += 1
    return n / (time.perf_counter() - start)


def start(argv: list[str], log: Path) -> subprocess.Popen:
    with log.open("ab") as out:
        return subprocess.Popen(
            [sys.executable, *argv],
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )


def stop_all(procs: list[subprocess.Popen]) -> None:
    for proc in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
    for proc in procs:
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def update_times(metrics: Path) -> list[tuple[float, int]]:
    """(time, updates) of every `update` line of metrics.jsonl so far."""
    if not metrics.exists():
        return []
    rows = []
    for line in metrics.read_text().splitlines():
        if '"kind":"update"' in line or '"kind": "update"' in line:
            rec = json.loads(line)
            rows.append((rec["time"], rec["updates"]))
    return rows


def service_rate(args: argparse.Namespace, work: Path) -> float:
    endpoint = f"unixsock-stream/{tempfile.gettempdir()}/icac-ls-{uuid.uuid4().hex[:8]}.sock"
    run_dir = work / "run"
    override = work / "override.json"
    override.write_text(json.dumps(FREE_RUNNING))
    learner_cli = ["-m", "icac.services.learner_cli"]
    if args.profile:
        learner_cli = ["-m", "cProfile", "-o", str(work / "learner.prof"), *learner_cli]
    procs = [
        start(
            [
                *learner_cli,
                *("--run-dir", str(run_dir), "--listen", endpoint, "--env", "reach"),
                *("--preset", args.preset, "--episodes", "1000000", "--rerun", "off"),
                *("--config", str(override)),
            ],
            work / "learner.log",
        )
    ]
    try:
        for i in range(args.workers):
            argv = ["-m", "icac.sim_workers.cli", "--connect", endpoint, "--worker-id", f"w{i}"]
            procs.append(start(argv, work / f"w{i}.log"))
        deadline = time.monotonic() + 300
        while not update_times(run_dir / "metrics.jsonl"):
            if time.monotonic() > deadline or procs[0].poll() is not None:
                raise RuntimeError(f"the learner did not start training; see {work}")
            time.sleep(1.0)
        time.sleep(args.seconds)
        rows = update_times(run_dir / "metrics.jsonl")
    finally:
        stop_all(procs)
    (t0, u0), (t1, u1) = rows[0], rows[-1]
    return (u1 - u0) / (t1 - t0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="quick", choices=["paper", "quick", "tiny"])
    p.add_argument("--workers", type=int, default=4)
    p.add_argument("--seconds", type=float, default=90.0, help="service measurement window")
    p.add_argument("--bare-seconds", type=float, default=30.0, help="each bare measurement")
    p.add_argument("--profile", action="store_true", help="cProfile the learner, print the top")
    args = p.parse_args()
    print(machine())
    work = Path(tempfile.mkdtemp(prefix="icac-service-bench-"))
    before = bare_rate(args.preset, args.bare_seconds)
    service = service_rate(args, work)
    after = bare_rate(args.preset, args.bare_seconds)
    bare = (before + after) / 2
    print(f"preset {args.preset}, Deep ICAC on reach, {args.workers} workers")
    print(f"bare loop   {before:.3f} then {after:.3f} updates/s")
    print(f"service     {service:.3f} updates/s  ratio {service / bare:.2f}; load {load()}")
    if args.profile:
        stats = pstats.Stats(str(work / "learner.prof"))
        stats.sort_stats("tottime").print_stats(15)


if __name__ == "__main__":
    main()
