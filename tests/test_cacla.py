"""The Deep CACLA / ICAC update: target, PER-weighted critic loss, δ>0-only actor step, targets."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
import torch

from icac.agent.cacla import CaclaLearner
from icac.agent.config import AgentConfig
from icac.agent.replay import Batch

OBS = (8, 8, 3)
A = 2


def tiny_cfg(**kw: object) -> AgentConfig:
    cfg = AgentConfig(algo="cacla", **kw)
    cfg.cae.encoder_filters, cfg.cae.decoder_filters = (4, 4, 2), (4, 4, 4)
    return cfg


def make_batch(n: int = 6, seed: int = 0) -> Batch:
    rng = np.random.default_rng(seed)
    return Batch(
        indices=np.arange(n),
        weights=np.ones(n, dtype=np.float32),
        obs=rng.integers(0, 256, (n, *OBS), dtype=np.uint8),
        actions=rng.uniform(-1, 1, (n, A)).astype(np.float32),
        rewards=rng.normal(size=n).astype(np.float32),
        next_obs=rng.integers(0, 256, (n, *OBS), dtype=np.uint8),
        dones=np.zeros(n, dtype=np.float32),
    )


def params(module: torch.nn.Module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def same(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


def test_td_target_bootstraps_from_target_nets_and_stops_at_done() -> None:
    torch.manual_seed(0)
    learner = CaclaLearner(tiny_cfg(), OBS, A)
    b = make_batch(4)
    next_x = learner.images(b.next_obs)
    with torch.no_grad():
        v_next = learner.target_value(learner.target_encoder(next_x))
    r = torch.tensor([1.0, -2.0, 0.5, 3.0])
    dones = torch.tensor([0.0, 1.0, 0.0, 1.0])
    y = learner.td_target(r, next_x, dones)
    expected = r + 0.99 * torch.tensor([1.0, 0.0, 1.0, 0.0]) * v_next
    assert torch.allclose(y, expected)
    assert y[1] == -2.0 and y[3] == 3.0  # terminal: y = r exactly


def test_per_weights_multiply_the_critic_loss() -> None:
    """A one-hot weight vector gives the gradient of that sample alone, divided by B."""
    torch.manual_seed(0)
    base = CaclaLearner(tiny_cfg(), OBS, A)
    base.cfg.cae.output_bias = "default"  # the same decoder for both batches
    b = make_batch(4)
    x, y = base.images(b.obs), torch.tensor([0.3, -0.7, 1.1, 2.0])
    full, single = copy.deepcopy(base), copy.deepcopy(base)
    full.critic_step(x, y, torch.tensor([0.0, 0.0, 2.0, 0.0]))
    single.critic_step(x[2:3], y[2:3], torch.tensor([1.0]))
    for p_full, p_single in zip(full.value.parameters(), single.value.parameters(), strict=True):
        assert torch.allclose(p_full.grad, p_single.grad * 2.0 / 4.0, atol=1e-6)
    for p_full, p_single in zip(
        full.encoder.parameters(), single.encoder.parameters(), strict=True
    ):
        assert torch.allclose(p_full.grad, p_single.grad * 2.0 / 4.0, atol=1e-6)


def test_critic_step_returns_td_before_the_step() -> None:
    torch.manual_seed(0)
    learner = CaclaLearner(tiny_cfg(), OBS, A)
    b = make_batch(5)
    x, y = learner.images(b.obs), torch.randn(5)
    with torch.no_grad():
        v_before = learner.value(learner.encoder(x))
    _, td, terms = learner.critic_step(x, y, torch.ones(5))
    assert torch.allclose(td, y - v_before, atol=1e-6)
    assert terms["loss_v"] == pytest.approx((y - v_before).pow(2).mean().item(), rel=1e-5)
    with torch.no_grad():
        assert not torch.equal(learner.value(learner.encoder(x)), v_before)


def test_actor_step_uses_only_positive_td_samples_and_never_the_encoder() -> None:
    torch.manual_seed(0)
    base = CaclaLearner(tiny_cfg(), OBS, A)
    b = make_batch(6)
    phi = torch.rand(6, 16)
    actions = torch.from_numpy(b.actions)
    td = torch.tensor([0.5, -1.0, 0.0, 2.0, -0.1, 0.3])
    chosen = torch.tensor([0, 3, 5])
    enc_before = params(base.encoder)
    mixed, alone = copy.deepcopy(base), copy.deepcopy(base)
    mixed.actor_step(phi, actions, td)
    alone.actor_step(phi[chosen], actions[chosen], torch.ones(3))
    for p_mixed, p_alone in zip(mixed.actor.parameters(), alone.actor.parameters(), strict=True):
        assert torch.equal(p_mixed.grad, p_alone.grad)
        assert torch.equal(p_mixed, p_alone)
    assert same(params(mixed.encoder), enc_before)
    assert all(p.grad is None for p in mixed.encoder.parameters())


def test_actor_step_is_skipped_without_positive_td() -> None:
    torch.manual_seed(0)
    learner = CaclaLearner(tiny_cfg(), OBS, A)
    before = params(learner.actor)
    loss = learner.actor_step(torch.rand(3, 16), torch.zeros(3, A), torch.tensor([0.0, -1.0, -2.0]))
    assert loss == 0.0 and same(params(learner.actor), before)


def test_cacla_var_weighs_each_positive_sample_by_delta_over_its_running_sd() -> None:
    torch.manual_seed(0)
    cfg = tiny_cfg()
    cfg.optim.actor_rule, cfg.optim.td_var_rate = "cacla_var", 0.25
    learner = CaclaLearner(cfg, OBS, A)
    phi, actions = torch.rand(4, 16), torch.rand(4, A) * 2 - 1
    td = torch.tensor([2.0, 0.5, -1.0, 4.0])  # var_δ = mean δ² = 5.3125, √ ≈ 2.30
    with torch.no_grad():
        miss = (actions - learner.actor(phi)).pow(2).sum(1)
    loss = learner.actor_step(phi, actions, td)
    assert loss == pytest.approx(((1 * miss[0] + 1 * miss[1] + 2 * miss[3]) / 3).item(), rel=1e-5)
    assert learner.td_var.item() == pytest.approx(5.3125)
    learner.actor_step(phi, actions, torch.full((4,), -2.0))  # no step, but var_δ moves
    assert learner.td_var.item() == pytest.approx(0.75 * 5.3125 + 0.25 * 4.0)
    restored = CaclaLearner(cfg, OBS, A)
    restored.load_state_dict(learner.state_dict())  # var_δ is resumed, not restarted
    assert restored.td_var.item() == pytest.approx(learner.td_var.item())
    plain = CaclaLearner(tiny_cfg(), OBS, A)
    assert torch.equal(plain.actor_weights(td), torch.ones(4)) and plain.td_var is None


def test_extrinsic_actor_delta_takes_the_annealed_r_int_out_of_the_actor_test() -> None:
    """Samples whose δ > 0 only through their r_int term move the actor with "total" only."""
    torch.manual_seed(0)
    batch = make_batch(6)
    total, extrinsic = CaclaLearner(tiny_cfg(), OBS, A), CaclaLearner(tiny_cfg(), OBS, A)
    extrinsic.cfg.optim.actor_delta = "extrinsic"
    extrinsic.load_state_dict(total.state_dict())
    td = torch.tensor([0.5, -1.0, 2.0, 0.1, -0.2, 0.3])
    bonused = dataclasses.replace(batch, bonuses=np.array([1.0, 0, 1.5, 0.1, 0, 0.3], np.float32))
    assert torch.allclose(
        extrinsic.actor_td(td, bonused), torch.tensor([-0.5, -1, 0.5, 0, -0.2, 0])
    )
    assert torch.equal(total.actor_td(td, bonused), td)  # the paper's δ
    assert torch.equal(extrinsic.actor_td(td, batch), td)  # no bonuses (DDPG's, old batches)
    bonused = dataclasses.replace(
        batch, rewards=np.full(6, 50.0, np.float32), bonuses=np.full(6, 100.0, np.float32)
    )  # r = r_ext + bonus with r_ext = −50: δ ≈ 50 with the bonus, ≈ −50 without (V ≈ 0)
    before = params(total.actor)
    total.update(bonused)
    assert not same(params(total.actor), before)  # its r_int made every δ positive
    extrinsic.update(bonused)
    assert same(params(extrinsic.actor), before)  # without it no δ is, so no actor step


def test_state_dict_round_trips_every_part_and_rejects_a_missing_one() -> None:
    torch.manual_seed(0)
    learner, fresh = CaclaLearner(tiny_cfg(), OBS, A), CaclaLearner(tiny_cfg(), OBS, A)
    with torch.no_grad():
        learner.actor.net[0].weight.add_(1.0)
    state = learner.state_dict()
    assert state["td_var"] is None  # the plain rule never sets var_δ
    fresh.load_state_dict(state)
    assert same(params(fresh.actor), params(learner.actor)) and fresh.td_var is None
    del state["critic_opt"]
    with pytest.raises(KeyError, match="critic_opt"):
        fresh.load_state_dict(state)


def test_full_update_moves_nets_and_soft_updates_targets() -> None:
    torch.manual_seed(0)
    cfg = tiny_cfg()
    cfg.optim.tau = 0.1
    learner = CaclaLearner(cfg, OBS, A)
    enc0, tgt0 = params(learner.encoder), params(learner.target_encoder)
    dec0, head_tgt0 = params(learner.decoder), params(learner.target_value)
    td, metrics = learner.update(make_batch(6))
    assert td.shape == (6,) and td.dtype == np.float32
    assert {"loss_c", "loss_v", "loss_a", "td_abs_mean", "td_pos_frac"} <= metrics.keys()
    assert metrics["td_pos_frac"] == pytest.approx(float(np.mean(td > 0)))
    assert not same(params(learner.encoder), enc0) and not same(params(learner.decoder), dec0)
    for t_new, t_old, s in zip(
        params(learner.target_encoder), tgt0, learner.encoder.parameters(), strict=True
    ):
        assert torch.allclose(t_new, 0.9 * t_old + 0.1 * s.detach(), atol=1e-7)
    for t_new, t_old, s in zip(
        params(learner.target_value), head_tgt0, learner.value.parameters(), strict=True
    ):
        assert torch.allclose(t_new, 0.9 * t_old + 0.1 * s.detach(), atol=1e-7)


def test_bf16_update_runs_and_returns_fp32_priorities() -> None:
    torch.manual_seed(0)
    learner = CaclaLearner(tiny_cfg(precision="bf16", channels_last=True), OBS, A)
    td, metrics = learner.update(make_batch(4))
    assert td.dtype == np.float32 and np.all(np.isfinite(td))
    assert np.isfinite(metrics["loss_c"])


def test_reconstruct_and_phi_shapes() -> None:
    torch.manual_seed(0)
    learner = CaclaLearner(tiny_cfg(), OBS, A)
    obs = make_batch(3).obs
    recon = learner.reconstruct(obs)
    assert recon.shape == obs.shape and recon.dtype == np.uint8
    assert learner.phi(obs).shape == (3, 16)


def test_recon_weight_scales_only_the_reconstruction_term_of_the_critic_loss() -> None:
    b = make_batch(6)
    grads = {}
    for lam in (1.0, 3.0):
        torch.manual_seed(0)
        learner = CaclaLearner(tiny_cfg(), OBS, A)
        learner.cfg.cae.recon_weight = lam
        x = learner.images(b.obs)
        y = torch.as_tensor(b.rewards)
        learner.critic_step(x, y, torch.as_tensor(b.weights))
        grads[lam] = {
            name: [p.grad.clone() for p in getattr(learner, name).parameters()]
            for name in ("decoder", "value", "encoder")
        }
    for g1, g3 in zip(grads[1.0]["decoder"], grads[3.0]["decoder"], strict=True):
        torch.testing.assert_close(g3, 3.0 * g1)  # the decoder sees λ·L_c only
    for g1, g3 in zip(grads[1.0]["value"], grads[3.0]["value"], strict=True):
        torch.testing.assert_close(g3, g1)  # the value head sees L_v only
    assert not all(
        torch.allclose(g1, g3)
        for g1, g3 in zip(grads[1.0]["encoder"], grads[3.0]["encoder"], strict=True)
    )  # the shared encoder sees both


def test_data_mean_output_bias_is_set_before_the_first_step_only() -> None:
    """cae.output_bias "data_mean": the first update starts the decoder at the batch's mean pixel
    per channel; later updates and "default" leave the bias to Adam (steps of ~lr)."""
    colour = np.array([200, 50, 120], dtype=np.uint8)
    b = make_batch(6)
    b.obs[:] = colour
    lr = AgentConfig().optim.lr_critic
    for mode in ("data_mean", "default"):
        torch.manual_seed(0)
        learner = CaclaLearner(tiny_cfg(), OBS, A)
        learner.cfg.cae.output_bias = mode
        bias = learner.decoder.convs[-1].bias
        before = bias.detach().clone()
        learner.update(b)
        mean = torch.logit(torch.as_tensor(colour / 255.0, dtype=torch.float32))
        expected = mean if mode == "data_mean" else before
        torch.testing.assert_close(bias.detach(), expected, atol=1.5 * lr, rtol=0.0)
        with torch.no_grad():
            bias.zero_()
        learner.update(b)
        assert bias.detach().abs().max().item() <= 1.5 * lr  # not set again


def test_rewarded_start_steps_keep_failed_uniform_actions_out_of_the_actor_step() -> None:
    """With actor_start_steps "rewarded" a start step is an actor target only with r_ext > 0;
    the critic's step is the same either way."""
    torch.manual_seed(0)
    batch = dataclasses.replace(
        make_batch(6),
        rewards=np.array([1.0, 0.5, 0.0, 0.3, 1.2, -0.4], np.float32),
        bonuses=np.array([0.0, 0.5, 0.0, 0.0, 0.2, 0.0], np.float32),  # r_ext 1, 0, 0, .3, 1, −.4
        uniform=np.array([True, True, True, False, True, False]),
    )
    rewarded, paper = CaclaLearner(tiny_cfg(), OBS, A), CaclaLearner(tiny_cfg(), OBS, A)
    rewarded.cfg.optim.actor_start_steps = "rewarded"
    rewarded.load_state_dict(paper.state_dict())
    assert torch.equal(rewarded.actor_eligible(batch), torch.tensor([1, 0, 0, 1, 1, 1]).bool())
    assert paper.actor_eligible(batch) is None  # the paper: every sample with δ > 0
    assert rewarded.actor_eligible(dataclasses.replace(batch, uniform=None)) is None
    phi, actions = torch.rand(6, 16), torch.from_numpy(batch.actions)
    td = torch.tensor([0.5, 2.0, 1.0, -0.3, 0.7, 0.2])
    masked, alone = copy.deepcopy(rewarded), copy.deepcopy(rewarded)
    masked.actor_step(phi, actions, td, rewarded.actor_eligible(batch))
    chosen = torch.tensor([0, 4, 5])  # δ > 0 and eligible
    alone.actor_step(phi[chosen], actions[chosen], td[chosen])
    for p_masked, p_alone in zip(masked.actor.parameters(), alone.actor.parameters(), strict=True):
        assert torch.allclose(p_masked, p_alone)
    before = params(rewarded.actor)
    rewarded.update(dataclasses.replace(batch, uniform=np.ones(6, bool)))
    paper.update(dataclasses.replace(batch, uniform=np.ones(6, bool)))
    assert same(params(rewarded.value), params(paper.value))  # the critic learns from all
    assert not same(params(rewarded.actor), params(paper.actor))
    assert not same(params(rewarded.actor), before)  # rewarded start steps still move it
