"""Load: N sim workers against one learner on this machine, for a few minutes.

Run: ``.venv/bin/python benchmarks/load_workers.py [--workers 8] [--minutes 3] [--router]``.
Real processes and real Zenoh (unix sockets; ``--router`` puts icac-router between them). Every
``--every`` seconds it prints the learner's RSS, the workers' mean RSS, the replay size, stored
episodes and updates with their rates over the last interval, and the workers' unacked episodes
and resends (from their StatsMsg on ``stats/*``). At the end it prints the first and last rows
and the RSS growth over the second half of the run (after the replay stops growing or not).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import zenoh
from bench_common import FREE_RUNNING

from icac.protocol.codec import DecodeError, decode
from icac.protocol.messages import StatsMsg
from icac.services.transport import Endpoints, open_session


def rss_mib(pid: int) -> float:
    """Resident set size of a process, from /proc (Linux)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmRSS for pid {pid}")


def last_records(metrics: Path) -> tuple[int, dict | None]:
    """(episode lines, the last update line) of metrics.jsonl so far."""
    episodes, update = 0, None
    if metrics.exists():
        for line in metrics.read_text().splitlines():
            if '"kind":"episode"' in line:
                episodes += 1
            elif '"kind":"update"' in line:
                update = line
    return episodes, None if update is None else json.loads(update)


def start(module: str, *args: str, log: Path) -> subprocess.Popen:
    with log.open("ab") as out:
        return subprocess.Popen(
            [sys.executable, "-m", module, *args],
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, default=8)
    p.add_argument("--minutes", type=float, default=3.0)
    p.add_argument("--every", type=float, default=10.0, help="seconds between rows")
    p.add_argument("--env", default="dot", choices=["dot", "reach", "grasp"])
    p.add_argument("--preset", default="tiny", choices=["tiny", "quick", "paper"])
    p.add_argument("--router", action="store_true", help="connect everyone through icac-router")
    p.add_argument(
        "--updates-per-transition",
        type=float,
        default=None,
        help="the learner's training ratio (default: the preset's); low values stress ingest",
    )
    args = p.parse_args()

    work = Path(tempfile.mkdtemp(prefix="icac-load-"))
    sock = f"unixsock-stream/{tempfile.gettempdir()}/icac-load-{uuid.uuid4().hex[:8]}.sock"
    run_dir = work / "run"
    override = work / "override.json"
    rate = (
        {}
        if args.updates_per_transition is None
        else {"updates_per_transition": args.updates_per_transition, "updates_per_episode": 0.0}
    )
    override.write_text(json.dumps({"agent": {"rate": rate}} | FREE_RUNNING))
    procs: list[subprocess.Popen] = []
    if args.router:
        procs.append(start("icac.services.router", "--listen", sock, log=work / "router.log"))
        client = ["--mode", "client", "--connect", sock]
        learner_net = [*client, "--listen", f"{sock}-learner"]
    else:  # peers do not forward for each other: workers also dial this script for stats
        client = ["--connect", sock, "--connect", f"{sock}-bench"]
        learner_net = ["--listen", sock]
    learner = start(
        "icac.services.learner_cli",
        *("--run-dir", str(run_dir), "--env", args.env, "--preset", args.preset),
        *("--episodes", str(10**9), "--config", str(override), "--rerun", "off", *learner_net),
        log=work / "learner.log",
    )
    procs.append(learner)
    stats: dict[str, StatsMsg] = {}

    def on_stats(sample: zenoh.Sample) -> None:
        try:
            msg = decode(sample.payload.to_bytes(), StatsMsg)
        except DecodeError:
            return
        stats[msg.worker_id] = msg

    if args.router:
        session = open_session(Endpoints(connect=(sock,), mode="client"))
    else:
        session = open_session(Endpoints(listen=(f"{sock}-bench",)))
    subscriber = session.declare_subscriber("icac/icac/stats/*", on_stats)
    workers = [
        start("icac.sim_workers.cli", "--worker-id", f"w{i}", *client, log=work / f"w{i}.log")
        for i in range(args.workers)
    ]
    procs += workers

    ratio = args.updates_per_transition or "the preset's"
    print(
        f"run dir {run_dir}; {args.workers} workers; {args.env}/{args.preset}; "
        f"router={args.router}; updates per transition: {ratio}"
    )
    header = (
        f"{'t_s':>6} {'learner_MiB':>11} {'worker_MiB':>10} {'replay':>7} {'episodes':>8} "
        f"{'ep/s':>6} {'updates':>7} {'upd/s':>6} {'unacked_max':>11} {'resends':>7}"
    )
    print(header, flush=True)
    rows: list[dict] = []
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < args.minutes * 60:
            time.sleep(args.every)
            if learner.poll() is not None:
                raise RuntimeError(f"the learner exited ({learner.returncode}); see {work}")
            episodes, update = last_records(run_dir / "metrics.jsonl")
            prev = rows[-1] if rows else {"t": 0.0, "episodes": 0, "updates": 0}
            t = time.monotonic() - t0
            row = {
                "t": t,
                "learner_mib": rss_mib(learner.pid),
                "worker_mib": sum(rss_mib(w.pid) for w in workers) / len(workers),
                "replay": update["replay_size"] if update else 0,
                "episodes": episodes,
                "updates": update["updates"] if update else 0,
                "unacked_max": max((s.unacked for s in stats.values()), default=0),
                "resends": sum(s.resends for s in stats.values()),
            }
            row["ep_s"] = (row["episodes"] - prev["episodes"]) / (t - prev["t"])
            row["upd_s"] = (row["updates"] - prev["updates"]) / (t - prev["t"])
            rows.append(row)
            print(
                f"{t:6.0f} {row['learner_mib']:11.0f} {row['worker_mib']:10.0f} "
                f"{row['replay']:7d} {row['episodes']:8d} {row['ep_s']:6.1f} "
                f"{row['updates']:7d} {row['upd_s']:6.1f} {row['unacked_max']:11d} "
                f"{row['resends']:7d}",
                flush=True,
            )
    finally:
        subscriber.undeclare()
        session.close()
        for proc in reversed(procs):
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        for proc in procs:
            proc.wait(timeout=60)
    half = rows[len(rows) // 2]
    growth = rows[-1]["learner_mib"] - half["learner_mib"]
    total = rows[-1]["t"]
    print(
        f"\nlearner RSS {rows[0]['learner_mib']:.0f} → {rows[-1]['learner_mib']:.0f} MiB "
        f"({growth:+.0f} MiB over the second half); {rows[-1]['episodes']} episodes "
        f"({rows[-1]['episodes'] / total:.1f}/s), {rows[-1]['updates']} updates "
        f"({rows[-1]['updates'] / total:.1f}/s); unacked never above "
        f"{max(r['unacked_max'] for r in rows)} per worker; logs in {work}"
    )


if __name__ == "__main__":
    main()
