"""Is the representation or the control side what limits reach? CACLA on an oracle φ, in process.

The encoder is replaced by a fixed function of the image that reads the target's position
exactly: the centroid of the red target pixels, (x, y) in [−1, 1], in φ's first two units (the
rest are 0). Everything else is the in-process loop of agent/loop.py with the run config: the
value head, the actor, Eqs. 6–7, PER, the rate limiter, exploration and the test trials. If the
test return stays low with this φ, the learned representation is not what holds reach back.

At the end, for each held-out target: how far the policy's action misses it, and how many
training successes (with exploration) happened within NEAR m of it over the whole run.

    .venv/bin/python analysis/oracle_phi.py --episodes 3000 --test-every 250 \\
        --variant per_episode '{}' \\
        --variant per_step '{"rate": {"updates_per_transition": 1.0, "updates_per_episode": 0}}'
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any
from unittest import mock

import gymnasium as gym
import numpy as np
import torch
from cores import build_cores
from torch import nn
from variants import add_run_arguments, add_variant_argument, agent_variants, reach_config

from icac.agent import cacla, policy
from icac.agent.actor_core import ActorCore
from icac.agent.config import AgentConfig, CAEConfig
from icac.agent.loop import run_in_process
from icac.agent.networks import to_float_nchw
from icac.services.config import RunConfig
from icac.sim_workers.reach import target_mask


class OracleEncoder(nn.Module):
    """Float NCHW images in [0, 1] → φ = (target centroid x, y in [−1, 1], 0, …, 0)."""

    def __init__(self, cae: CAEConfig, obs_shape: tuple[int, int, int]) -> None:
        super().__init__()
        h, w, _ = obs_shape
        self.phi_dim = cae.phi_dim
        self.register_buffer("cols", torch.linspace(-1.0, 1.0, w), persistent=False)
        self.register_buffer("rows", torch.linspace(1.0, -1.0, h), persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        red = target_mask(x.float().permute(0, 2, 3, 1) * 255.0).float()
        count = red.sum((1, 2)).clamp(min=1.0)
        cx = (red * self.cols).sum((1, 2)) / count
        cy = (red * self.rows[:, None]).sum((1, 2)) / count
        phi = torch.zeros(len(x), self.phi_dim, dtype=x.dtype, device=x.device)
        phi[:, 0], phi[:, 1] = cx, cy
        return phi


def oracle_features(
    cae: CAEConfig, obs_shape: tuple[int, int, int]
) -> Callable[[np.ndarray], np.ndarray]:
    """uint8 NHWC frames → the oracle φ as a float32 array (for fits outside a learner)."""
    encoder = OracleEncoder(cae, obs_shape)

    def phi(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return encoder(to_float_nchw(obs)).numpy()

    return phi


@contextmanager
def oracle_encoders() -> Iterator[None]:
    """Learners and actors built inside this block read φ with OracleEncoder."""
    with (
        mock.patch.object(cacla, "Encoder", OracleEncoder),
        mock.patch.object(policy, "Encoder", OracleEncoder),
    ):
        yield


NEAR = 0.06  # m: "near a held-out target" in the final report


class SuccessLog(gym.Wrapper):
    """Records the target position of every successful training step (test trials excluded)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.targets: list[np.ndarray] = []
        self._testing = False

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        self._testing = "eval_target" in (kwargs.get("options") or {})
        return self.env.reset(**kwargs)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        result = self.env.step(action)
        if result[4]["success"] and not self._testing:
            self.targets.append(np.asarray(result[4]["target"], dtype=np.float64))
        return result


def report(name: str, env: SuccessLog, actor: ActorCore, rng: np.random.Generator) -> None:
    """Per held-out target: the policy's miss (one step from reset), training successes near it."""
    held_out = env.unwrapped.eval_targets.positions
    stored = np.array(env.targets).reshape(-1, 2)
    radius = env.unwrapped.success_radius
    for i, target in enumerate(held_out):
        obs, _ = env.reset(options={"eval_target": i})
        *_, info = env.step(actor.act(obs, rng, explore=False))
        near = int((np.linalg.norm(stored - target, axis=1) < NEAR).sum())
        hit = "hit " if info["distance"] < radius else "miss"
        print(f"{name:<10} target {i:>2} ({target[0]:+.2f}, {target[1]:+.2f}) {hit} "
              f"{info['distance']:.2f} m, {near:>4} training successes near it")  # fmt: skip


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="oracle_phi", description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=3000)
    p.add_argument("--every", type=int, default=250, help="episodes between progress lines")
    p.add_argument("--test-every", type=int, default=250)
    add_run_arguments(p, "cacla")
    add_variant_argument(p)
    return p


def run_variant(name: str, cfg: AgentConfig, base: RunConfig, args: argparse.Namespace) -> None:
    """Train one variant with the oracle encoder; print progress and each test trial."""
    with oracle_encoders():
        env, learner, actor = build_cores(base, cfg)
    env = SuccessLog(env)
    started, successes = time.monotonic(), []

    def show(record: dict) -> None:
        if record["kind"] == "eval":
            print(f"{name:<10} test trial at {record['episode']}: return "
                  f"{record['mean_return']:.2f}", flush=True)  # fmt: skip
            return
        successes.append(record["success"])
        if record["episode"] % args.every == 0:
            print(f"{name:<10} episode {record['episode']:>6} updates {learner.updates:>6} "
                  f"train succ {np.mean(successes[-args.every:]):.2f} "
                  f"{time.monotonic() - started:.0f} s", flush=True)  # fmt: skip

    rng = np.random.default_rng(args.seed)
    run_in_process(
        env, learner, actor, args.episodes, rng, eval_every=args.test_every, on_record=show
    )
    report(name, env, actor, rng)
    env.close()


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    base = reach_config(args)
    for name, cfg in agent_variants(args, base):
        run_variant(name, cfg, base, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
