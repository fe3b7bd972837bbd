"""Scaling: aggregate env steps/s for N sim workers; the learner's updates/s at the preset ratio.

Run: ``.venv/bin/python benchmarks/scaling.py [--workers 1 2 4 8] [--env reach] [--preset quick]``.
Real processes and real Zenoh (peer mode, unix sockets), started as benchmarks/load_workers.py
starts them. Part 1: one ``icac-learner`` with the rate limiter relaxed (``--relaxed`` updates per
transition, so training never holds the workers back); workers are added until each N is running,
and after ``--warmup`` s the env steps stored over ``--window`` s (the ``steps`` of the learner's
``episode`` lines in metrics.jsonl, by their ``time``) give the aggregate rate. Part 2: a fresh
learner at the preset's ratio with ``--limited-workers`` workers; its updates/s over the window
from the ``update`` lines (one per update).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import tempfile
import time
import uuid
from pathlib import Path

from bench_common import FREE_RUNNING, load, machine
from load_workers import start


def records(metrics: Path, kind: str, t0: float, t1: float) -> list[dict]:
    """The metrics lines of `kind` whose wall time lies in [t0, t1)."""
    lines = metrics.read_text().splitlines() if metrics.exists() else []
    recs = [json.loads(line) for line in lines if f'"kind":"{kind}"' in line]
    return [r for r in recs if t0 <= r["time"] < t1]


class Cluster:
    """One icac-learner and the sim workers added to it; `close` ends them all."""

    def __init__(self, work: Path, env: str, preset: str, override: dict) -> None:
        self.work = work
        work.mkdir(parents=True)
        self.sock = f"unixsock-stream/{tempfile.gettempdir()}/icac-sc-{uuid.uuid4().hex[:8]}.sock"
        self.metrics = work / "run" / "metrics.jsonl"
        (work / "override.json").write_text(json.dumps(FREE_RUNNING | override))  # unless named
        self.learner = start(
            "icac.services.learner_cli",
            *("--run-dir", str(work / "run"), "--env", env, "--preset", preset),
            *("--episodes", str(10**9), "--config", str(work / "override.json")),
            *("--rerun", "off", "--listen", self.sock),
            log=work / "learner.log",
        )
        self.workers: list[subprocess.Popen] = []

    def add_workers(self, total: int) -> None:
        for i in range(len(self.workers), total):
            self.workers.append(
                start(
                    "icac.sim_workers.cli",
                    *("--worker-id", f"w{i}", "--connect", self.sock),
                    log=self.work / f"w{i}.log",
                )
            )

    def window(self, warmup: float, window: float) -> tuple[float, float]:
        """Sleep through warm-up and window; (wall start, wall end) of the window."""
        time.sleep(warmup)
        t0 = time.time()
        time.sleep(window)
        if self.learner.poll() is not None:
            raise RuntimeError(f"the learner exited ({self.learner.returncode}); see {self.work}")
        return t0, time.time()

    def close(self) -> None:
        procs = [*self.workers, self.learner]
        for proc in procs:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        for proc in procs:
            proc.wait(timeout=60)
        Path(self.sock.split("/", 1)[1]).unlink(missing_ok=True)


def updates_per_s(ups: list[dict], work: Path) -> float:
    """The learner's updates/s over a window's ``update`` lines (one per update)."""
    if len(ups) < 2:
        raise RuntimeError(f"fewer than 2 updates in the window; see {work}")
    return (ups[-1]["updates"] - ups[0]["updates"]) / (ups[-1]["time"] - ups[0]["time"])


def add_cluster_args(p: argparse.ArgumentParser, warmup: float, window: float) -> None:
    """--env, --preset, --warmup and --window: what every benchmark of a Cluster asks."""
    p.add_argument("--env", default="reach", choices=["dot", "reach", "grasp"])
    p.add_argument("--preset", default="quick", choices=["tiny", "quick", "paper"])
    p.add_argument("--warmup", type=float, default=warmup, help="seconds after adding workers")
    p.add_argument("--window", type=float, default=window, help="seconds measured")


def work_dir(prefix: str, args: argparse.Namespace) -> Path:
    """Print the machine; a fresh folder for the clusters' logs, named on stdout."""
    print(machine())
    work = Path(tempfile.mkdtemp(prefix=prefix))
    print(f"{args.env}/{args.preset}; logs in {work}")
    return work


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2, 4, 8])
    p.add_argument("--relaxed", type=float, default=0.001, help="updates per transition, part 1")
    p.add_argument("--limited-workers", type=int, default=2)
    add_cluster_args(p, warmup=15.0, window=25.0)
    args = p.parse_args()
    work = work_dir("icac-scaling-", args)

    print(f"\nrate limiter relaxed ({args.relaxed} updates per transition)")
    print(f"{'N':>2} {'env_steps/s':>11} {'per_worker':>10} {'episodes':>8} {'workers_seen':>12}")
    relaxed = {
        "agent": {"rate": {"updates_per_transition": args.relaxed, "updates_per_episode": 0.0}}
    }
    cluster = Cluster(work / "relaxed", args.env, args.preset, relaxed)
    try:
        for n in args.workers:
            cluster.add_workers(n)
            t0, t1 = cluster.window(args.warmup, args.window)
            eps = records(cluster.metrics, "episode", t0, t1)
            steps_s = sum(r["steps"] for r in eps) / (t1 - t0)
            seen = len({r["worker"] for r in eps})
            print(
                f"{n:2d} {steps_s:11.1f} {steps_s / n:10.1f} {len(eps):8d} {seen:12d}", flush=True
            )
    finally:
        cluster.close()

    n = args.limited_workers
    print(f"\nrate limiter on (the preset's ratio), {n} workers")
    override = {"schedule": {"metrics_every": 1}}
    cluster = Cluster(work / "limited", args.env, args.preset, override)
    try:
        cluster.add_workers(n)
        t0, t1 = cluster.window(2 * args.warmup, 2 * args.window)
        ups = records(cluster.metrics, "update", t0, t1)
        eps = records(cluster.metrics, "episode", t0, t1)
    finally:
        cluster.close()
    updates_s = updates_per_s(ups, work / "limited")
    steps_s = sum(r["steps"] for r in eps) / (t1 - t0)
    print(f"updates/s {updates_s:.3f}; env steps/s stored {steps_s:.1f}; {len(ups)} updates")
    print(f"load at end: {load()}")


if __name__ == "__main__":
    main()
