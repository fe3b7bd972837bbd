"""The worker's acting core: the newest policy it has, Gaussian exploration in joint units."""

from __future__ import annotations

import numpy as np
import torch

from icac.agent.config import AgentConfig
from icac.agent.exploration import (
    annealed_sigma_deg,
    explores_uniformly,
    gaussian_action,
    sigma_in_action_units,
    uniform_action,
)
from icac.agent.policy import (
    PolicySnapshot,
    build_policy,
    check_snapshot,
    fingerprint,
    tensor_shapes,
)


class ActorCore:
    """Acts with the policy mean, plus N(0, σ²) noise when exploring (Alg. 1 line 7)."""

    def __init__(
        self,
        cfg: AgentConfig,
        obs_shape: tuple[int, int, int],
        action_dim: int,
        action_scale_deg: np.ndarray,
    ) -> None:
        self.obs_shape = tuple(obs_shape)
        self.policy = build_policy(cfg, self.obs_shape, action_dim).eval().requires_grad_(False)
        self.fingerprint = fingerprint(cfg, self.obs_shape, action_dim)
        self.shapes = tensor_shapes(cfg, self.obs_shape, action_dim)
        self.exploration = cfg.exploration
        self.action_scale_deg = np.asarray(action_scale_deg, dtype=np.float64)
        self.version = -1  # nothing loaded yet: the freshly initialised policy
        self.sigma = self._sigma_at(self.version)  # σ per action dimension; changes on load
        if self.sigma.shape != (action_dim,):
            raise ValueError(f"action_scale_deg needs {action_dim} entries, got {self.sigma.shape}")

    def _sigma_at(self, version: int) -> np.ndarray:
        """σ per action dimension for a policy of `version` (annealed by it, if asked)."""
        return sigma_in_action_units(
            annealed_sigma_deg(self.exploration, version), self.action_scale_deg
        )

    def load(self, snapshot: PolicySnapshot, *, newer_only: bool = True) -> bool:
        """Apply a newer snapshot; False (and no change) for one not newer than the current.

        ``newer_only=False`` applies it whatever its version: the policy of a learner that
        restarted from a checkpoint older than the policy held. Raises PolicyMismatch when the
        snapshot was built for another architecture.
        """
        check_snapshot(snapshot, self.fingerprint, self.shapes)
        if newer_only and snapshot.version <= self.version:
            return False
        tensors = {k: torch.from_numpy(v) for k, v in snapshot.tensors.items()}
        self.policy.load_state_dict(tensors)
        self.version = snapshot.version
        self.sigma = self._sigma_at(self.version)
        return True

    def act(self, obs: np.ndarray, rng: np.random.Generator, explore: bool) -> np.ndarray:
        """uint8 HWC image → f32 action in [−1, 1]^|A|: the mean, or a Gaussian sample around it
        (a uniform one during the start steps, `exploration.uniform_updates`, or with
        probability `exploration.uniform_prob`)."""
        if obs.dtype != np.uint8 or obs.shape != self.obs_shape:
            raise ValueError(f"obs must be uint8 {self.obs_shape}, got {obs.dtype} {obs.shape}")
        if explore and explores_uniformly(self.exploration, self.version, rng):
            return uniform_action(self.sigma.shape[0], rng)
        with torch.no_grad():
            mean = self.policy(torch.from_numpy(obs[None]))[0].numpy()
        return gaussian_action(mean, self.sigma, rng) if explore else mean.astype(np.float32)
