"""The test-trial return of uniform random actions on the held-out targets (the floor of Fig. 5).

.venv/bin/python analysis/random_baseline.py --env reach --reward sparse --repeats 20
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from icac.agent.loop import random_return
from icac.services.config import build_config
from icac.sim_workers.make import make_env


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="random_baseline", description=__doc__.split("\n\n")[0])
    p.add_argument("--env", choices=["reach", "grasp"], default="reach")
    p.add_argument("--reward", choices=["dense", "sparse"], default="sparse")
    p.add_argument("--preset", choices=["paper", "quick"], default="quick")
    p.add_argument("--repeats", type=int, default=20, help="test trials of 20 held-out targets")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    cfg = build_config(
        preset_name=args.preset, env=args.env, reward=args.reward, algo="cacla", seed=args.seed
    )
    env = make_env(cfg.env)
    rng = np.random.default_rng(args.seed)
    n = env.unwrapped.num_eval_targets
    trials = [random_return(env, rng, repeats=1) for _ in range(args.repeats)]
    print(
        f"{args.env} {args.reward}: uniform random actions, {args.repeats} test trials of "
        f"{n} held-out targets: mean return {np.mean(trials):.2f} "
        f"± {np.std(trials):.2f} (std over trials)"
    )
    env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
