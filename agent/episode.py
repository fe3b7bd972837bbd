"""One episode as a worker reports it: frames, actions and extrinsic rewards."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Episode:
    """obs uint8 [T+1, H, W, C], actions f32 [T, A] in [−1, 1], rewards f32 [T] (extrinsic).

    `terminated` is true when the last transition ended the task (success, toppled): its target
    gets no bootstrap. A truncated episode (step limit) has terminated = False.
    `policy_version` is the version of the policy that chose every action (0: the initial one).
    """

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: bool
    success: bool
    policy_version: int = 0

    @property
    def length(self) -> int:
        """Number of transitions T."""
        return int(self.actions.shape[0])

    def action_at_bound(self, bound: float = 0.99) -> float:
        """Share of action components at the edge of the range (|a| ≥ bound): how far a tanh
        actor (DDPG's above all) and its clipped exploration push into the edge of the box
        (the joint limits, unless ``env.action_room`` puts them inside it)."""
        return float(np.mean(self._at_bound(bound)))

    def joints_at_bound(self, bound: float = 0.99) -> list[float]:
        """``action_at_bound`` per action component (joint): which joints sit at their limits."""
        return [float(x) for x in np.mean(self._at_bound(bound), axis=0)]

    def _at_bound(self, bound: float) -> np.ndarray:
        return np.abs(self.actions) >= bound

    def validate(self, obs_shape: tuple[int, int, int], action_dim: int) -> None:
        """Raise ValueError naming the first field that does not fit (untrusted input)."""
        if self.obs.dtype != np.uint8 or self.obs.ndim != 4 or self.obs.shape[1:] != obs_shape:
            raise ValueError(
                f"obs must be uint8 [T+1, {obs_shape}], got {self.obs.dtype} {self.obs.shape}"
            )
        t = self.obs.shape[0] - 1
        if t < 1:
            raise ValueError("an episode needs at least one transition (two frames)")
        if self.actions.dtype != np.float32 or self.actions.shape != (t, action_dim):
            raise ValueError(
                f"actions must be float32 [{t}, {action_dim}], "
                f"got {self.actions.dtype} {self.actions.shape}"
            )
        if not np.all(np.isfinite(self.actions)) or np.abs(self.actions).max() > 1.0:
            raise ValueError("actions must be finite and in [-1, 1]")
        if self.rewards.dtype != np.float32 or self.rewards.shape != (t,):
            raise ValueError(
                f"rewards must be float32 [{t}], got {self.rewards.dtype} {self.rewards.shape}"
            )
        if not np.all(np.isfinite(self.rewards)):
            raise ValueError("rewards must be finite")
        if not isinstance(self.terminated, bool) or not isinstance(self.success, bool):
            raise ValueError("terminated and success must be bool")
        version = self.policy_version
        if not isinstance(version, int) or isinstance(version, bool) or version < 0:
            raise ValueError(f"policy_version must be an int >= 0, got {version!r}")
