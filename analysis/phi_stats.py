"""φ diagnostics for reach: probe frames, linear-probe R², active units."""

from __future__ import annotations

import numpy as np

from icac.services.config import EnvConfig
from icac.sim_workers.make import make_env

RIDGE = 1e-3


def probe_frames(
    env_cfg: EnvConfig, n: int, seed: int, target_radius: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n frames, each one random action after a reset: images, target xy, gripper xy.

    `target_radius` (m) redraws the reach target at another size (the env's own otherwise).
    """
    env = make_env(env_cfg).unwrapped
    if target_radius is not None:
        env.model.geom_size[env.model.geom("target").id, 0] = target_radius
    rng = np.random.default_rng(seed)
    obs, targets, grippers = [], [], []
    for _ in range(n):
        env.reset(seed=int(rng.integers(2**31)))
        o, *_ = env.step(rng.uniform(-1, 1, size=env.action_space.shape))
        obs.append(o)
        targets.append(env.data.mocap_pos[0, :2].copy())
        grippers.append(env.data.site_xpos[env.model.site("gripper_centre").id, :2].copy())
    env.close()
    return np.stack(obs), np.stack(targets), np.stack(grippers)


def probe_r2(phi: np.ndarray, y: np.ndarray, train_fraction: float = 0.75) -> float:
    """Held-out R² of a ridge regression φ → y fitted on the first `train_fraction` rows."""
    x = np.hstack([phi, np.ones((len(phi), 1))])
    train = np.arange(len(x)) < int(train_fraction * len(x))
    xt, yt = x[train], y[train]
    w = np.linalg.solve(xt.T @ xt + RIDGE * np.eye(x.shape[1]), xt.T @ yt)
    resid = y[~train] - x[~train] @ w
    total = y[~train] - y[~train].mean(axis=0)
    return float(1.0 - (resid**2).sum() / (total**2).sum())


def active_units(phi: np.ndarray) -> int:
    """φ units above zero on some frame, varying over them (a dead ReLU is 0 on all of them; a
    leaky unit below zero on all of them is counted out too, though its gradient lives)."""
    return int(((phi > 0).any(axis=0) & (phi.std(axis=0) > 1e-6)).sum())
