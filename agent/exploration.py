"""Gaussian exploration around the actor output, σ in joint degrees (Sec. 3.1, Alg. 1 line 7),
and the optional uniform actions: start steps before it, ε-uniform steps beside it."""

from __future__ import annotations

import numpy as np

from icac.agent.config import ExplorationConfig


def sigma_in_action_units(sigma_deg: float, action_scale_deg: np.ndarray) -> np.ndarray:
    """σ in degrees → σ per action dimension; `action_scale_deg[i]` is the degrees of one unit."""
    scale = np.asarray(action_scale_deg, dtype=np.float64)
    if scale.ndim != 1 or not np.all(scale > 0):
        raise ValueError(f"action_scale_deg must be a 1-D array of positive degrees, got {scale}")
    return (sigma_deg / scale).astype(np.float32)


def annealed_sigma_deg(cfg: ExplorationConfig, updates: int) -> float:
    """σ (degrees) for a policy trained by `updates` learner updates: sigma_deg, or a linear
    anneal from sigma_start_deg to sigma_deg over the first sigma_anneal_updates."""
    if cfg.sigma_start_deg is None:
        return cfg.sigma_deg
    left = max(0.0, 1.0 - max(updates, 0) / cfg.sigma_anneal_updates)
    return cfg.sigma_deg + (cfg.sigma_start_deg - cfg.sigma_deg) * left


def in_start_steps(cfg: ExplorationConfig, updates: int) -> bool:
    """Whether a policy trained by `updates` learner updates explores only uniformly (the start
    steps, `uniform_updates`); the learner marks such an episode's transitions by it."""
    return max(updates, 0) < cfg.uniform_updates


def explores_uniformly(cfg: ExplorationConfig, updates: int, rng: np.random.Generator) -> bool:
    """Whether this exploring step of a policy trained by `updates` learner updates is uniform:
    always during the start steps, else with probability uniform_prob (rng drawn only then)."""
    if in_start_steps(cfg, updates):
        return True
    return cfg.uniform_prob > 0.0 and bool(rng.random() < cfg.uniform_prob)


def uniform_action(action_dim: int, rng: np.random.Generator) -> np.ndarray:
    """a ~ U([−1, 1]^|A|): TD3's start steps, the whole joint range with equal weight."""
    return rng.uniform(-1.0, 1.0, size=action_dim).astype(np.float32)


def gaussian_action(mean: np.ndarray, sigma: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """a ~ N(mean, σ²), clipped to the joint range [−1, 1]."""
    noise = rng.standard_normal(np.shape(mean)) * sigma
    return np.clip(mean + noise, -1.0, 1.0).astype(np.float32)
