"""Learner core, actor core, episodes, exploration and policy snapshots."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from icac.agent.actor_core import ActorCore
from icac.agent.config import AgentConfig
from icac.agent.episode import Episode
from icac.agent.exploration import (
    annealed_sigma_deg,
    explores_uniformly,
    gaussian_action,
    sigma_in_action_units,
)
from icac.agent.learner_core import LearnerCore
from icac.agent.loop import rollout
from icac.agent.policy import PolicyMismatch
from icac.agent.presets import preset
from icac.sim_workers.dot import DotEnv

OBS = (12, 12, 3)
A = 2
SCALE = np.array([90.0, 45.0])


def cfg_for(algo: str, seed: int = 0) -> AgentConfig:
    cfg = preset("tiny", "dot")
    cfg.algo, cfg.seed = algo, seed
    cfg.cae.encoder_filters, cfg.cae.decoder_filters = (4, 4, 2), (4, 4, 4)
    cfg.ddpg.conv_filters, cfg.ddpg.fc_hidden = (4, 4, 4), 16
    cfg.optim.batch_size, cfg.rate.min_size = 8, 8
    return cfg


def episode(seed: int, steps: int = 5, terminated: bool = False) -> Episode:
    rng = np.random.default_rng(seed)
    return Episode(
        obs=rng.integers(0, 256, (steps + 1, *OBS), dtype=np.uint8),
        actions=rng.uniform(-1, 1, (steps, A)).astype(np.float32),
        rewards=rng.normal(size=steps).astype(np.float32),
        terminated=terminated,
        success=terminated,
    )


def test_episode_validate_names_the_bad_field() -> None:
    ep = episode(0)
    ep.validate(OBS, A)
    with pytest.raises(ValueError, match="obs"):
        Episode(ep.obs.astype(np.float32), ep.actions, ep.rewards, False, False).validate(OBS, A)
    with pytest.raises(ValueError, match="actions"):
        Episode(ep.obs, ep.actions[:-1], ep.rewards, False, False).validate(OBS, A)
    with pytest.raises(ValueError, match=r"\[-1, 1\]"):
        Episode(ep.obs, ep.actions * 3, ep.rewards, False, False).validate(OBS, A)
    with pytest.raises(ValueError, match="rewards"):
        Episode(ep.obs, ep.actions, ep.rewards[:2], False, False).validate(OBS, A)
    with pytest.raises(ValueError, match="policy_version"):
        replace(ep, policy_version=-1).validate(OBS, A)


def test_action_at_bound_is_the_share_of_components_at_the_range_edge() -> None:
    ep = replace(episode(0, steps=2), actions=np.array([[1.0, 0.2], [-0.995, 0.98]], np.float32))
    assert ep.action_at_bound() == 0.5
    assert ep.action_at_bound(bound=0.9) == 0.75
    assert ep.joints_at_bound() == [1.0, 0.0]  # per joint: which ones sit at the limit
    assert ep.joints_at_bound(bound=0.9) == [1.0, 0.5]


def test_sigma_in_action_units_and_clipping() -> None:
    sigma = sigma_in_action_units(20.0, SCALE)
    np.testing.assert_allclose(sigma, [20 / 90, 20 / 45], rtol=1e-6)
    rng = np.random.default_rng(0)
    draws = np.stack([gaussian_action(np.zeros(2), sigma, rng) for _ in range(4000)])
    np.testing.assert_allclose(draws.std(0), sigma, rtol=0.05)
    edge = np.stack([gaussian_action(np.array([0.99, -0.99]), np.ones(2), rng) for _ in range(200)])
    assert edge.min() >= -1.0 and edge.max() <= 1.0
    assert (edge[:, 0] == 1.0).mean() > 0.3 and (edge[:, 1] == -1.0).mean() > 0.3
    with pytest.raises(ValueError):
        sigma_in_action_units(20.0, np.array([90.0, 0.0]))


def test_actor_core_explores_around_the_policy_mean() -> None:
    actor = ActorCore(cfg_for("cacla"), OBS, A, SCALE)
    obs = episode(1).obs[0]
    rng = np.random.default_rng(0)
    mean = actor.act(obs, rng, explore=False)
    assert mean.dtype == np.float32 and np.array_equal(mean, actor.act(obs, rng, explore=False))
    draws = np.stack([actor.act(obs, rng, explore=True) for _ in range(1000)])
    np.testing.assert_allclose(draws.mean(0), mean, atol=0.03)
    np.testing.assert_allclose(draws.std(0), [20 / 90, 20 / 45], rtol=0.08)
    with pytest.raises(ValueError, match="uint8"):
        actor.act(obs.astype(np.float32), rng, explore=False)


def test_sigma_anneals_with_the_loaded_policy_version() -> None:
    cfg = cfg_for("cacla")
    assert cfg.exploration.sigma_start_deg is None  # the paper: σ constant
    assert [annealed_sigma_deg(cfg.exploration, v) for v in (-1, 0, 10**6)] == [20.0] * 3
    cfg.exploration.sigma_start_deg, cfg.exploration.sigma_anneal_updates = 60.0, 100
    assert [annealed_sigma_deg(cfg.exploration, v) for v in (-1, 0, 50, 100, 500)] == [
        60.0, 60.0, 40.0, 20.0, 20.0
    ]  # fmt: skip
    actor = ActorCore(cfg, OBS, A, SCALE)
    np.testing.assert_allclose(actor.sigma, [60 / 90, 60 / 45], rtol=1e-6)  # nothing loaded
    snapshot = LearnerCore(cfg, OBS, A).policy_snapshot()
    assert actor.load(replace(snapshot, version=75))
    np.testing.assert_allclose(actor.sigma, [30 / 90, 30 / 45], rtol=1e-6)
    obs, rng = episode(1).obs[0], np.random.default_rng(0)
    draws = np.stack([actor.act(obs, rng, explore=True) for _ in range(2000)])
    assert draws[:, 0].std() == pytest.approx(30 / 90, rel=0.1)  # (dimension 1 clips at ±1)


def test_uniform_start_steps_until_the_policy_has_enough_updates() -> None:
    cfg = cfg_for("cacla")
    rng = np.random.default_rng(0)
    assert not explores_uniformly(cfg.exploration, -1, rng)  # the paper: Gaussian from the start
    cfg.exploration.uniform_updates = 100
    assert [explores_uniformly(cfg.exploration, v, rng) for v in (-1, 0, 99, 100)] == [
        True, True, True, False
    ]  # fmt: skip
    actor = ActorCore(cfg, OBS, A, SCALE)
    obs = episode(1).obs[0]
    mean = actor.act(obs, rng, explore=False)
    draws = np.stack([actor.act(obs, rng, explore=True) for _ in range(4000)])
    assert draws.dtype == np.float32 and draws.min() >= -1.0 and draws.max() <= 1.0
    np.testing.assert_allclose(draws.std(0), [1 / np.sqrt(3)] * A, rtol=0.05)  # U(−1, 1)
    np.testing.assert_allclose(draws.mean(0), [0.0] * A, atol=0.04)  # not around the mean
    assert np.array_equal(actor.act(obs, rng, explore=False), mean)  # tests use the mean
    assert actor.load(replace(LearnerCore(cfg, OBS, A).policy_snapshot(), version=100))
    draws = np.stack([actor.act(obs, rng, explore=True) for _ in range(1000)])
    np.testing.assert_allclose(draws.std(0), [20 / 90, 20 / 45], rtol=0.1)  # Gaussian again


def test_uniform_prob_makes_that_share_of_exploring_steps_uniform() -> None:
    cfg = cfg_for("cacla")
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    assert not explores_uniformly(cfg.exploration, 5, rng)  # the paper: never uniform
    assert rng.bit_generator.state == state  # and no draw, so the paper's runs are unchanged
    cfg.exploration.uniform_prob = 0.3
    share = np.mean([explores_uniformly(cfg.exploration, 5, rng) for _ in range(4000)])
    assert share == pytest.approx(0.3, abs=0.03)
    cfg.exploration.uniform_prob = 1.0  # every exploring step uniform, at any policy version
    actor = ActorCore(cfg, OBS, A, SCALE)
    assert actor.load(replace(LearnerCore(cfg, OBS, A).policy_snapshot(), version=10_000))
    obs = episode(1).obs[0]
    mean = actor.act(obs, rng, explore=False)
    draws = np.stack([actor.act(obs, rng, explore=True) for _ in range(4000)])
    np.testing.assert_allclose(draws.std(0), [1 / np.sqrt(3)] * A, rtol=0.05)  # U(−1, 1)
    assert np.array_equal(actor.act(obs, rng, explore=False), mean)  # tests use the mean
    with pytest.raises(ValueError, match="uniform_prob"):
        cfg_for("cacla").exploration.model_validate({"uniform_prob": 1.5})


def test_actor_output_init_starts_every_action_near_zero() -> None:
    obs = torch.from_numpy(episode(3, steps=20).obs)
    for bound in (None, 1e-3):
        cfg = cfg_for("cacla", seed=4)
        cfg.heads.actor_output_init = bound
        learner = LearnerCore(cfg, OBS, A)
        out = learner.algo.actor.net[2]
        if bound is None:  # PyTorch's default: uniform in ±1/√hidden
            assert out.weight.abs().max() > 10 * 1e-3
            continue
        assert out.weight.abs().max() <= bound and out.bias.abs().max() <= bound
        with torch.no_grad():
            start = learner.algo.policy(obs).numpy()
        assert np.abs(start).max() <= np.tanh(bound * (cfg.heads.actor_hidden + 1))  # |h| ≤ 1


def test_snapshot_reproduces_the_learner_policy_and_versions_only_go_up() -> None:
    learner = LearnerCore(cfg_for("cacla"), OBS, A)
    actor = ActorCore(cfg_for("cacla", seed=7), OBS, A, SCALE)
    obs = episode(2).obs[0]
    snap0 = learner.policy_snapshot()
    assert actor.load(snap0) and actor.version == 0
    with torch.no_grad():
        expected = learner.algo.policy(torch.from_numpy(obs[None]))[0].numpy()
    # equal up to float rounding: the learner's convs may use another memory format (channels_last)
    np.testing.assert_allclose(actor.act(obs, np.random.default_rng(0), False), expected, atol=1e-6)
    for i in range(3):
        learner.ingest(episode(10 + i))
    while learner.can_train():
        learner.train_step()
    snap = learner.policy_snapshot()
    assert snap.version == learner.updates > 0
    assert actor.load(snap)
    moved = actor.act(obs, np.random.default_rng(0), False)
    assert not actor.load(snap0) and not actor.load(snap)  # older or same version: ignored
    np.testing.assert_array_equal(actor.act(obs, np.random.default_rng(0), False), moved)


def test_fingerprint_mismatch_names_what_differs() -> None:
    actor = ActorCore(cfg_for("cacla"), OBS, A, SCALE)
    bigger = LearnerCore(cfg_for("cacla"), (16, 16, 3), A).policy_snapshot()
    with pytest.raises(PolicyMismatch, match=r"shape mismatch.*net\.0\.dense\.weight"):
        actor.load(bigger)
    ddpg = LearnerCore(cfg_for("ddpg"), OBS, A).policy_snapshot()
    with pytest.raises(PolicyMismatch, match=r"missing tensors.*'ddpg'"):
        actor.load(ddpg)
    other_algo = LearnerCore(cfg_for("icac"), OBS, A).policy_snapshot()
    with pytest.raises(PolicyMismatch, match="snapshot algo 'icac'"):
        actor.load(other_algo)
    assert actor.version == -1


def test_score_gives_intrinsic_rewards_only_for_icac() -> None:
    ep = episode(3)
    cacla = LearnerCore(cfg_for("cacla"), OBS, A).score(ep)
    assert np.array_equal(cacla.rewards_total, ep.rewards) and not cacla.rewards_int.any()
    icac = LearnerCore(cfg_for("icac"), OBS, A).score(ep)
    assert icac.rewards_int.shape == (5,) and icac.rewards_int.dtype == np.float32
    assert icac.rewards_int.min() >= 0.0 and icac.rewards_int.max() <= 1.0
    assert np.all(icac.rewards_total >= ep.rewards) and icac.rewards_int.any()
    with pytest.raises(ValueError):
        LearnerCore(cfg_for("icac"), OBS, A).score(episode(3, steps=0))


def test_store_keeps_eq11s_intrinsic_term_beside_each_reward() -> None:
    core = LearnerCore(cfg_for("icac"), OBS, A)
    scored = core.ingest(episode(3))
    batch = core.replay.sample(32, beta=1.0, rng=np.random.default_rng(0))
    step = batch.indices  # one episode from slot 0: slot t holds step t
    expected = scored.rewards_total[step] - scored.episode.rewards[step]
    np.testing.assert_allclose(batch.bonuses, expected, rtol=1e-6)
    assert batch.bonuses.any()  # icac's r_int is not all zero (the test above)


def test_store_marks_the_start_steps_episodes_by_their_policy_version() -> None:
    cfg = cfg_for("cacla")
    cfg.exploration.uniform_updates = 100
    core = LearnerCore(cfg, OBS, A)
    core.ingest(replace(episode(3), policy_version=99))  # slots 0-4: a start steps' episode
    core.ingest(replace(episode(4), policy_version=100))  # slots 6-10: the Gaussian's
    batch = core.replay.sample(64, beta=1.0, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(batch.uniform, batch.indices < 5)
    assert batch.uniform.any() and not batch.uniform.all()
    paper = LearnerCore(cfg_for("cacla"), OBS, A)  # no start steps: nothing is marked
    paper.ingest(replace(episode(3), policy_version=0))
    assert not paper.replay.sample(16, beta=1.0, rng=np.random.default_rng(0)).uniform.any()


def test_rollout_records_the_version_of_the_policy_that_acted() -> None:
    env = DotEnv()
    cfg = preset("tiny", "dot")
    learner = LearnerCore(cfg, env.observation_space.shape, 2)
    actor = ActorCore(cfg, env.observation_space.shape, 2, env.action_scale_deg)
    rng = np.random.default_rng(0)
    assert rollout(env, actor, rng, explore=True, seed=0).policy_version == 0  # initial: −1
    learner.updates = 7
    actor.load(learner.policy_snapshot())
    assert rollout(env, actor, rng, explore=True).policy_version == 7


def test_rate_limited_training_schedule() -> None:
    learner = LearnerCore(cfg_for("cacla"), OBS, A)  # min_size 8, one update per transition
    learner.ingest(episode(4))
    assert not learner.can_train()
    learner.ingest(episode(5))
    steps = 0
    while learner.can_train():
        metrics = learner.train_step()
        steps += 1
    assert steps == 10 == learner.updates and metrics["updates"] == 10.0
    assert 0.4 < metrics["beta"] < 1.0


@pytest.mark.parametrize("algo", ["icac", "cacla", "ddpg"])
def test_state_dict_round_trip_gives_an_identical_next_train_step(algo: str) -> None:
    a = LearnerCore(cfg_for(algo), OBS, A)
    scored = [a.ingest(episode(20 + i, terminated=i == 1)) for i in range(3)]
    for _ in range(6):
        a.train_step()
    b = LearnerCore(cfg_for(algo, seed=99), OBS, A)  # other init: only the loaded state counts
    for s in scored:
        b.store(s)
    b.load_state_dict(a.state_dict())
    assert b.updates == a.updates == 6
    assert a.train_step() == b.train_step()
    for pa, pb in zip(a.algo.policy.parameters(), b.algo.policy.parameters(), strict=True):
        assert torch.equal(pa, pb)
    if algo == "icac":
        ep = episode(30)
        np.testing.assert_array_equal(a.score(ep).rewards_total, b.score(ep).rewards_total)


def test_ddpg_core_trains_and_has_no_encoder() -> None:
    learner = LearnerCore(cfg_for("ddpg"), OBS, A)
    for i in range(2):
        learner.ingest(episode(40 + i))
    before = [p.detach().clone() for p in learner.algo.policy.parameters()]
    metrics = learner.train_step()
    assert np.isfinite(metrics["loss_q"])
    after = learner.algo.policy.parameters()
    assert any(not torch.equal(x, y) for x, y in zip(after, before, strict=True))
    with pytest.raises(ValueError, match="encoder"):
        learner.phi(episode(0).obs)


def test_reconstruct_is_uint8_images() -> None:
    learner = LearnerCore(cfg_for("cacla"), OBS, A)
    obs = episode(5).obs
    recon = learner.reconstruct(obs)
    assert recon.shape == obs.shape and recon.dtype == np.uint8
    assert learner.phi(obs).shape == (6, 16)
