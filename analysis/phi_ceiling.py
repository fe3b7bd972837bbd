"""How far could an actor get on the learned φ? A supervised ceiling for reach, in process.

Deep CACLA / ICAC train for --episodes episodes in process (agent/loop.py, the cores of the
distributed system, as analysis/phi_health.py does). Every --every episodes the encoder is
frozen and a fresh actor of the paper's shape (φ → 20 tanh → 3 tanh) is fitted by supervised
regression to the inverse-kinematics solution of --fit reset frames: the best one-step action,
which the sparse reward can only hint at. Its one-step success on the 20 held-out test targets
and on --fresh other targets is what φ allows; next to it, the RL actor's on the same frames
and the linear R² of the target's position. The same fit on the oracle φ (the target centroid,
analysis/oracle_phi.py) gives the ceiling of a perfect representation.

    OMP_NUM_THREADS=1 .venv/bin/python analysis/phi_ceiling.py --algo cacla --episodes 3000 \\
        --every 500 --variant lra3e-3 '{"optim": {"lr_actor": 3e-3}}'
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from typing import Literal

import numpy as np
import torch
from cores import build_cores
from oracle_phi import oracle_features
from phi_stats import probe_r2
from variants import add_run_arguments, add_variant_argument, agent_variants, reach_config

from icac.agent.config import AgentConfig
from icac.agent.loop import run_in_process
from icac.agent.networks import Actor
from icac.services.config import EnvConfig, RunConfig
from icac.sim_workers.make import make_env
from icac.sim_workers.reach import ReachEnv

FIT_STEPS = 2000
FIT_RATE = 1e-2


class TargetFrames:
    """Reset frames (arm at q = 0) of fixed targets, their best actions, and a one-step check."""

    def __init__(self, env_cfg: EnvConfig, fit: int, fresh: int, seed: int) -> None:
        self.env: ReachEnv = make_env(env_cfg).unwrapped
        rng = np.random.default_rng(seed)
        self.fit_seeds = [int(s) for s in rng.integers(2**31, size=fit)]
        self.fresh_seeds = [int(s) for s in rng.integers(2**31, size=fresh)]
        self.fit_obs, self.fit_targets = self._frames(self.fit_seeds)
        self.fresh_obs, _ = self._frames(self.fresh_seeds)
        test = [self.env.reset(options={"eval_target": i}) for i in range(self._num_test)]
        self.test_obs = np.stack([obs for obs, _ in test])
        self.best_actions = np.stack([self._best_action(t) for t in self.fit_targets])

    @property
    def _num_test(self) -> int:
        return len(self.env.eval_targets.positions)

    def _frames(self, seeds: list[int]) -> tuple[np.ndarray, np.ndarray]:
        obs, targets = [], []
        for s in seeds:
            o, info = self.env.reset(seed=s)
            obs.append(o)
            targets.append(info["target"])
        return np.stack(obs), np.stack(targets)

    def _best_action(self, target: np.ndarray) -> np.ndarray:
        """The joints that put the gripper centre on the target centre, as an action in [−1, 1].

        A target sampled at the rim of the workspace (its 1 mm cell counts as reachable) may lie
        just beyond full stretch: the arm then stretches toward it (`Arm.aim`). Degrees per
        action unit come from the env, so an ``env.action_room`` is honoured."""
        q, _ = self.env.arm.aim(target - self.env.workspace.base_xy)
        return np.clip(np.degrees(q) / self.env.action_scale_deg, -1.0, 1.0).astype(np.float32)

    def success(self, actions: np.ndarray, which: Literal["test", "fit", "fresh"]) -> float:
        """Fraction of one-step successes of `actions` [i] from reset frame i of `which` set."""
        hits = []
        for i, action in enumerate(actions):
            if which == "test":
                self.env.reset(options={"eval_target": i})
            else:
                self.env.reset(seed=(self.fit_seeds if which == "fit" else self.fresh_seeds)[i])
            hits.append(self.env.step(action)[4]["success"])
        return float(np.mean(hits))


def fit_actor(phi: np.ndarray, actions: np.ndarray, hidden: int, seed: int) -> Actor:
    """A fresh actor fitted to φ → action by full-batch Adam on the mean squared error.

    φ is standardised per unit first (from the fit frames), so the fit measures what φ holds,
    not how its scale suits the tanh layer; the returned actor includes that step.
    """
    torch.manual_seed(seed)
    x, y = torch.from_numpy(phi), torch.from_numpy(actions)
    mean, std = x.mean(0), x.std(0).clamp(min=1e-3)
    actor = Actor(x.shape[1], hidden, y.shape[1])
    opt = torch.optim.Adam(actor.parameters(), lr=FIT_RATE)
    for _ in range(FIT_STEPS):
        loss = (actor((x - mean) / std) - y).pow(2).sum(1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    actor.net.insert(0, Standardise(mean, std))
    return actor


class Standardise(torch.nn.Module):
    """(x − mean) / std with fixed statistics."""

    def __init__(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        super().__init__()
        self.mean, self.std = mean, std

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std


def ceiling_row(
    frames: TargetFrames,
    phi_of: Callable[[np.ndarray], np.ndarray],
    rl_act: Callable[[np.ndarray], np.ndarray] | None,
    hidden: int,
    seed: int,
) -> str:
    """One table row: R² target, the fitted actor's and the RL actor's one-step success."""
    phi_fit = phi_of(frames.fit_obs)
    actor = fit_actor(phi_fit, frames.best_actions, hidden, seed)
    with torch.no_grad():
        fitted_test = actor(torch.from_numpy(phi_of(frames.test_obs))).numpy()
        fitted_fresh = actor(torch.from_numpy(phi_of(frames.fresh_obs))).numpy()
    cells = [
        probe_r2(phi_fit, frames.fit_targets),
        frames.success(fitted_test, "test"),
        frames.success(fitted_fresh, "fresh"),
    ]
    if rl_act is not None:
        cells += [frames.success(rl_act(frames.test_obs), "test")]
        cells += [frames.success(rl_act(frames.fresh_obs), "fresh")]
    return "".join(f"{c:>10.2f}" for c in cells)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="phi_ceiling", description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=3000)
    p.add_argument("--every", type=int, default=500, help="episodes between ceiling rows")
    add_run_arguments(p, algo="cacla")
    p.add_argument("--fit", type=int, default=2000, help="reset frames the actor is fitted on")
    p.add_argument("--fresh", type=int, default=300, help="other targets it is checked on")
    add_variant_argument(p)
    return p


def run_variant(
    name: str, cfg: AgentConfig, base: RunConfig, frames: TargetFrames, args: argparse.Namespace
) -> None:
    """Train one variant in process; a ceiling row every --every episodes, and its test trials."""
    env, learner, actor = build_cores(base, cfg)
    started, rng = time.monotonic(), np.random.default_rng(args.seed)

    def rl_act(obs: np.ndarray) -> np.ndarray:
        no_noise = np.random.default_rng(0)  # unused without exploration
        return np.stack([actor.act(o, no_noise, explore=False) for o in obs])

    def show(record: dict) -> None:
        if record["kind"] == "eval":
            print(f"{name:<12}test trial at {record['episode']}: return "
                  f"{record['mean_return']:.2f}", flush=True)  # fmt: skip
        elif record["episode"] % args.every == 0:
            row = ceiling_row(frames, learner.phi, rl_act, cfg.heads.actor_hidden, args.seed)
            print(f"{name:<12}{record['episode']:>8}{row}{time.monotonic() - started:>6.0f}",
                  flush=True)  # fmt: skip

    run_in_process(env, learner, actor, args.episodes, rng, eval_every=args.every, on_record=show)
    env.close()


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    base = reach_config(args)
    frames = TargetFrames(base.env, args.fit, args.fresh, seed=12345)
    oracle_phi = oracle_features(base.agent.cae, base.obs_shape)
    print(f"{'variant':<12}{'episode':>8}{'R² target':>10}{'fit test':>10}{'fit fresh':>10}"
          f"{'RL test':>10}{'RL fresh':>10}{'s':>6}")  # fmt: skip
    row = ceiling_row(frames, oracle_phi, None, base.agent.heads.actor_hidden, args.seed)
    print(f"{'oracle φ':<12}{'':>8}{row}", flush=True)
    for name, cfg in agent_variants(args, base):
        run_variant(name, cfg, base, frames, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
