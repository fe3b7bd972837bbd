"""Mirror augmentation of a sampled minibatch (`augment`, a variant; off by default).

A task symmetric under a mirror of the scene gives, for every transition (s, a, r, s'), a second
valid one: both frames mirrored, the action's components that turn with the mirror negated, the
same reward. Learning from both lets a success on one side of the workspace teach the other.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from icac.agent.config import AugmentConfig
from icac.agent.replay import Batch

_IMAGE_AXIS = {"rows": 1, "cols": 2}  # of an NHWC batch


def check_action_signs(cfg: AugmentConfig, action_dim: int) -> None:
    """Raise ValueError unless mirror_action_signs has one sign per action component."""
    if cfg.mirror_prob > 0.0 and len(cfg.mirror_action_signs) != action_dim:
        raise ValueError(
            f"augment.mirror_action_signs has {len(cfg.mirror_action_signs)} signs but the "
            f"action has {action_dim} components; give one sign (1 or -1) per component"
        )


def mirror_batch(batch: Batch, cfg: AugmentConfig, updates: int, rng: np.random.Generator) -> Batch:
    """`batch` with each transition mirrored with probability mirror_prob once `updates` (the
    learner's so far) reaches mirror_from_updates; rng is drawn only then. Indices and weights
    stay, so priorities go to the stored transitions."""
    if cfg.mirror_prob == 0.0 or updates < cfg.mirror_from_updates:
        return batch
    flip = rng.random(len(batch.indices)) < cfg.mirror_prob
    if not flip.any():
        return batch
    axis = _IMAGE_AXIS[cfg.mirror_axis]
    obs, next_obs, actions = batch.obs.copy(), batch.next_obs.copy(), batch.actions.copy()
    obs[flip] = np.flip(batch.obs[flip], axis=axis)
    next_obs[flip] = np.flip(batch.next_obs[flip], axis=axis)
    actions[flip] *= np.asarray(cfg.mirror_action_signs, dtype=actions.dtype)
    return dataclasses.replace(batch, obs=obs, next_obs=next_obs, actions=actions)
