"""AgentConfig: paper defaults, JSON round trip, strictness; presets; an older run config."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from pydantic import ValidationError

from icac.agent.config import AgentConfig
from icac.agent.presets import ENV_PRESETS, image_hw, preset
from icac.services.config import build_config, load_run_config


def test_paper_defaults() -> None:
    cfg = AgentConfig()
    assert (cfg.optim.lr_critic, cfg.optim.lr_actor, cfg.optim.batch_size) == (1e-3, 1e-4, 64)
    assert (cfg.optim.gamma, cfg.optim.tau, cfg.replay.capacity) == (0.99, 1e-3, 100_000)
    assert (cfg.replay.alpha, cfg.replay.beta0, cfg.itm.e_max) == (0.6, 0.4, 6.0)
    assert (cfg.intrinsic.decay_D, cfg.exploration.sigma_deg, cfg.cae.phi_dim) == (0.1, 20.0, 16)
    assert len(cfg.cae.encoder_filters) + len(cfg.cae.decoder_filters) + 1 == 7


@pytest.mark.parametrize("name", ["paper", "quick", "tiny"])
@pytest.mark.parametrize("env", sorted(ENV_PRESETS))
def test_json_round_trip(name: str, env: str) -> None:
    cfg = preset(name, env)
    text = json.dumps(cfg.model_dump(mode="json"))
    back = AgentConfig.model_validate(json.loads(text))
    assert back == cfg
    assert isinstance(back.cae.encoder_filters, tuple)
    assert AgentConfig.model_validate_json(cfg.model_dump_json()) == cfg


def test_unknown_keys_and_bad_values_are_rejected() -> None:
    with pytest.raises(ValidationError, match="extra"):
        AgentConfig.model_validate({"optim": {"lr": 0.1}})
    with pytest.raises(ValidationError):
        AgentConfig.model_validate({"optim": {"gamma": 1.5}})
    cfg = AgentConfig()
    with pytest.raises(ValidationError):
        cfg.algo = "ppo"


def test_presets_follow_the_paper_where_they_should() -> None:
    paper = preset("paper", "reach")  # Sec. 3.1 exactly; one update per episode (Sec. 3.2.1)
    assert paper == AgentConfig()
    assert (paper.rate.updates_per_transition, paper.rate.updates_per_episode) == (0.0, 1.0)
    assert preset("paper", "grasp").rate.updates_per_transition == 1.0
    assert image_hw("paper", "reach") == (84, 84) and image_hw("paper", "grasp") == (32, 64)
    quick = preset("quick", "reach")
    assert image_hw("quick", "reach") == (48, 48)
    assert quick.optim == AgentConfig().optim and quick.replay == AgentConfig().replay
    assert quick.cae.recon_weight == AgentConfig().cae.recon_weight == 1000.0  # ours (docs)
    assert preset("tiny", "dot").cae.recon_weight == 1.0
    with pytest.raises(ValueError, match="unknown env"):
        preset("paper", "pong")


def test_a_run_config_from_before_sync_resumes_free_running(tmp_path: Path) -> None:
    cfg = build_config(preset_name="tiny", env="dot", reward="dense", algo="icac", seed=0)
    assert cfg.transport.sync  # the default since 18 December 2026
    old = json.loads(cfg.to_json())
    del old["transport"]["sync"]  # as config.json was written before the field existed
    (tmp_path / "config.json").write_text(json.dumps(old))
    assert not load_run_config(tmp_path).transport.sync
    override = tmp_path / "window.json"  # a --config file merges over a full config: default
    override.write_text(json.dumps({"transport": {"window": 4}}))
    built = build_config(
        preset_name="tiny", env="dot", reward="dense", algo="icac", seed=0, config_file=override
    )
    assert built.transport.sync and built.transport.window == 4
