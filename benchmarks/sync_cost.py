"""What `transport.sync` costs: episodes stored per second and the policy lag, against free-running.

Run: ``.venv/bin/python benchmarks/sync_cost.py [--workers 1 2] [--env reach] [--preset quick]``.
For each worker count N, one ``icac-learner`` with N ``icac-sim-worker`` processes at the preset's
rate (real processes, peer mode, unix sockets, as benchmarks/scaling.py starts them), first
free-running (``transport.sync`` false), then sync (the default). After ``--warmup`` s the learner's
``episode`` lines over ``--window`` s give episodes/s and the policy lag (``updates`` −
``policy_version``: how many updates older than the learner's the acting policy was). Rates are
also printed as a ratio to free-running with the first N, measured in the same command.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from bench_common import load
from scaling import Cluster, add_cluster_args, records, updates_per_s, work_dir


def measure(work: Path, args: argparse.Namespace, n: int, sync: bool) -> dict[str, float]:
    """Episodes/s, updates/s and the policy lag over the window of one cluster."""
    override = {"transport": {"sync": sync}, "schedule": {"metrics_every": 1}}
    name = f"{'sync' if sync else 'free'}-{n}"
    cluster = Cluster(work / name, args.env, args.preset, override)
    try:
        cluster.add_workers(n)
        t0, t1 = cluster.window(args.warmup, args.window)
        eps = records(cluster.metrics, "episode", t0, t1)
        ups = records(cluster.metrics, "update", t0, t1)
    finally:
        cluster.close()
    if len(eps) < 2:
        raise RuntimeError(f"fewer than 2 episodes in the window; see {work / name}")
    lag = np.array([r["updates"] - r["policy_version"] for r in eps])
    return {
        "episodes_s": len(eps) / (t1 - t0),
        "updates_s": updates_per_s(ups, work / name),
        "lag_mean": float(lag.mean()),
        "lag_max": float(lag.max()),
        "episodes": len(eps),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    add_cluster_args(p, warmup=40.0, window=60.0)
    args = p.parse_args()
    work = work_dir("icac-sync-cost-", args)
    header = f"{'N':>2} {'transport':>9} {'episodes/s':>10} {'ratio':>6} {'updates/s':>9}"
    print(f"{header} {'lag mean':>8} {'lag max':>7} {'episodes':>8}")
    baseline = None
    for n in args.workers:
        for sync in (False, True):
            m = measure(work, args, n, sync)
            baseline = baseline or m["episodes_s"]
            print(
                f"{n:2d} {'sync' if sync else 'free':>9} {m['episodes_s']:10.3f} "
                f"{m['episodes_s'] / baseline:6.2f} {m['updates_s']:9.3f} {m['lag_mean']:8.2f} "
                f"{m['lag_max']:7.0f} {m['episodes']:8d}",
                flush=True,
            )
    print(f"load at end: {load()}")


if __name__ == "__main__":
    main()
