"""Named configs: `paper` (Sec. 3.1 exactly), `quick` (same algorithm, CPU-sized), `tiny` (Dot).

Every preset runs fp32: bf16 autocast (precision "bf16" or "auto") is faster where the hardware
computes it natively, but on sparse reach in process it tested 2.1 lower on eight of eight
paired seeds (docs/results.md, the twenty-fifth look), so it is a choice, not a default.

The env-specific numbers (image size per preset, training ratio) live in one table.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from icac.agent.config import AgentConfig, RateLimiterConfig

PresetName = Literal["paper", "quick", "tiny"]


@dataclass(frozen=True)
class EnvPreset:
    """Per-env numbers: image (H, W) for each preset and the training ratio (updates owed per
    stored transition and per stored episode)."""

    image_hw: dict[str, tuple[int, int]]
    updates_per_transition: float
    updates_per_episode: float = 0.0


ENV_PRESETS: dict[str, EnvPreset] = {
    # Sec. 3.2.1: 84×84, "training was done at the end of each episode": one update per
    # episode, however early a success ended it.
    "reach": EnvPreset({"paper": (84, 84), "quick": (48, 48), "tiny": (24, 24)}, 0.0, 1.0),
    # Sec. 3.2.2: 32×64; Alg. 1 trains once per step (1.0).
    "grasp": EnvPreset({"paper": (32, 64), "quick": (32, 64), "tiny": (16, 32)}, 1.0),
    # The Dot test env draws a 12×12 canvas; one update per step.
    "dot": EnvPreset({"paper": (12, 12), "quick": (12, 12), "tiny": (12, 12)}, 1.0),
}


def image_hw(name: PresetName, env: str) -> tuple[int, int]:
    """Image (H, W) the env renders for this preset."""
    return _env(env).image_hw[name]


def preset(name: PresetName, env: str) -> AgentConfig:
    """The AgentConfig of preset `name` for `env` ("reach", "grasp" or "dot")."""
    spec = _env(env)
    cfg = AgentConfig()
    cfg.rate = RateLimiterConfig(
        updates_per_transition=spec.updates_per_transition,
        updates_per_episode=spec.updates_per_episode,
    )
    if name == "paper":
        return cfg
    if name == "quick":
        # Same layers and hyperparameters, fewer filters.
        cfg.cae.encoder_filters = (16, 32, 8)
        cfg.cae.decoder_filters = (32, 16, 16)
        cfg.ddpg.conv_filters = (16, 16, 16)
        return cfg
    if name == "tiny":
        # A few thousand updates on 16×16 images must learn within a minute.
        cfg.cae.encoder_filters = (8, 8, 4)
        cfg.cae.decoder_filters = (8, 8, 8)
        cfg.ddpg.conv_filters = (8, 8, 8)
        cfg.optim.batch_size = 32
        cfg.cae.recon_weight = 1.0  # the Dot tests were tuned with the plain mean
        cfg.optim.gamma = 0.0  # Dot is a contextual bandit: r_t depends on a_t alone (see docs)
        cfg.optim.tau = 0.01
        cfg.optim.lr_actor = 5e-3
        cfg.replay.capacity = 20_000
        cfg.replay.beta_anneal_updates = 5_000
        cfg.rate.min_size = 128
        return cfg
    raise ValueError(f"unknown preset {name!r}; choose paper, quick or tiny")


def _env(env: str) -> EnvPreset:
    if env not in ENV_PRESETS:
        raise ValueError(f"unknown env {env!r}; choose one of {sorted(ENV_PRESETS)}")
    return ENV_PRESETS[env]
