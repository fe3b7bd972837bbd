"""The acting policy as it travels to workers: uint8 image → action, versioned and fingerprinted.

CACLA/ICAC workers need the encoder with the actor (the actor reads φ); DDPG needs its actor tower.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from icac.agent.config import AgentConfig
from icac.agent.ddpg_networks import DDPGActor
from icac.agent.networks import Actor, Encoder, to_float_nchw


class PolicyMismatch(ValueError):
    """A snapshot built for another architecture than the one this actor runs."""


@dataclass(frozen=True)
class PolicySnapshot:
    """Weights of the acting policy: `version` (learner updates), architecture `fingerprint`."""

    version: int
    fingerprint: str
    algo: str
    tensors: dict[str, np.ndarray]


class PixelPolicy(nn.Module):
    """uint8 NHWC images → actions: `net` applied to `to_float_nchw(obs)`."""

    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        self.net = net

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """uint8 [N, H, W, C] → actions [N, |A|]."""
        return self.net(to_float_nchw(obs))


def cacla_policy(encoder: Encoder, actor: Actor) -> PixelPolicy:
    """Ac(φ(s)): the encoder followed by the actor (modules are shared, not copied)."""
    return PixelPolicy(nn.Sequential(encoder, actor))


def build_policy(cfg: AgentConfig, obs_shape: tuple[int, int, int], action_dim: int) -> PixelPolicy:
    """A freshly initialised policy of the architecture `cfg` describes."""
    if cfg.algo == "ddpg":
        return PixelPolicy(DDPGActor(cfg.ddpg, obs_shape, action_dim))
    encoder = Encoder(cfg.cae, obs_shape)
    return cacla_policy(encoder, Actor(cfg.cae.phi_dim, cfg.heads.actor_hidden, action_dim))


def tensor_shapes(
    cfg: AgentConfig, obs_shape: tuple[int, int, int], action_dim: int
) -> dict[str, tuple[int, ...]]:
    """Ordered tensor names and shapes of the policy (built on the meta device: no memory)."""
    with torch.device("meta"):
        module = build_policy(cfg, obs_shape, action_dim)
    return {k: tuple(v.shape) for k, v in module.state_dict().items()}


def fingerprint(cfg: AgentConfig, obs_shape: tuple[int, int, int], action_dim: int) -> str:
    """sha256 of algo, obs shape, action dim and the ordered tensor names and shapes."""
    shapes = tensor_shapes(cfg, obs_shape, action_dim)
    desc = {
        "algo": cfg.algo,
        "obs_shape": list(obs_shape),
        "action_dim": action_dim,
        "tensors": [[k, list(s)] for k, s in shapes.items()],
    }
    return hashlib.sha256(json.dumps(desc).encode()).hexdigest()


def snapshot_of(module: nn.Module, version: int, fp: str, algo: str) -> PolicySnapshot:
    """Copy a policy module's weights, on whatever device, into float32 CPU numpy arrays."""
    tensors = {k: v.detach().float().cpu().numpy().copy() for k, v in module.state_dict().items()}
    return PolicySnapshot(version=version, fingerprint=fp, algo=algo, tensors=tensors)


def check_snapshot(
    snapshot: PolicySnapshot, expected_fp: str, expected_shapes: dict[str, tuple[int, ...]]
) -> None:
    """Raise PolicyMismatch naming what differs when the snapshot's architecture is not ours."""
    got = {k: tuple(v.shape) for k, v in snapshot.tensors.items()}
    problems = []
    missing = [k for k in expected_shapes if k not in got]
    extra = [k for k in got if k not in expected_shapes]
    shapes = [
        f"{k}: {got[k]} != {s}" for k, s in expected_shapes.items() if k in got and got[k] != s
    ]
    if missing:
        problems.append(f"missing tensors {missing}")
    if extra:
        problems.append(f"unexpected tensors {extra}")
    if shapes:
        problems.append(f"shape mismatch {shapes}")
    if snapshot.fingerprint != expected_fp:
        problems.append(
            f"fingerprint {snapshot.fingerprint[:12]} != ours {expected_fp[:12]} "
            f"(snapshot algo {snapshot.algo!r}; algo, obs shape or action dim differ)"
        )
    bad_dtype = [k for k, v in snapshot.tensors.items() if v.dtype != np.float32]
    if bad_dtype:
        problems.append(f"tensors not float32: {bad_dtype}")
    if problems:
        raise PolicyMismatch("policy snapshot does not fit this actor: " + "; ".join(problems))
