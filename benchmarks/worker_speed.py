"""Worker: env steps/s of a sim worker (policy, sends, acks) vs env + bare policy, in one process.

Run: ``.venv/bin/python benchmarks/worker_speed.py [--preset quick] [--episodes 40] [--rounds 3]``.
A real ``icac-learner`` runs in its own process group (Deep CACLA, training nearly off:
updates_per_transition 0.001 and none per episode, so acks come as soon as an episode is
stored). In this process the sim worker's own loop (`run_sim_worker`: WorkerRuntime, ActorCore,
Zenoh puts, acks) runs --rounds blocks of --episodes; after each block, from its per-episode
callback, the bare loop (`rollout`: the same env steps and policy forward passes, nothing sent)
runs as many episodes, timed apart. The ratio of their env steps/s is the cost of being a worker.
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

import numpy as np
import torch
from bench_common import FREE_RUNNING, load, machine, median

from icac.agent.actor_core import ActorCore
from icac.agent.episode import Episode
from icac.agent.loop import rollout
from icac.services.outbox import MemoryOutbox
from icac.services.transport import Endpoints, open_session
from icac.services.worker_runtime import WorkerRuntime
from icac.sim_workers.make import make_env
from icac.sim_workers.worker import run_sim_worker


def start_learner(work: Path, endpoint: str, preset: str) -> subprocess.Popen:
    overrides = work / "relaxed.json"
    overrides.write_text(
        json.dumps(
            {"agent": {"rate": {"updates_per_transition": 0.001, "updates_per_episode": 0.0}}}
            | FREE_RUNNING
        )
    )
    argv = [
        *(sys.executable, "-m", "icac.services.learner_cli", "--run-dir", str(work / "run")),
        *("--listen", endpoint, "--env", "reach", "--algo", "cacla", "--preset", preset),
        *("--episodes", "1000000", "--config", str(overrides), "--rerun", "off"),
    ]
    with (work / "learner.log").open("ab") as out:
        return subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="quick", choices=["paper", "quick", "tiny"])
    p.add_argument("--episodes", type=int, default=40, help="episodes per loop per round")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--threads", type=int, default=None, help="torch threads in this process")
    args = p.parse_args()
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    print(machine())
    work = Path(tempfile.mkdtemp(prefix="icac-worker-bench-"))
    endpoint = f"unixsock-stream/{tempfile.gettempdir()}/icac-wb-{uuid.uuid4().hex[:8]}.sock"
    learner = start_learner(work, endpoint, args.preset)
    session = open_session(Endpoints(connect=(endpoint,)))
    runtime = WorkerRuntime(session, "icac", "bench-0", "sim", MemoryOutbox())
    try:
        cfg = runtime.join(lambda: learner.poll() is not None)
        env = make_env(cfg.env)
        scale = env.unwrapped.action_scale_deg
        actor = ActorCore(cfg.agent, cfg.obs_shape, env.action_space.shape[0], scale)
        runtime.attach(actor)
        rng = np.random.default_rng(0)
        rates: dict[str, list[float]] = {"worker": [], "bare": []}
        block = {"steps": 0, "seconds": 0.0, "episodes": 0, "mark": time.perf_counter()}

        def on_episode(episode: Episode, _version: int) -> None:
            block["seconds"] += time.perf_counter() - block["mark"]
            block["steps"] += episode.length
            block["episodes"] += 1
            if block["episodes"] == args.episodes:  # end of a block: the bare loop's turn
                rates["worker"].append(block["steps"] / block["seconds"])
                start, n = time.perf_counter(), 0
                for _ in range(args.episodes):
                    n += rollout(env, actor, rng, explore=True).length
                rates["bare"].append(n / (time.perf_counter() - start))
                block.update(steps=0, seconds=0.0, episodes=0)
            block["mark"] = time.perf_counter()

        run_sim_worker(
            runtime, cfg, env, actor, lambda: False, args.episodes * args.rounds, 10, on_episode
        )
        env.close()
    finally:
        runtime.close()
        session.close()
        stop(learner)
    ratio = median([w / b for w, b in zip(rates["worker"], rates["bare"], strict=True)])
    print(
        f"preset {args.preset}, reach {cfg.obs_shape[0]}x{cfg.obs_shape[1]}, "
        f"threads {torch.get_num_threads()}"
    )
    for name, r in rates.items():
        print(
            f"{name:<7} {median(r):>8.1f} env steps/s   rounds: {' '.join(f'{x:.1f}' for x in r)}"
        )
    print(f"worker / bare: {ratio:.2f} (median of per-round ratios); load at the end: {load()}")


if __name__ == "__main__":
    main()
