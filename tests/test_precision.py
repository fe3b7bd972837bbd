"""Precision "auto" on the CPU: bf16 only where it computes bf16 natively; into config.json.
Every preset runs fp32.

The same rule on cuda is in test_device.py.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
import torch

from icac.agent.config import AgentConfig
from icac.agent.networks import autocast, resolve_precision
from icac.agent.presets import preset
from icac.services.config import build_config


def _cpu(monkeypatch: pytest.MonkeyPatch, *, amx: bool, avx512_bf16: bool) -> None:
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)  # device "auto" → the CPU
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: amx)
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: avx512_bf16)


@pytest.mark.parametrize(
    ("amx", "avx512_bf16", "expected"),
    [(False, False, "fp32"), (True, False, "bf16"), (False, True, "bf16"), (True, True, "bf16")],
)
def test_auto_follows_the_cpu(
    monkeypatch: pytest.MonkeyPatch, amx: bool, avx512_bf16: bool, expected: str
) -> None:
    _cpu(monkeypatch, amx=amx, avx512_bf16=avx512_bf16)
    assert resolve_precision("auto") == expected
    with autocast(AgentConfig(precision="auto"), torch.device("cpu")):
        y = torch.nn.Linear(4, 4)(torch.ones(2, 4))
    assert y.dtype == (torch.bfloat16 if expected == "bf16" else torch.float32)


@pytest.mark.parametrize("amx", [False, True])
def test_explicit_choices_are_kept(monkeypatch: pytest.MonkeyPatch, amx: bool) -> None:
    _cpu(monkeypatch, amx=amx, avx512_bf16=amx)
    assert resolve_precision("fp32") == "fp32"
    assert resolve_precision("bf16") == "bf16"
    with autocast(AgentConfig(precision="fp32"), torch.device("cpu")):
        assert torch.nn.Linear(4, 4)(torch.ones(2, 4)).dtype == torch.float32


@pytest.mark.parametrize("name", ["paper", "quick", "tiny"])
def test_every_preset_is_fp32_even_where_bf16_is_native(
    monkeypatch: pytest.MonkeyPatch, name: str
) -> None:
    """bf16 tested 2.1 lower on sparse reach in process (docs/results.md, the twenty-fifth look)."""
    _cpu(monkeypatch, amx=True, avx512_bf16=True)
    env = "dot" if name == "tiny" else "reach"
    assert preset(name, env).precision == "fp32"
    cfg = build_config(preset_name=name, env=env, reward="dense", algo="icac", seed=0)
    assert cfg.agent.precision == "fp32"


@pytest.mark.parametrize(("amx", "expected"), [(False, "fp32"), (True, "bf16")])
def test_build_config_records_the_resolved_precision(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, amx: bool, expected: str
) -> None:
    _cpu(monkeypatch, amx=amx, avx512_bf16=False)
    overrides = tmp_path / "auto.json"
    overrides.write_text(json.dumps({"agent": {"precision": "auto"}}))
    cfg = build_config(
        preset_name="quick",
        env="reach",
        reward="dense",
        algo="icac",
        seed=0,
        config_file=overrides,
    )
    assert cfg.agent.precision == expected
    assert f'"precision": "{expected}"' in cfg.to_json()


def test_bf16_runs_the_cae_while_the_value_and_actor_heads_stay_fp32() -> None:
    """Under bf16 autocast V would step by 1/16 near 8 and δ's sign would be rounding; the heads
    (V, V', the actor) run in fp32 on the CAE's φ, so δ and the actor's loss are fp32-exact."""
    from icac.agent.cacla import CaclaLearner

    torch.manual_seed(0)
    cfg = AgentConfig(algo="cacla", precision="bf16", device="cpu")
    cfg.cae.encoder_filters, cfg.cae.decoder_filters = (4, 4, 2), (4, 4, 4)
    learner = CaclaLearner(cfg, (8, 8, 3), 2)
    for head in (learner.value, learner.target_value):
        with torch.no_grad():
            head.net[-1].bias.fill_(8.0)  # V ≈ 8, where bf16's spacing is 0.0625
    phi_dtypes: list[torch.dtype] = []
    learner.encoder.register_forward_hook(lambda _m, _i, out: phi_dtypes.append(out.dtype))
    x = torch.rand(6, 3, 8, 8)
    value, target_value = copy.deepcopy(learner.value), copy.deepcopy(learner.target_value)

    y = learner.td_target(torch.zeros(6), x, torch.zeros(6))
    with torch.no_grad(), autocast(cfg, torch.device("cpu")):
        phi_next = learner.target_encoder(x)
    torch.testing.assert_close(y, 0.99 * target_value(phi_next.float()), rtol=0, atol=1e-6)
    phi, td, _ = learner.critic_step(x, torch.full((6,), 8.03), torch.ones(6))
    assert phi_dtypes == [torch.bfloat16]  # the encoder did run in bf16
    assert phi.dtype == td.dtype == torch.float32
    with torch.no_grad():
        torch.testing.assert_close(td, 8.03 - value(phi), rtol=0, atol=1e-6)

    actions = torch.rand(6, 2) * 2 - 1
    actor = copy.deepcopy(learner.actor)
    loss = learner.actor_step(phi, actions, torch.ones(6))  # every δ > 0, weights 1 (cacla)
    with torch.no_grad():
        expected = (actions - actor(phi)).pow(2).sum(1).mean().item()
    assert loss == pytest.approx(expected, rel=1e-6)
