"""How far the policy's mean action moves in L updates: what a policy lag of L puts between
the policy that acts an episode and the learner's.

Trains one run in process (Algorithm 1's loop, no lag) and, for each training episode, takes
the largest component of |μ_u(s) − μ_{u−L}(s)| on the episode's first frame s, where μ_u is the
acting policy (u updates) and μ_{u−L} the policy L updates before. Prints the median and 90th
percentile per range of updates and lag, with the exploration σ in the same action units.

    OMP_NUM_THREADS=1 .venv/bin/python analysis/policy_drift.py --seed 1 --episodes 600 \\
        --config docs/results/cacla_var_decay_step_mirror750.json --lags 1 4 8
"""

from __future__ import annotations

import argparse
import sys
from collections import deque
from typing import Any

import numpy as np
from cores import build_cores
from in_process import add_train_arguments

from icac.agent import loop
from icac.agent.actor_core import ActorCore
from icac.agent.episode import Episode
from icac.services.cli_common import config_from
from icac.services.config import ConfigError, RunConfig


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="policy_drift", description=__doc__.split("\n\n")[0])
    add_train_arguments(p)
    p.add_argument("--lags", type=int, nargs="+", default=[1, 4, 8], help="L, updates back")
    p.add_argument(
        "--bins",
        type=int,
        nargs="+",
        default=[100, 250, 500, 1000],
        help="upper ends of the ranges of updates the drift is summarised over",
    )
    return p


def measure_drift(
    cfg: RunConfig, lags: list[int]
) -> tuple[list[tuple[int, int, float]], np.ndarray]:
    """(updates, L, max |Δμ|) per training episode and lag once the learner has max(lags)
    updates, and σ per action component."""
    env, learner, actor = build_cores(cfg, cfg.agent)
    history = deque([learner.policy_snapshot()], maxlen=max(lags) + 1)
    train_step = learner.train_step

    def kept_train_step() -> dict[str, float]:
        metrics = train_step()
        history.append(learner.policy_snapshot())
        return metrics

    learner.train_step = kept_train_step  # type: ignore[method-assign]
    earlier = ActorCore(cfg.agent, cfg.obs_shape, len(actor.sigma), actor.action_scale_deg)
    rows: list[tuple[int, int, float]] = []
    rollout = loop.rollout

    def measured_rollout(
        env_: Any,
        actor_: ActorCore,
        rng: np.random.Generator,
        explore: bool,
        options: dict[str, Any] | None = None,
        seed: int | None = None,
    ) -> Episode:
        episode = rollout(env_, actor_, rng, explore, options, seed)
        if explore and learner.updates >= max(lags):
            frame = episode.obs[0]
            now = actor.act(frame, np.random.default_rng(0), False)
            for lag in lags:
                earlier.version = -1  # load() takes only newer versions
                earlier.load(history[-1 - lag])
                then = earlier.act(frame, np.random.default_rng(0), False)
                rows.append((learner.updates, lag, float(np.abs(now - then).max())))
        return episode

    loop.rollout = measured_rollout
    try:
        loop.run_in_process(
            env, learner, actor, cfg.schedule.episodes, np.random.default_rng(cfg.agent.seed),
            eval_every=cfg.schedule.episodes + 1,
        )  # fmt: skip
    finally:
        loop.rollout = rollout
        env.close()
    return rows, actor.sigma


def summary(rows: list[tuple[int, int, float]], bins: list[int]) -> list[str]:
    """A line per range of updates and lag: median and 90th percentile of max |Δμ|."""
    table = np.array(rows, dtype=np.float64).reshape(-1, 3)
    lines, low = [], 0
    for high in bins:
        for lag in sorted({int(x) for x in table[:, 1]}):
            pick = (table[:, 0] >= low) & (table[:, 0] < high) & (table[:, 1] == lag)
            if pick.any():
                drift = table[pick, 2]
                lines.append(
                    f"updates {low}-{high}  lag {lag}:  max |Δμ| median {np.median(drift):.3f}"
                    f"  p90 {np.quantile(drift, 0.9):.3f}  ({pick.sum()} episodes)"
                )
        low = high
    return lines


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if min(args.lags) < 1:
        print(f"policy_drift: --lags must be 1 or more, got {args.lags}", file=sys.stderr)
        return 2
    try:
        cfg = config_from(args, args.episodes)
    except ConfigError as err:
        print(f"policy_drift: {err}", file=sys.stderr)
        return 2
    rows, sigma = measure_drift(cfg, args.lags)
    print(f"exploration σ (action units): {[round(float(s), 3) for s in sigma]}")
    print("\n".join(summary(rows, args.bins)) or "no episode after max(--lags) updates")
    return 0


if __name__ == "__main__":
    sys.exit(main())
