"""analysis/phi_ceiling.py: best-action labels reach the targets; the fit tells φs apart."""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType

import numpy as np
import torch

from icac.services.config import build_config


def test_the_fitted_actor_reaches_with_the_oracle_phi_and_not_with_a_blind_one(
    load_analysis: Callable[[str], ModuleType],
) -> None:
    ceiling = load_analysis("phi_ceiling")
    cfg = build_config(preset_name="quick", env="reach", reward="sparse", algo="cacla", seed=0)
    frames = ceiling.TargetFrames(cfg.env, fit=300, fresh=40, seed=3)
    labels = frames.best_actions
    assert frames.success(labels[:40], "fit") == 1.0  # every IK label hits in one step

    oracle_phi = load_analysis("oracle_phi").oracle_features(cfg.agent.cae, cfg.obs_shape)

    def blind_phi(obs: np.ndarray) -> np.ndarray:
        return np.zeros((len(obs), cfg.agent.cae.phi_dim), dtype=np.float32)

    for name, phi_of, low, high in [
        ("oracle", oracle_phi, 0.9, 1.0),
        ("blind", blind_phi, 0.0, 0.4),
    ]:
        actor = ceiling.fit_actor(phi_of(frames.fit_obs), labels, hidden=20, seed=0)
        with torch.no_grad():
            actions = actor(torch.from_numpy(phi_of(frames.test_obs))).numpy()
        assert low <= frames.success(actions, "test") <= high, name
