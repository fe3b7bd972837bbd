"""Shapes, the one uint8 → float conversion, soft updates and parameter counts beside Table 1."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from icac.agent.config import AgentConfig
from icac.agent.networks import (
    Actor,
    Decoder,
    Encoder,
    ValueHead,
    parameter_counts,
    soft_update,
    to_float_nchw,
)


def test_to_float_nchw_scales_and_transposes() -> None:
    obs = np.zeros((2, 4, 5, 3), dtype=np.uint8)
    obs[1, 2, 3, 0] = 255
    obs[0, 0, 1, 2] = 51
    x = to_float_nchw(obs)
    assert x.shape == (2, 3, 4, 5) and x.dtype == torch.float32
    assert x[1, 0, 2, 3] == 1.0 and x[0, 2, 0, 1] == pytest.approx(0.2)
    assert x.sum().item() == pytest.approx(1.2)
    assert to_float_nchw(obs, channels_last=True).is_contiguous(memory_format=torch.channels_last)


def test_to_float_nchw_rejects_float_input() -> None:
    with pytest.raises(ValueError, match="uint8"):
        to_float_nchw(np.zeros((1, 4, 4, 3), dtype=np.float32))


def test_cae_heads_shapes_and_ranges() -> None:
    cfg = AgentConfig()
    cfg.cae.encoder_filters, cfg.cae.decoder_filters = (4, 4, 2), (4, 4, 4)
    obs_shape = (10, 14, 3)
    enc, dec = Encoder(cfg.cae, obs_shape), Decoder(cfg.cae, obs_shape)
    x = to_float_nchw(np.random.default_rng(0).integers(0, 256, (5, *obs_shape), dtype=np.uint8))
    phi = enc(x)
    assert phi.shape == (5, 16) and (phi >= 0).all()  # dense 16 ReLU
    recon = dec(phi)
    assert recon.shape == x.shape and (recon > 0).all() and (recon < 1).all()  # sigmoid output
    assert ValueHead(16, 20)(phi).shape == (5,)
    a = Actor(16, 20, 3)(phi)
    assert a.shape == (5, 3) and (a.abs() < 1).all()
    assert sum(isinstance(m, torch.nn.Conv2d) for m in [*enc.modules(), *dec.modules()]) == 7


def test_phi_negative_slope_keeps_a_gradient_below_zero_and_zero_is_relu() -> None:
    cfg = AgentConfig()
    cfg.cae.encoder_filters = (2, 2, 2)
    obs_shape = (6, 6, 3)
    x = to_float_nchw(np.random.default_rng(1).integers(0, 256, (4, *obs_shape), dtype=np.uint8))
    relu = Encoder(cfg.cae, obs_shape)
    with torch.no_grad():  # every φ unit below zero on every image
        relu.dense.bias.fill_(-100.0)
    cfg.cae.phi_negative_slope = 0.01
    leaky = Encoder(cfg.cae, obs_shape)
    leaky.load_state_dict(relu.state_dict())
    pre = relu.dense(relu.convs(x).flatten(1))
    assert torch.equal(relu(x), torch.zeros_like(pre))
    assert torch.allclose(leaky(x), 0.01 * pre)
    leaky(x).sum().backward(), relu(x).sum().backward()
    assert relu.dense.bias.grad.abs().max() == 0.0  # a dead ReLU unit learns nothing
    assert torch.allclose(leaky.dense.bias.grad, torch.full((16,), 0.04))  # 4 images · 0.01


def test_soft_update_arithmetic() -> None:
    target, source = torch.nn.Linear(2, 1), torch.nn.Linear(2, 1)
    with torch.no_grad():
        target.weight.fill_(1.0), target.bias.fill_(-2.0)
        source.weight.fill_(3.0), source.bias.fill_(2.0)
    soft_update(target, source, 0.25)
    assert torch.equal(target.weight, torch.full((1, 2), 1.5))  # 0.25·3 + 0.75·1
    assert torch.equal(target.bias, torch.full((1,), -1.0))  # 0.25·2 + 0.75·(−2)
    assert torch.equal(source.weight, torch.full((1, 2), 3.0))


def test_parameter_counts_beside_table_1() -> None:
    counts = parameter_counts(AgentConfig(), (84, 84, 3), 3)
    print(counts)
    assert counts["actor"] == 403  # Table 1: 403, exactly
    # encoder (32, 64, 8) convs + dense 16, value head 20 → 1; Table 1: 935,716 (Fig. 1 lost)
    assert counts["encoder"] == 896 + 18_496 + 4_616 + (84 * 84 * 8 * 16 + 16)
    assert counts["value_head"] == 16 * 20 + 20 + 21
    assert counts["critic"] == 927_553
    assert abs(counts["critic"] - 935_716) / 935_716 < 0.01
    # DDPG, three 4×4 valid convs of 32 at 84×84 (75×75×32 into FC 200); Table 1: 36,077,399/585
    assert counts["ddpg_actor"] == 36_075_403
    assert counts["ddpg_critic"] == 36_075_601
