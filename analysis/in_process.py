"""Train one run in process and write it as a run directory that icac-plot reads.

The learner and actor cores of the distributed system driven by agent/loop.py on one thread,
without Zenoh: for runs the 2 vCPUs here cannot afford as learner + workers. The config is built
as icac-experiment builds it (preset, then --config overrides). OUT gets config.json (the
resolved RunConfig) and metrics.jsonl: an "episode" line per training episode and an "eval"
line per test trial (schedule.eval_every, 20 held-out targets; with the return per target),
keyed by "episodes" as the learner's metrics are. The test trials are printed as they end.
``--policy-lag L`` acts with the policy L updates old, as the distributed workers do; each
episode line then holds its "policy_lag", which icac-plot --per-run shows. ``--stream`` picks
the generator of the env seed, the exploration noise and the test trials (STREAMS; by default
the system's one worker's, so the loop makes the system's run),
``--learner-stream`` the one of the learner's minibatches and mirror flags (LEARNER_STREAMS).
OUT/in_process.json records the streams and the policy lag.

    OMP_NUM_THREADS=1 .venv/bin/python analysis/in_process.py --algo ddpg --seed 0 \\
        --episodes 3000 --out runs/in-process/reach-sparse-ddpg-s0
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from cores import build_cores
from variants import add_run_arguments

from icac.agent.actor_core import ActorCore
from icac.agent.learner_core import LearnerCore
from icac.agent.loop import run_in_process
from icac.services import environment
from icac.services.cli_common import config_from
from icac.services.config import ConfigError, RunConfig
from icac.services.metrics import MetricsLog
from icac.services.plot import METRICS_FILES
from icac.sim_workers.worker import worker_rng

STREAMS = {
    # the learner's LearnerCore starts its own generator (minibatches, mirror) from the same seed
    "run": "default_rng(seed): the learner's words, coupled (the default before 20 Dec 2026)",
    "worker": "the system's one sim worker's (worker_rng(cfg, 'sim-0')): its run, in process",
    "fresh": "default_rng([seed, 1]): shared with neither the learner nor a system worker",
}
DEFAULT_STREAM = "worker"  # as the system acts; "run" led on the seeds configs were chosen on
LEARNER_STREAMS = {
    "seed": "default_rng(seed), LearnerCore's own (the system's learner draws the same)",
    "apart": "default_rng([seed, 2]): shared with no acting stream",
    "actor": "the acting stream's (--stream), from its first word: the two share their words",
}


class RunWriter:
    """OUT/config.json, OUT/in_process.json (`options`: what the config does not hold),
    OUT/environment.jsonl (services.environment: the machine and libraries) and
    OUT/metrics.jsonl (services.metrics.MetricsLog) of one in-process run; refuses an OUT that
    already holds a run's metrics."""

    def __init__(self, out: Path, cfg: RunConfig, options: dict[str, Any]) -> None:
        if any((out / name).exists() for name in METRICS_FILES):
            raise ConfigError(f"{out} already holds a run's metrics; choose another --out")
        try:
            out.mkdir(parents=True, exist_ok=True)
            (out / "config.json").write_text(cfg.to_json())
            (out / "in_process.json").write_text(json.dumps(options, indent=2) + "\n")
            environment.append(out, "in_process")
            self._log = MetricsLog(out / METRICS_FILES[0])
        except OSError as err:
            raise ConfigError(f"cannot write the run directory {out}: {err}") from err

    def write(self, record: dict[str, Any]) -> None:
        """One loop record as a metrics line: "episode" renamed "episodes" (the count so far)."""
        fields = {k: v for k, v in record.items() if k not in ("kind", "episode")}
        self._log.write(record["kind"], episodes=record["episode"], **fields)

    def close(self) -> None:
        self._log.close()


def add_train_arguments(p: argparse.ArgumentParser) -> None:
    """--env, --reward, --algo, --preset, --seed, --episodes and --config of one run."""
    p.add_argument("--env", choices=["reach", "grasp"], default="reach")
    add_run_arguments(p, algo="icac", algos=("icac", "cacla", "ddpg"))
    p.add_argument("--episodes", type=int, default=None, help="default: the config's 10,000")
    p.add_argument("--config", type=Path, default=None, help="JSON overrides, as icac-experiment")


def stream(cfg: RunConfig, name: str) -> np.random.Generator:
    """The acting side's generator named `name` (STREAMS)."""
    if name == "worker":
        return worker_rng(cfg, "sim-0")
    if name == "fresh":
        return np.random.default_rng([cfg.agent.seed, 1])
    return np.random.default_rng(cfg.agent.seed)


def learner_stream(cfg: RunConfig, name: str, acting: str) -> np.random.Generator:
    """The learner's generator named `name` (LEARNER_STREAMS), beside the acting stream `acting`."""
    if name == "apart":
        return np.random.default_rng([cfg.agent.seed, 2])
    if name == "actor":
        return stream(cfg, acting)
    return np.random.default_rng(cfg.agent.seed)


def train(
    cfg: RunConfig,
    env: gym.Env,
    learner: LearnerCore,
    actor: ActorCore,
    on_record: Callable[[dict[str, Any]], None],
    policy_lag: int = 0,
    stream_name: str = DEFAULT_STREAM,
) -> None:
    """`cfg`'s episodes and test trials on the cores, acting on the stream named `stream_name`."""
    run_in_process(
        env,
        learner,
        actor,
        cfg.schedule.episodes,
        stream(cfg, stream_name),
        eval_every=cfg.schedule.eval_every,
        eval_episodes=cfg.schedule.eval_episodes,
        policy_lag=policy_lag,
        on_record=on_record,
    )


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="in_process", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True, help="run directory to create")
    add_train_arguments(p)
    p.add_argument(
        "--policy-lag",
        type=int,
        default=0,
        help="act each training episode with the policy this many updates old, as the "
        "distributed system's workers do (about 4 with two workers; default 0: the latest)",
    )
    p.add_argument(
        "--stream",
        choices=list(STREAMS),
        default=DEFAULT_STREAM,
        help="generator of the env seed, exploration noise and test trials: "
        + "; ".join(f"{k}: {v}" for k, v in STREAMS.items())
        + f" (default {DEFAULT_STREAM})",
    )
    p.add_argument(
        "--learner-stream",
        choices=list(LEARNER_STREAMS),
        default="seed",
        help="generator of the learner's minibatches and mirror flags: "
        + "; ".join(f"{k}: {v}" for k, v in LEARNER_STREAMS.items())
        + " (default seed)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.policy_lag < 0:
        print(f"in_process: --policy-lag must be 0 or more, got {args.policy_lag}", file=sys.stderr)
        return 2
    try:
        cfg = config_from(args, args.episodes)
        options = {k: vars(args)[k] for k in ("stream", "learner_stream", "policy_lag")}
        writer = RunWriter(args.out, cfg, options)
    except ConfigError as err:
        print(f"in_process: {err}", file=sys.stderr)
        return 2
    env, learner, actor = build_cores(cfg, cfg.agent)
    learner.rng = learner_stream(cfg, args.learner_stream, args.stream)
    started = time.monotonic()

    def record(r: dict[str, Any]) -> None:
        writer.write(r)
        if r["kind"] == "eval":
            print(f"test trial at {r['episode']}: return {r['mean_return']:.2f} "
                  f"({time.monotonic() - started:.0f} s)", flush=True)  # fmt: skip

    try:
        train(cfg, env, learner, actor, record, args.policy_lag, args.stream)
    finally:
        writer.close()
        env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
