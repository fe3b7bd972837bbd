"""Precision "auto" on the CPU: bf16 only where it computes bf16 natively; into config.json.

The same rule on cuda is in test_device.py.
"""

from __future__ import annotations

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


def test_quick_and_paper_are_auto_tiny_is_fp32() -> None:
    assert preset("quick", "reach").precision == "auto"
    assert preset("paper", "reach").precision == "auto"  # bf16 where native: 5x (benchmarks.md)
    assert preset("tiny", "dot").precision == "fp32"  # the learning tests' exact numerics


@pytest.mark.parametrize(("amx", "expected"), [(False, "fp32"), (True, "bf16")])
def test_build_config_records_the_resolved_precision(
    monkeypatch: pytest.MonkeyPatch, amx: bool, expected: str
) -> None:
    _cpu(monkeypatch, amx=amx, avx512_bf16=False)
    cfg = build_config(preset_name="quick", env="reach", reward="dense", algo="icac", seed=0)
    assert cfg.agent.precision == expected
    assert f'"precision": "{expected}"' in cfg.to_json()
    paper = build_config(preset_name="paper", env="reach", reward="dense", algo="icac", seed=0)
    assert paper.agent.precision == expected
    tiny = build_config(preset_name="tiny", env="dot", reward="dense", algo="icac", seed=0)
    assert tiny.agent.precision == "fp32"
