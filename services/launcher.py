"""``icac-run``: a learner and N sim workers on this machine, with progress, in one command.

The processes talk over embedded Zenoh peers on loopback (the learner listens on a free local
port, workers connect to it). Each runs in its own process group with its log in RUN_DIR/logs/; the
launcher prints progress read from RUN_DIR/metrics.jsonl and stops everything at the episode budget
or on Ctrl-C, leaving no process behind.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from icac.services import run_lock
from icac.services.cli_common import RUN_FLAGS, StopFlag, add_run_flags, config_from
from icac.services.config import ConfigError
from icac.services.recording_setup import (
    add_learner_rerun_flags,
    learner_rerun,
    learner_rerun_argv,
    worker_view_argv,
)

DEFAULT_EPISODES = 500  # two test trials (at 250 and 500); about 4 min here


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="icac-run",
        description="Start one learner and N simulated workers on this machine and train until the "
        "episode budget is stored. Progress is printed every few seconds; logs, metrics, the "
        "episode log and checkpoints go to --run-dir. Ctrl-C stops everything cleanly.",
    )
    p.add_argument("--workers", type=int, default=2, help="sim workers (default: %(default)s)")
    p.add_argument(
        "--episodes",
        type=int,
        default=DEFAULT_EPISODES,
        help="training episodes to store before stopping (default: %(default)s; "
        "the paper ran 10000)",
    )
    p.add_argument(
        "--run-dir",
        type=Path,
        default=None,
        help="run directory (default: runs/<time>-<env>-<reward>-<algo>-s<seed>)",
    )
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir")
    p.add_argument(
        "--listen",
        default=None,
        metavar="ENDPOINT",
        help="learner endpoint (default: tcp/127.0.0.1:<free port>)",
    )
    p.add_argument(
        "--progress-every",
        type=float,
        default=5.0,
        metavar="S",
        help="seconds between progress lines (default: %(default)s)",
    )
    add_run_flags(p, defaults=True)
    add_learner_rerun_flags(p)
    p.add_argument(
        "--rerun-worker-views",
        action="store_true",
        help="workers log their own frames into the run's recording too: to the learner's "
        "viewer if it has one, else to RUN_DIR/worker-<id>.rrd",
    )
    return p


def free_local_endpoint() -> str:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


@dataclass
class Child:
    """A process started by the launcher, in its own process group, logging to a file."""

    name: str
    proc: subprocess.Popen
    log: IO[bytes]

    def signal(self, sig: int) -> None:
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, sig)


def start(name: str, argv: list[str], log_dir: Path) -> Child:
    log = (log_dir / f"{name}.log").open("ab")
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        argv, stdout=log, stderr=subprocess.STDOUT, start_new_session=True, env=env
    )
    return Child(name, proc, log)


def stop_all(children: list[Child], grace_s: float = 20.0) -> None:
    """SIGTERM (a clean stop with checkpoint), then SIGKILL whatever is left after the grace."""
    for child in children:
        child.signal(signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for child in children:
        try:
            child.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            child.signal(signal.SIGKILL)
            child.proc.wait()
        child.log.close()


@dataclass
class Progress:
    """Running summary of metrics.jsonl for the progress line."""

    episodes: int = 0
    updates: int = 0
    policy: int = 0
    recent: deque = field(default_factory=lambda: deque(maxlen=100))
    lags: deque = field(default_factory=lambda: deque(maxlen=100))  # updates behind, per episode
    last_eval: dict | None = None
    workers: set[str] = field(default_factory=set)
    rejected: int = 0
    _offset: int = 0

    def read(self, path: Path) -> None:
        if not path.exists():
            return
        with path.open("rb") as f:
            f.seek(self._offset)
            data = f.read()
        complete = data[: data.rfind(b"\n") + 1]
        self._offset += len(complete)
        for line in complete.splitlines():
            self._take(json.loads(line))

    def _take(self, rec: dict) -> None:
        kind = rec.get("kind")
        if kind == "episode":
            self.episodes = rec["episodes"]
            self.policy = max(self.policy, rec["policy_version"])
            self.recent.append(bool(rec["success"]))
            if "updates" in rec:  # runs from before December 18, 2026 do not log it
                self.lags.append(rec["updates"] - rec["policy_version"])
        elif kind == "update":
            self.updates = rec["updates"]
        elif kind == "eval":
            self.last_eval = rec
        elif kind == "event" and rec.get("what") == "worker_joined":
            self.workers.add(rec["worker"])
        elif kind == "event" and rec.get("what") == "worker_left":
            self.workers.discard(rec["worker"])
        elif kind == "event" and rec.get("what") == "rejected":
            self.rejected = rec["count"]

    def line(self, elapsed: float, budget: int) -> str:
        success = 100.0 * sum(self.recent) / len(self.recent) if self.recent else 0.0
        text = (
            f"[{elapsed:7.1f}s] episodes {self.episodes}/{budget}  updates {self.updates}  "
            f"success(last {len(self.recent)}) {success:5.1f}%  policy v{self.policy}  "
            f"workers {len(self.workers)}"
        )
        if self.lags:
            text += f"  policy lag {sum(self.lags) / len(self.lags):.1f}"
        if self.last_eval is not None:
            e = self.last_eval
            text += (
                f"  test@{e['episodes']}: return {e['mean_return']:.2f} "
                f"success {100 * e['success_rate']:.0f}%"
            )
        return text


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.workers < 1:
        print("icac-run: --workers must be at least 1", file=sys.stderr)
        return 2
    try:
        config_from(args, args.episodes)  # fail here, before any process starts
    except ConfigError as err:
        print(f"icac-run: {err}", file=sys.stderr)
        return 2
    run_dir = args.run_dir or Path("runs") / (
        time.strftime("%Y%m%d-%H%M%S") + f"-{args.env}-{args.reward}-{args.algo}-s{args.seed}"
    )
    if (run_dir / "config.json").exists() and not args.resume:
        print(
            f"icac-run: {run_dir} already holds a run; add --resume to continue it", file=sys.stderr
        )
        return 2
    try:
        run_lock.check_free(run_dir)
        rerun_target, recording_id = learner_rerun(args, run_dir)
        views = [  # each worker's --rerun flags
            worker_view_argv(rerun_target, recording_id, run_dir, f"sim-{i}")
            if args.rerun_worker_views
            else []
            for i in range(args.workers)
        ]
    except ConfigError as err:
        print(f"icac-run: {err}", file=sys.stderr)
        return 2
    log_dir = run_dir / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    endpoint = args.listen or free_local_endpoint()
    run_flags = [x for k in RUN_FLAGS for x in (f"--{k}", str(getattr(args, k)))]
    if args.config is not None:
        run_flags += ["--config", str(args.config)]
    learner_argv = [
        sys.executable,
        "-m",
        "icac.services.learner_cli",
        "--run-dir",
        str(run_dir),
        "--listen",
        endpoint,
        "--episodes",
        str(args.episodes),
        "--run",
        args.run,
        *run_flags,
        *(["--resume"] if args.resume else []),
        *learner_rerun_argv(args),
        "--rerun-recording-id",
        recording_id,
    ]
    stop = StopFlag().install()
    print(
        f"icac-run: run dir {run_dir}, learner on {endpoint}, {args.workers} workers, "
        f"{args.algo} on {args.env} ({args.reward}), preset {args.preset}; logs in {log_dir}"
    )
    learner = start("learner", learner_argv, log_dir)
    workers = [
        start(
            f"sim-{i}",
            [
                sys.executable,
                "-m",
                "icac.sim_workers.cli",
                "--connect",
                endpoint,
                "--worker-id",
                f"sim-{i}",
                "--run",
                args.run,
                *views[i],
            ],
            log_dir,
        )
        for i in range(args.workers)
    ]
    progress, t0, last = Progress(), time.monotonic(), 0.0
    try:
        while not stop() and learner.proc.poll() is None:
            time.sleep(0.2)
            now = time.monotonic() - t0
            if now - last >= args.progress_every:
                progress.read(run_dir / "metrics.jsonl")
                print(progress.line(now, args.episodes), flush=True)
                last = now
            dead = [w for w in workers if w.proc.poll() is not None]
            for w in dead:
                print(
                    f"icac-run: worker {w.name} exited with {w.proc.returncode}; "
                    f"see {log_dir / (w.name + '.log')}",
                    file=sys.stderr,
                )
                workers.remove(w)
    finally:
        stop_all([*workers, learner])
    progress.read(run_dir / "metrics.jsonl")
    print(progress.line(time.monotonic() - t0, args.episodes), flush=True)
    code = learner.proc.returncode
    if stop():
        print(f"icac-run: stopped by signal; resume with: icac-run --resume --run-dir {run_dir}")
        return 130
    if code != 0:
        print(
            f"icac-run: the learner failed (exit {code}); see {log_dir / 'learner.log'}",
            file=sys.stderr,
        )
        return 1
    print(f"icac-run: done. metrics: {run_dir / 'metrics.jsonl'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
