"""Dot: a tiny pure-numpy pixel env for fast learning tests (a 2-D stand-in for the reach task).

A red target dot and a green agent dot on a small RGB canvas. The action in [−1, 1]² sets the
agent dot's absolute position (as the reach arm's action sets joint targets). Success, when the
agent is within `success_radius` of the target, gives +10 and ends the episode; otherwise the
reward is −distance (dense) or 0 (sparse). At most `max_steps` steps (then truncated).

`reset(options={"eval_target": i})` places the target at the i-th of `num_eval_targets` fixed
held-out positions (drawn from their own seed); training resets reject every position within
`EVAL_MARGIN` of them, so they never produce an eval target.
"""

from __future__ import annotations

from typing import Any, Literal

import gymnasium as gym
import numpy as np

from icac.sim_workers.env_args import action_gain, check_modes, command_fraction

EVAL_SEED = 20_190_101
NUM_EVAL_TARGETS = 20
EVAL_MARGIN = 0.1  # training targets keep at least this distance to every eval target
TARGET_RANGE = 0.9  # targets lie in [−0.9, 0.9]²
DOT_SIGMA = 0.8  # dot radius in pixels


def eval_targets(n: int = NUM_EVAL_TARGETS) -> np.ndarray:
    """The fixed held-out targets [n, 2]."""
    return np.random.default_rng(EVAL_SEED).uniform(-TARGET_RANGE, TARGET_RANGE, size=(n, 2))


class DotEnv(gym.Env):
    """Move the green dot onto the red one; obs uint8 [H, W, 3] with H = W (``image_size``)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}  # noqa: RUF012 (gymnasium API)

    def __init__(
        self,
        reward_mode: Literal["dense", "sparse"] = "dense",
        image_size: tuple[int, int] = (12, 12),
        success_radius: float = 0.2,
        max_steps: int = 5,
        render_mode: str | None = None,
        action_room: float = 0.0,
    ) -> None:
        check_modes(reward_mode, render_mode, self.metadata)
        self._gain = action_gain(action_room)
        if image_size[0] != image_size[1]:
            raise ValueError(f"the Dot canvas is square; got image_size {image_size}")
        size = image_size[0]
        self.reward_mode = reward_mode
        self.size = size
        self.success_radius = success_radius
        self.max_steps = max_steps
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Box(0, 255, (size, size, 3), np.uint8)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_scale_deg = np.full(2, 90.0 * self._gain)  # degrees of one action unit
        self.num_eval_targets = NUM_EVAL_TARGETS
        self._eval_targets = eval_targets()
        self._target = np.zeros(2)
        self._agent = np.zeros(2)
        self._steps = 0
        self._grid = np.meshgrid(np.arange(size), np.arange(size), indexing="xy")  # (x, y)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """New target (training: random, away from eval targets; eval: the i-th); agent at 0."""
        super().reset(seed=seed)
        options = options or {}
        if "eval_target" in options:
            i = int(options["eval_target"])
            if not 0 <= i < self.num_eval_targets:
                raise ValueError(f"eval_target must be in [0, {self.num_eval_targets}), got {i}")
            self._target = self._eval_targets[i].copy()
        else:
            self._target = self._training_target()
        self._agent = np.zeros(2)
        self._steps = 0
        return self._observe(), {"success": False}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Place the agent dot at `action`; reward +10 on success, else −distance or 0."""
        self._agent = command_fraction(action, self._gain)
        self._steps += 1
        distance = float(np.linalg.norm(self._agent - self._target))
        success = distance < self.success_radius
        dense = -distance if self.reward_mode == "dense" else 0.0
        reward = 10.0 if success else dense
        truncated = not success and self._steps >= self.max_steps
        info = {"success": success, "distance": distance}
        return self._observe(), reward, success, truncated, info

    def render(self) -> np.ndarray:
        """The current observation (rgb_array)."""
        return self._observe()

    def _training_target(self) -> np.ndarray:
        while True:
            t = self.np_random.uniform(-TARGET_RANGE, TARGET_RANGE, size=2)
            if np.linalg.norm(self._eval_targets - t, axis=1).min() > EVAL_MARGIN:
                return t

    def _observe(self) -> np.ndarray:
        canvas = np.stack(
            [self._blob(self._target), self._blob(self._agent), np.zeros_like(self._grid[0])],
            axis=-1,
        )
        return (canvas * 255.0).round().astype(np.uint8)

    def _blob(self, pos: np.ndarray) -> np.ndarray:
        """A Gaussian dot (σ = DOT_SIGMA pixels, peak 1) at a sub-pixel position."""
        centre = (pos + 1.0) / 2.0 * (self.size - 1)  # (x, y) in pixels
        d2 = (self._grid[0] - centre[0]) ** 2 + (self._grid[1] - centre[1]) ** 2
        return np.exp(-d2 / (2.0 * DOT_SIGMA**2))
