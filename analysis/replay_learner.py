"""Train a fresh learner in process on a distributed run's episode log, and test it as it goes.

The run's stored episodes (RUN_DIR/episodes.log, in the order the learner stored them) go into a
new LearnerCore with the run's config, scored again by its own ITM (Deep ICAC), with every owed
update done before the next episode, as agent/loop.py does in process; every --every episodes
its policy is tested on the 20 held-out targets. The data is the run's; only the learner's side
is the in-process loop's. So a run whose replay tests as the run did was held back by its data
(how its workers acted), not by how the learner service interleaves storing and training.

    OMP_NUM_THREADS=1 .venv/bin/python analysis/replay_learner.py runs/grid/reach-sparse-icac-s1
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from cores import build_cores

from icac.agent.loop import evaluate
from icac.services.config import ConfigError, load_run_config
from icac.services.episode_log import LOG_NAME, EpisodeLog
from icac.services.learner import episode_of


def replay(run_dir: Path, every: int, seed: int | None) -> list[dict]:
    """One line per test trial: episodes, updates, mean return, ITM nodes, r_int per step."""
    cfg = load_run_config(run_dir)
    if seed is not None:
        cfg.agent.seed = seed
    env, learner, actor = build_cores(cfg, cfg.agent)
    lines, r_int, steps = [], 0.0, 0
    log = EpisodeLog(run_dir)
    try:
        for n, record in enumerate(log, 1):
            scored = learner.ingest(episode_of(record.episode))
            r_int, steps = r_int + float(scored.rewards_int.sum()), steps + scored.episode.length
            while learner.can_train():
                learner.train_step()
            if n % every == 0:
                actor.load(learner.policy_snapshot())
                test = evaluate(env, actor, np.random.default_rng(0), cfg.schedule.eval_episodes)
                nodes = None if learner.intrinsic is None else learner.intrinsic.num_nodes
                lines.append({"episodes": n, "updates": learner.updates,
                              "mean_return": test["mean_return"], "itm_nodes": nodes,
                              "r_int_per_step": r_int / steps})  # fmt: skip
                print(lines[-1], flush=True)
                r_int, steps = 0.0, 0
    finally:
        log.close()
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir", type=Path, help=f"the run's directory (config.json, {LOG_NAME})")
    p.add_argument("--every", type=int, default=250, help="episodes between test trials")
    p.add_argument("--learner-seed", type=int, default=None, help="default: the run's seed")
    args = p.parse_args(argv)
    if args.every < 1:
        print("replay_learner: --every must be at least 1", file=sys.stderr)
        return 2
    if not (args.run_dir / LOG_NAME).exists():
        print(f"replay_learner: no {LOG_NAME} in {args.run_dir}", file=sys.stderr)
        return 2
    try:
        replay(args.run_dir, args.every, args.learner_seed)
    except ConfigError as err:
        print(f"replay_learner: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
