"""analysis/oracle_phi.py: the oracle encoder reads the reach target's position from the image."""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType

import numpy as np
import torch

from icac.agent.networks import to_float_nchw
from icac.services.config import build_config
from icac.sim_workers.make import make_env


def test_oracle_phi_is_a_linear_image_of_the_target_position(
    load_analysis: Callable[[str], ModuleType],
) -> None:
    cfg = build_config(preset_name="quick", env="reach", reward="sparse", algo="cacla", seed=0)
    encoder = load_analysis("oracle_phi").OracleEncoder(cfg.agent.cae, cfg.obs_shape)
    env = make_env(cfg.env)
    rng = np.random.default_rng(0)
    frames, targets = [], []
    for i in range(40):
        env.reset(seed=i)
        obs, _, _, _, info = env.step(rng.uniform(-1, 1, size=3).astype(np.float32))
        frames.append(obs)
        targets.append(info["target"])
    env.close()
    with torch.no_grad():
        phi = encoder(to_float_nchw(np.stack(frames), False)).numpy()
    assert phi.shape == (40, cfg.agent.cae.phi_dim) and not phi[:, 2:].any()
    x = np.hstack([phi[:, :2], np.ones((40, 1))])
    fit, *_ = np.linalg.lstsq(x, np.stack(targets), rcond=None)
    residual = np.stack(targets) - x @ fit
    miss = np.linalg.norm(residual, axis=1)  # metres; the arm above can hide part of the target
    assert np.median(miss) < 0.003 and miss.max() < 0.02, miss
