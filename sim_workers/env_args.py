"""Checks and the action mapping shared by every env's constructor."""

from __future__ import annotations

from typing import Any

import numpy as np

REWARD_MODES = ("dense", "sparse")


def check_modes(reward_mode: str, render_mode: str | None, metadata: dict[str, Any]) -> None:
    """Raise ValueError naming the allowed values for a bad reward or render mode."""
    if reward_mode not in REWARD_MODES:
        raise ValueError(f"reward_mode must be 'dense' or 'sparse', got {reward_mode!r}")
    allowed = (None, *metadata["render_modes"])
    if render_mode not in allowed:
        raise ValueError(f"render_mode must be one of {allowed}, got {render_mode!r}")


def action_gain(action_room: float) -> float:
    """1 + ``action_room``: joint commands per action unit, as fractions of the joint limit."""
    if not 0.0 <= action_room <= 1.0:
        raise ValueError(f"action_room must be in [0, 1], got {action_room}")
    return 1.0 + action_room


def command_fraction(action: np.ndarray, gain: float) -> np.ndarray:
    """The joint commands as fractions of the limits: clip(gain·clip(a, −1, 1), −1, 1).

    With gain 1 (no action room) this is the action itself, clipped to the box."""
    action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    return np.clip(gain * action, -1.0, 1.0)
