"""Which failed steps does CACLA's actor learn from? δ > 0 on unrewarded transitions, in process.

Eq. 7 moves the actor toward a_t wherever δ = r + γV'(φ'(s')) − V(φ(s)) > 0. On sparse reach a
failed step has r = 0 (ICAC: r_int only), and s' shows the same target with the arm elsewhere;
as every action sets absolute joint targets, V(s') = V(s) would be exact and δ = (γ − 1)V(s) < 0.
Any dependence of V on the arm's pose is noise around that margin of 0.01·V, and a failed step
with δ > 0 becomes a training target for the actor. Every --every updates this prints, for the
minibatches' failed and successful transitions: how often δ > 0 (as the update computes it, and
with the online nets in place of the target nets), the spread of V(s') − V(s) (the arm's
part) and of V'(s') − V(s') (the target nets' lag). --oracle reads φ with the oracle encoder
of analysis/oracle_phi.py, whose φ does not see the arm.

    OMP_NUM_THREADS=1 .venv/bin/python analysis/td_noise.py --algo cacla --episodes 1000 \\
        --variant lra3e-3 '{"optim": {"lr_actor": 3e-3}}'                  # and --oracle
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Callable

import numpy as np
import torch
from cores import build_cores
from oracle_phi import oracle_encoders
from variants import add_run_arguments, add_variant_argument, agent_variants, reach_config

from icac.agent.cacla import CaclaLearner
from icac.agent.loop import run_in_process
from icac.agent.replay import Batch
from icac.sim_workers.reach import SUCCESS_REWARD

COLUMNS = (
    "failed",
    "δ>0 failed",
    "online nets",
    "δ>0 rewarded",
    "sd V(s')−V(s)",
    "V'−V mean",
    "V'−V sd",
)


def failure_terms(algo: CaclaLearner, batch: Batch) -> dict[str, np.ndarray]:
    """Per sampled transition, before the update: failed (r below the success reward), δ as
    Eq. 6 has it, δ with the online nets, V(s') − V(s) and V'(s') − V(s')."""
    with torch.no_grad():
        x, next_x = algo.images(batch.obs), algo.images(batch.next_obs)
        v = algo.value(algo.encoder(x)).float().cpu().numpy()
        v_next = algo.value(algo.encoder(next_x)).float().cpu().numpy()
        v_target = algo.target_value(algo.target_encoder(next_x)).float().cpu().numpy()
    gamma, live = algo.cfg.optim.gamma, 1.0 - batch.dones
    return {
        "failed": batch.rewards < SUCCESS_REWARD / 2,
        "td": batch.rewards + gamma * live * v_target - v,
        "td_online": batch.rewards + gamma * live * v_next - v,
        "arm": v_next - v,
        "lag": v_target - v_next,
    }


class Recorder:
    """Wraps the learner's update: collects `failure_terms` and prints a row every `every`."""

    def __init__(self, algo: CaclaLearner, name: str, every: int) -> None:
        self.algo, self.name, self.every = algo, name, every
        self.update: Callable = algo.update
        self.terms: list[dict[str, np.ndarray]] = []

    def __call__(self, batch: Batch) -> tuple[np.ndarray, dict[str, float]]:
        self.terms.append(failure_terms(self.algo, batch))
        if len(self.terms) == self.every:
            print(self.row(), flush=True)
            self.terms.clear()
        return self.update(batch)

    def row(self) -> str:
        t = {k: np.concatenate([d[k] for d in self.terms]) for k in self.terms[0]}
        failed, rewarded = t["failed"], ~t["failed"]
        cells = [
            failed.mean(),
            (t["td"][failed] > 0).mean(),
            (t["td_online"][failed] > 0).mean(),
            (t["td"][rewarded] > 0).mean() if rewarded.any() else float("nan"),
            t["arm"][failed].std(),
            t["lag"][failed].mean(),
            t["lag"][failed].std(),
        ]
        return f"{self.name:<12}" + "".join(f"{c:>14.3f}" for c in cells)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="td_noise", description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--every", type=int, default=200, help="updates per printed row")
    add_run_arguments(p, algo="cacla")
    p.add_argument("--oracle", action="store_true", help="φ from the oracle encoder")
    add_variant_argument(p)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.reward != "sparse":
        print("td_noise: failed steps are only told apart on sparse rewards", file=sys.stderr)
        return 2
    base = reach_config(args)
    print(f"{'variant':<12}" + "".join(f"{c:>14}" for c in COLUMNS))
    for name, cfg in agent_variants(args, base):
        with oracle_encoders() if args.oracle else contextlib.nullcontext():
            env, learner, actor = build_cores(base, cfg)
        learner.algo.update = Recorder(learner.algo, name, args.every)
        rng = np.random.default_rng(args.seed)
        run_in_process(env, learner, actor, args.episodes, rng, eval_every=args.episodes)
        env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
