"""Does φ stay alive while Deep ICAC / CACLA learns reach? Variants side by side, in process.

For each variant (JSON overrides of the run config's `agent` section) the in-process loop
(agent/loop.py: the same cores as the distributed system, no Zenoh) trains for --episodes
episodes. Every --every episodes φ of fixed probe frames is measured: units alive, and the
held-out R² of linear probes φ → target xy and φ → gripper xy. The last lines of each variant are
its test trials (20 held-out targets, no exploration; every --test-every episodes or at the end).

    .venv/bin/python analysis/phi_health.py --episodes 600 \\
        --variant base '{}' --variant fp32 '{"precision": "fp32"}'
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from cores import build_cores
from phi_stats import active_units, probe_frames, probe_r2
from variants import add_run_arguments, add_variant_argument, agent_variants, reach_config

from icac.agent.learner_core import LearnerCore
from icac.agent.loop import run_in_process


class Tracker:
    """The on_record hook: every `every` episodes, φ of the probe frames and a table row; each
    test trial as it ends."""

    def __init__(
        self,
        name: str,
        learner: LearnerCore,
        probe: tuple[np.ndarray, np.ndarray, np.ndarray],
        every: int,
    ) -> None:
        self.name, self.learner, self.probe, self.every = name, learner, probe, every
        self.successes: list[bool] = []
        self.started = time.monotonic()

    def __call__(self, record: dict) -> None:
        if record["kind"] == "eval":
            ret, succ = record["mean_return"], record["success_rate"]
            print(f"{self.name:<14} test trial at {record['episode']}: return {ret:.2f}, "
                  f"success {succ:.0%}", flush=True)  # fmt: skip
            return
        self.successes.append(bool(record["success"]))
        if record["episode"] % self.every:
            return
        obs, targets, grippers = self.probe
        phi = self.learner.phi(obs)
        print(
            f"{self.name:<14}{record['episode']:>8}{self.learner.updates:>8}"
            f"{active_units(phi):>6}{probe_r2(phi, targets):>10.3f}"
            f"{probe_r2(phi, grippers):>11.3f}{np.mean(self.successes[-self.every :]):>11.2f}"
            f"{time.monotonic() - self.started:>6.0f}",
            flush=True,
        )


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="phi_health", description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=600)
    p.add_argument("--every", type=int, default=100)
    add_run_arguments(p, algo="icac")
    p.add_argument("--frames", type=int, default=400, help="probe frames")
    p.add_argument(
        "--test-every",
        type=int,
        default=None,
        help="episodes between test trials (default: at the end)",
    )
    add_variant_argument(p)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    base = reach_config(args)
    obs, targets, grippers = probe_frames(base.env, args.frames, seed=12345)
    print(f"{'variant':<14}{'episode':>8}{'updates':>8}{'alive':>6}{'R² target':>10}"
          f"{'R² gripper':>11}{'train succ':>11}{'s':>6}")  # fmt: skip
    for name, cfg in agent_variants(args, base):
        env, learner, actor = build_cores(base, cfg)
        rng = np.random.default_rng(args.seed)
        tracker = Tracker(name, learner, (obs, targets, grippers), args.every)
        run_in_process(
            env,
            learner,
            actor,
            args.episodes,
            rng,
            eval_every=args.test_every or args.episodes,
            on_record=tracker,
        )
        env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
