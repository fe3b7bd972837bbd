"""Building the env a run's config names."""

from __future__ import annotations

import gymnasium as gym

from icac.services.config import EnvConfig
from icac.sim_workers.registration import ENV_IDS


def make_env(env: EnvConfig, render_mode: str | None = None) -> gym.Env:
    """The gymnasium env of ``env`` (name, reward mode, image size, action room)."""
    return gym.make(
        ENV_IDS[env.name],
        reward_mode=env.reward,
        image_size=tuple(env.image_size),
        render_mode=render_mode,
        action_room=env.action_room,
    )
