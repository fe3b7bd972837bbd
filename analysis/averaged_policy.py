"""Would a Polyak average of the policy's weights test higher than the policy itself?

Trains one run exactly as analysis/in_process.py does (same config, same random streams, same
test trials) and keeps, beside it, averages θ̄ ← θ̄ + τ(θ − θ̄) of the acting policy's weights
(encoder and actor; DDPG's actor tower), one per --tau, updated after every episode that trained.
At each test trial every average is tested on the same held-out targets with its own env and
actor core, so the run's training is untouched: its own returns are those of the run
in_process.py makes with the same arguments. Prints each trial and writes OUT (JSON): the taus
and, per trial, the return per target of the policy ("policy") and of each average.

    OMP_NUM_THREADS=1 .venv/bin/python analysis/averaged_policy.py --algo icac --seed 3 \\
        --episodes 2000 --config docs/results/cacla_var_decay_step.json --tau 0.02 --tau 0.05 \\
        --out runs/averaged-icac-s3.json
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from cores import build_cores
from in_process import add_train_arguments, train

from icac.agent.actor_core import ActorCore
from icac.agent.loop import evaluate
from icac.agent.policy import PolicySnapshot
from icac.services.cli_common import config_from
from icac.services.config import ConfigError
from icac.sim_workers.make import make_env


class PolicyAverage:
    """θ̄ ← θ̄ + τ(θ − θ̄) over a policy's snapshots (the first one starts it)."""

    def __init__(self, tau: float) -> None:
        if not 0.0 < tau <= 1.0:
            raise ValueError(f"tau must be in (0, 1], got {tau}")
        self.tau = tau
        self.average: PolicySnapshot | None = None  # the first snapshot's architecture

    def update(self, snapshot: PolicySnapshot) -> None:
        """Move the average toward `snapshot`'s weights."""
        if self.average is None:
            tensors = {k: v.copy() for k, v in snapshot.tensors.items()}
            self.average = replace(snapshot, tensors=tensors)
            return
        for k, v in snapshot.tensors.items():
            self.average.tensors[k] += self.tau * (v - self.average.tensors[k])

    def snapshot(self, version: int) -> PolicySnapshot:
        """A copy of the average, numbered `version`."""
        if self.average is None:
            raise ValueError("no snapshot averaged yet")
        tensors = {k: v.copy() for k, v in self.average.tensors.items()}
        return replace(self.average, version=version, tensors=tensors)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="averaged_policy", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True, help="JSON file to write")
    add_train_arguments(p)
    p.add_argument("--tau", type=float, action="append", help="averaging rate (repeatable)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        cfg = config_from(args, args.episodes)
        averages = [PolicyAverage(t) for t in args.tau or [0.02]]
    except (ConfigError, ValueError) as err:
        print(f"averaged_policy: {err}", file=sys.stderr)
        return 2
    env, learner, actor = build_cores(cfg, cfg.agent)
    test_env = make_env(cfg.env)
    scale = env.unwrapped.action_scale_deg
    testers = [ActorCore(cfg.agent, cfg.obs_shape, len(scale), scale) for _ in averages]
    result: dict[str, Any] = {"taus": [a.tau for a in averages], "trials": []}
    trained_at = -1

    def record(r: dict[str, Any]) -> None:
        nonlocal trained_at
        if r["kind"] == "episode" and learner.updates != trained_at:
            trained_at = learner.updates
            snapshot = learner.policy_snapshot()
            for average in averages:
                average.update(snapshot)
        if r["kind"] != "eval":
            return
        trial = {"episodes": r["episode"], "policy": r["returns"], "averages": []}
        for average, tester in zip(averages, testers, strict=True):
            tester.load(average.snapshot(version=r["episode"]))
            test = evaluate(test_env, tester, np.random.default_rng(0), len(r["returns"]))
            trial["averages"].append(test["returns"])
        result["trials"].append(trial)
        args.out.write_text(json.dumps(result))
        means = " ".join(
            f"τ {a.tau:g} {np.mean(x):.2f}"
            for a, x in zip(averages, trial["averages"], strict=True)
        )
        print(f"test trial at {r['episode']}: policy {r['mean_return']:.2f}, {means}", flush=True)

    try:
        train(cfg, env, learner, actor, record)
    finally:
        env.close()
        test_env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
